/* test_controller.c - the whole controller on the fake HAL, rows from the compiled-in test
 * header: it plays to DONE on target, e-stops with every drive off on a quadrature error,
 * stops on slack and on a stuck motor (with the motor in the log), and a refused header never
 * drives. Units: counts, duty steps, N, ms. */
#include "check.h"
#include "controller.h"
#include "fake_hal.h"
#include "schedule_flash.h"

static fake_world w;
static fw_hal hal;
static fw_controller c;

static void start(fw_controller_config *cfg)
{
    fake_world_init(&w);
    fake_bind(&hal, &w);
    fake_controller_config(cfg, 0);
}

static void run(unsigned ms)
{
    for (unsigned i = 0; i < ms; i++) {
        fw_controller_tick(&c);
        fake_step(&w);
    }
}

void test_controller(void)
{
    const fw_schedule *s = fw_flash_schedule();
    fw_controller_config cfg;
    start(&cfg);
    CHECK(fw_controller_init(&c, &hal, s, &cfg) == FW_HEADER_OK);
    run(400);
    CHECK(c.fsm.state == FW_DONE);
    int on_target = 1;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        on_target &= c.meas[m] - s->counts[3][m] <= 1 && s->counts[3][m] - c.meas[m] <= 1;
    }
    CHECK(on_target);
    fw_log_entry e;
    CHECK(c.fsm.count == 1u && fw_fsm_entry(&c.fsm, 0, &e) && e.to == FW_DONE && e.row == 3u);

    start(&cfg);
    fw_controller_init(&c, &hal, s, &cfg);
    run(150);
    w.enc_error[6] = 1;
    run(2);
    int all_off = 1;
    for (unsigned m = 0; m < FW_MOTORS; m++) { all_off &= w.pwm[m] == 0; }
    CHECK(c.fsm.state == FW_ESTOP && all_off);
    CHECK(fw_fsm_entry(&c.fsm, 0, &e) && e.event == FW_EV_ENCODER_ERROR && e.motor == 6u && e.row == 1u);

    start(&cfg);
    fw_controller_init(&c, &hal, s, &cfg);
    run(120);
    w.tension[2] = 0.0f;
    run(FW_TENSION_DEBOUNCE_MS + 20u);
    CHECK(c.fsm.state == FW_CSTOP && c.drive_off[2] && w.pwm[2] == 0);
    CHECK(fw_fsm_entry(&c.fsm, 0, &e) && e.event == FW_EV_SLACK && e.motor == 2u);

    start(&cfg);
    fw_controller_init(&c, &hal, s, &cfg);
    w.stuck[6] = 1;                                    /* motor 6 must move 15 counts by 100 ms */
    run(1000);
    CHECK(c.fsm.state == FW_CSTOP && fw_fsm_entry(&c.fsm, c.fsm.count - 1u, &e) && e.motor == 6u &&
          (e.event == FW_EV_NO_MOTION || e.event == FW_EV_TRACKING));

    start(&cfg);
    fw_schedule bad = *s;
    bad.verdict = "FAIL";
    CHECK(fw_controller_init(&c, &hal, &bad, &cfg) == FW_HEADER_VERDICT);
    w.pos[0] = 50.0;
    run(50);
    CHECK(c.fsm.state == FW_REFUSED && w.pwm[0] == 0 && w.pos[0] == 50.0);
}
