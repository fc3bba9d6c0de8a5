/* test_player.c - interpolation: every motor leaves row k and reaches row k+1 at the same
 * tick, the rate is the row step over its time, WAIT when the next streamed row is missing. */
#include "check.h"
#include "player.h"
#include "schedule_flash.h"

void test_player(void)
{
    const fw_schedule *s = fw_flash_schedule();
    fw_rows rows;
    fw_rows_init_flash(&rows, s);
    fw_player p;
    CHECK(fw_player_start(&p, &rows));
    float sp[FW_MOTORS], rate[FW_MOTORS];
    int arrived_together = 1, r = FW_PLAY_OK;
    for (uint32_t t = 0; t <= 300u; t++) {
        r = fw_player_sample(&p, &rows, sp, rate);
        if (t == 50u) {
            CHECK_NEAR(sp[0], 5.0f, 1e-4f);
            CHECK_NEAR(sp[1], -5.0f, 1e-4f);
            CHECK_NEAR(rate[3], 200.0f, 1e-3f);       /* 20 counts in 100 ms */
        }
        if (t % 100u == 0u) {                          /* at a row time every motor is at that row */
            for (unsigned m = 0; m < FW_MOTORS; m++) {
                arrived_together &= sp[m] == (float)s->counts[t / 100u][m];
            }
        }
        if (r == FW_PLAY_OK) {
            fw_player_advance(&p);
        }
    }
    CHECK(arrived_together);
    CHECK(r == FW_PLAY_DONE && p.row == 3u);
    /* streamed: only rows 0 and 1 in -> WAIT at row 1's time, holding row 1 */
    fw_rows st;
    fw_rows_init_stream(&st, 4, 0);
    fw_row row0 = {0, {0}}, row1 = {100, {10, 0, 0, 0, 0, 0, 0, 0, 0}};
    CHECK(fw_rows_push(&st, 0, &row0, 0) == FW_PUSH_ACCEPTED && fw_rows_push(&st, 1, &row1, 0) == FW_PUSH_ACCEPTED);
    CHECK(fw_rows_push(&st, 3, &row1, 0) == FW_PUSH_REFUSED);               /* out of order */
    CHECK(fw_player_start(&p, &st));
    for (uint32_t t = 0; t < 100u; t++) {
        CHECK(fw_player_sample(&p, &st, sp, rate) == FW_PLAY_OK);
        fw_player_advance(&p);
    }
    CHECK(fw_player_sample(&p, &st, sp, rate) == FW_PLAY_WAIT && sp[0] == 10.0f && rate[0] == 0.0f);
}
