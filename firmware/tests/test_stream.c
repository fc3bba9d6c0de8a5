/* test_stream.c - rows streamed over the simulated serial line by the host streamer: damaged
 * frames are NAK'd and sent again and the schedule still plays to DONE; a dead link ends in
 * HOLD and then a controlled stop after FW_HOLD_TIMEOUT_MS; a streamed row that breaks the
 * header's rate limit stops the robot. Units: ms, counts, bytes. */
#include "check.h"
#include "controller.h"
#include "fake_hal.h"
#include "schedule_flash.h"
#include "../host/streamer.h"

static fake_world w;
static fw_hal hal;
static fw_controller c;
static sim_streamer h;

static void start(const fw_schedule *s, uint32_t corrupt_every)
{
    fake_world_init(&w);
    fake_bind(&hal, &w);
    fw_controller_config cfg;
    fake_controller_config(&cfg, 1);
    fw_controller_init(&c, &hal, s, &cfg);
    sim_streamer_init(&h, s, 2, corrupt_every);
}

static void run(unsigned ms)
{
    for (unsigned i = 0; i < ms; i++) {
        sim_streamer_tick(&h, &w.line);
        fw_controller_tick(&c);
        fake_step(&w);
    }
}

static const int32_t fast_rows[4][FW_MOTORS] = {
    {0, 0, 0, 0, 0, 0, 0, 0, 0}, {10, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}, {90, 0, 0, 0, 0, 0, 0, 0, 0}};

void test_stream(void)
{
    const fw_schedule *s = fw_flash_schedule();
    start(s, 0);
    run(500);
    CHECK(c.fsm.state == FW_DONE && c.link.naks_sent == 0u && h.log_frames >= 1u);

    start(s, 2);                                       /* every second row frame damaged */
    run(1500);
    CHECK(c.fsm.state == FW_DONE && c.link.dec.crc_errors > 0u && h.naks > 0u);

    start(s, 0);
    run(20);
    w.line.cut = 1;
    run(FW_HOLD_TIMEOUT_MS + 400u);
    fw_log_entry e0, e1;
    CHECK(c.fsm.state == FW_CSTOP && fw_fsm_entry(&c.fsm, 0, &e0) && fw_fsm_entry(&c.fsm, 1, &e1));
    CHECK(e0.to == FW_HOLD && e1.event == FW_EV_HOLD_TIMEOUT && e1.t_ms - e0.t_ms >= FW_HOLD_TIMEOUT_MS - 1u);

    fw_schedule fast = *s;                             /* the header passes; the streamed rows do not */
    start(&fast, 0);
    fw_schedule stream_rows = *s;
    stream_rows.counts = fast_rows;
    h.s = &stream_rows;
    run(400);
    CHECK(c.fsm.state == FW_CSTOP && c.link.rows_rejected >= 1u && fw_fsm_entry(&c.fsm, 0, &e0) &&
          e0.event == FW_EV_ROW_INVALID && e0.motor == 0u);
}
