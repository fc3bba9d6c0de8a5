/* tendril_due.c - the Due program: setup() checks the compiled-in schedule.h and starts the
 * controller; loop() runs one control tick every 1000 us of micros() (ticks are not made up
 * when late: a tick later than 1 ms is counted). The gains are the simulation's (ASSUMED until
 * tuned on the robot). Units: us, duty steps, counts, N. */
#include "tendril_due.h"
#include "controller.h"
#include "hal_due.h"
#include "schedule_flash.h"

static fw_hal hal;
static fw_controller ctl;
static uint32_t next_us;
static uint32_t late_ticks;

void tendril_setup(void)
{
    fw_due_hal_init(&hal);
    fw_controller_config cfg;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_pid_gains g = {120.0f, 1200.0f, 8.0f, 0.64f, (float)FW_PWM_MAX, 300.0f};
        cfg.gains[m] = g;
        cfg.tension_min_n[m] = 0.1f;
        cfg.tension_max_n[m] = 40.0f;
    }
    cfg.stream = fw_flash_schedule()->streamed;   /* a streamed header: rows come over serial, block-checked */
    fw_controller_init(&ctl, &hal, fw_flash_schedule(), &cfg);
    next_us = hal.clock_us(hal.ctx);
}

void tendril_loop(void)
{
    uint32_t now = hal.clock_us(hal.ctx);
    if ((int32_t)(now - next_us) < 0) {
        return;
    }
    if ((int32_t)(now - next_us) >= 1000) {
        late_ticks++;
        next_us = now;
    }
    next_us += 1000u * FW_TICK_MS;
    fw_controller_tick(&ctl);
}

uint32_t tendril_late_ticks(void)
{
    return late_ticks;
}
