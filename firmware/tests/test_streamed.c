/* test_streamed.c - the streamed header (no rows in flash, a block table): the CRC-32 against
 * its check value; a good stream plays to DONE; a block whose bytes differ from the table
 * (every frame's CRC-16 good) is refused and never played; frames out of order are NAK'd and
 * a block sent under another block's row numbers is refused; a missing block ends in HOLD and
 * then a controlled stop; the rate limit is checked across a block boundary and between rows
 * of a block still being received. The block CRCs
 * below were computed independently with Python's zlib.crc32 over struct.pack("<II9i", k,
 * t_ms, *counts) of each row of tests/schedule.h (blocks of 2 rows). The host keeps re-sending
 * after a refusal (go-back-N); the stop is latched and logged once. Units: ms, counts. */
#include "check.h"
#include "controller.h"
#include "crc32.h"
#include "fake_hal.h"
#include "schedule_flash.h"
#include "../host/streamer.h"

static fake_world w;
static fw_hal hal;
static fw_controller c;
static sim_streamer h;
static float sp0_max;

static const uint32_t t0[2] = {0u, 200u};
static const uint32_t crc_good[2] = {0x77518665u, 0x106c0076u};
static const uint32_t crc_fast[2] = {0xd71a3f72u, 0x592d4a0au};   /* of fast_rows below */
static const uint32_t crc_jump[2] = {0x05bcd8dcu, 0x592d4a0au};   /* of jump_rows below */

static fw_schedule streamed(const uint32_t *crc)
{
    fw_schedule s = *fw_flash_schedule();
    s.t_ms = 0; s.counts = 0; s.row_tension_min_n = 0; s.row_tension_max_n = 0;
    s.streamed = 1; s.block_rows = 2; s.blocks = 2; s.block_t0_ms = t0; s.block_crc32 = crc;
    return s;
}

static int start(const fw_schedule *s, int stream)
{
    fake_world_init(&w);
    fake_bind(&hal, &w);
    fw_controller_config cfg;
    fake_controller_config(&cfg, stream);
    sp0_max = -1e9f;
    return fw_controller_init(&c, &hal, s, &cfg);
}

static void run(unsigned ms, int streamer)
{
    for (unsigned i = 0; i < ms; i++) {
        if (streamer) {
            sim_streamer_tick(&h, &w.line);
        }
        fw_controller_tick(&c);
        sp0_max = c.sp[0] > sp0_max ? c.sp[0] : sp0_max;
        fake_step(&w);
    }
}

static void send_row(uint32_t k, uint32_t t_ms, const int32_t *counts)
{
    fw_frame f;
    uint8_t buf[64];
    f.len = 44; f.seq = (uint8_t)k; f.type = FW_FRAME_ROW;
    fw_put_u32(f.payload, k);
    fw_put_u32(f.payload + 4, t_ms);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_put_u32(f.payload + 8 + 4 * m, (uint32_t)counts[m]);
    }
    size_t n = fw_frame_encode(&f, buf, sizeof buf);
    w.line.to_fw.budget = 1000u;
    CHECK(sim_queue_write(&w.line, &w.line.to_fw, buf, n) == n);
}

static int last_entry(fw_log_entry *e)
{
    return c.fsm.count > 0u && fw_fsm_entry(&c.fsm, c.fsm.count - 1u, e);
}

static const int32_t fast_rows[4][FW_MOTORS] = {
    {0, 0, 0, 0, 0, 0, 0, 0, 0}, {10, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}};
static const int32_t jump_rows[4][FW_MOTORS] = {   /* too fast inside block 0 (both rows still staged) */
    {0, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}};

static void test_table(void)
{
    const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    CHECK(fw_crc32_final(fw_crc32_update(FW_CRC32_INIT, check, 9)) == 0xCBF43926u);
    fw_schedule s = streamed(crc_good);
    int32_t row, motor;
    CHECK(fw_header_check(&s, &row, &motor) == FW_HEADER_OK);
    fw_schedule bad = s;
    bad.blocks = 3;                                    /* not ceil(4 / 2) */
    CHECK(fw_header_check(&bad, &row, &motor) == FW_HEADER_BLOCKS);
    bad = s;
    bad.block_rows = FW_STREAM_ROWS;                   /* a block the ring could not hold with the next */
    CHECK(fw_header_check(&bad, &row, &motor) == FW_HEADER_BLOCKS);
    CHECK(start(&s, 0) == FW_HEADER_BLOCKS && c.fsm.state == FW_REFUSED);   /* no rows in flash to play */
}

static void test_good_and_corrupt(void)
{
    const fw_schedule *flash = fw_flash_schedule();
    fw_schedule s = streamed(crc_good);
    CHECK(start(&s, 1) == FW_HEADER_OK);
    sim_streamer_init(&h, flash, 4, 0);                /* the host streams the rows verify checked */
    run(600, 1);
    CHECK(c.fsm.state == FW_DONE && c.link.blocks_rejected == 0u && c.rows.next == 4u);

    fw_schedule wrong_rows = *flash;                   /* row 3 differs from what the table holds */
    int32_t r[4][FW_MOTORS];
    for (unsigned k = 0; k < 4u; k++) {
        for (unsigned m = 0; m < FW_MOTORS; m++) {
            r[k][m] = flash->counts[k][m];
        }
    }
    r[3][0] = 21;                                      /* within the limits: only the block check sees it */
    wrong_rows.counts = (const int32_t (*)[FW_MOTORS])r;
    start(&s, 1);
    sim_streamer_init(&h, &wrong_rows, 4, 0);
    run(600, 1);
    fw_log_entry e;
    CHECK(c.fsm.state == FW_CSTOP && c.link.blocks_rejected >= 1u && c.rows.next == 2u);
    CHECK(last_entry(&e) && e.event == FW_EV_BLOCK_INVALID && e.row == 2u && e.to == FW_CSTOP);
    CHECK(sp0_max <= 10.0f + 0.01f);                   /* never past row 1 (motor 0: 10, row 2: 20) */
}

static void test_out_of_order(void)
{
    const fw_schedule *flash = fw_flash_schedule();
    fw_schedule s = streamed(crc_good);
    start(&s, 1);
    send_row(2, flash->t_ms[2], flash->counts[2]);      /* block 1 before block 0 */
    send_row(3, flash->t_ms[3], flash->counts[3]);
    run(5, 0);
    CHECK(c.rows.next == 0u && c.rows.staged == 0u && c.link.naks_sent == 2u && c.fsm.state == FW_OK);
    sim_streamer_init(&h, flash, 4, 0);                /* then in order: plays */
    run(600, 1);
    CHECK(c.fsm.state == FW_DONE);

    start(&s, 1);                                      /* block 1's rows sent as rows 0 and 1 */
    send_row(0, flash->t_ms[2], flash->counts[2]);
    send_row(1, flash->t_ms[3], flash->counts[3]);
    run(5, 0);
    fw_log_entry e;
    CHECK(c.fsm.state == FW_CSTOP && c.rows.next == 0u && last_entry(&e) && e.event == FW_EV_BLOCK_INVALID &&
          e.row == 0u && c.playing == 0);
}

static void test_missing_and_rate(void)
{
    const fw_schedule *flash = fw_flash_schedule();
    fw_schedule s = streamed(crc_good);
    start(&s, 1);
    sim_streamer_init(&h, flash, 4, 0);
    h.withheld = 2;                                    /* block 1 never arrives */
    run(FW_HOLD_TIMEOUT_MS + 500u, 1);
    fw_log_entry e0, e1;
    CHECK(c.fsm.state == FW_CSTOP && c.rows.next == 2u && fw_fsm_entry(&c.fsm, 0, &e0) && fw_fsm_entry(&c.fsm, 1, &e1));
    CHECK(e0.to == FW_HOLD && e0.row == 1u && e1.event == FW_EV_HOLD_TIMEOUT &&
          e1.t_ms - e0.t_ms >= FW_HOLD_TIMEOUT_MS - 1u);

    fw_schedule fast = streamed(crc_fast);             /* the table matches the rows; row 2 is too fast */
    start(&fast, 1);
    fw_schedule host_rows = *flash;
    host_rows.counts = fast_rows;
    sim_streamer_init(&h, &host_rows, 4, 0);
    run(400, 1);
    CHECK(c.fsm.state == FW_CSTOP && c.link.rows_rejected >= 1u && c.link.blocks_rejected == 0u && c.fsm.count == 1u &&
          last_entry(&e0) && e0.event == FW_EV_ROW_INVALID && e0.row == 2u && e0.motor == 0u);
    CHECK(sp0_max <= 10.0f + 0.01f);

    fw_schedule jump = streamed(crc_jump);             /* the table matches; row 1 is too fast after row 0 */
    start(&jump, 1);
    host_rows.counts = jump_rows;
    sim_streamer_init(&h, &host_rows, 4, 0);
    run(400, 1);
    CHECK(c.fsm.state == FW_CSTOP && c.link.rows_rejected >= 1u && c.rows.next == 0u && c.playing == 0 &&
          last_entry(&e0) && e0.event == FW_EV_ROW_INVALID && e0.row == 1u && e0.motor == 0u);
    CHECK(sp0_max <= 0.01f);
}

void test_streamed(void)
{
    test_table();
    test_good_and_corrupt();
    test_out_of_order();
    test_missing_and_rate();
}
