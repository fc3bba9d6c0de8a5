/* test_supervisor_faults.c - tension bands with the filter and debounce; the state machine's
 * transitions, latching and log (time, row, motor of every change). Units: N, ms. */
#include "check.h"
#include "faults.h"
#include "supervisor.h"

void test_supervisor_faults(void)
{
    fw_supervisor s;
    fw_supervisor_init(&s);
    float lo[FW_MOTORS], hi[FW_MOTORS], t[FW_MOTORS];
    for (unsigned m = 0; m < FW_MOTORS; m++) { lo[m] = 0.1f; hi[m] = 40.0f; t[m] = 2.0f; }
    unsigned motor = 99;
    CHECK(fw_supervisor_step(&s, t, lo, hi, &motor) == FW_TENSION_OK);
    t[4] = 0.0f;                                           /* a snapped tendon */
    int ev = FW_TENSION_OK, ticks = 0;
    while (ev == FW_TENSION_OK && ticks < 100) { ev = fw_supervisor_step(&s, t, lo, hi, &motor); ticks++; }
    CHECK(ev == FW_TENSION_SLACK && motor == 4u);
    CHECK(ticks >= (int)FW_TENSION_DEBOUNCE_MS && ticks <= (int)FW_TENSION_DEBOUNCE_MS + 30);
    fw_supervisor_init(&s);
    t[4] = 2.0f; t[7] = 45.0f; t[2] = 0.0f;                /* over-tension wins over slack */
    for (int i = 0; i < 40; i++) { ev = fw_supervisor_step(&s, t, lo, hi, &motor); }
    CHECK(ev == FW_TENSION_OVER && motor == 7u);

    fw_fsm f;
    fw_fsm_init(&f);
    CHECK(fw_fsm_event(&f, FW_EV_ROW_LATE, 10, 3, 255) == FW_HOLD);
    CHECK(fw_fsm_event(&f, FW_EV_ROW_ARRIVED, 20, 3, 255) == FW_OK);
    CHECK(fw_fsm_event(&f, FW_EV_SLACK, 30, 4, 5) == FW_CSTOP);
    CHECK(fw_fsm_event(&f, FW_EV_ROW_ARRIVED, 31, 4, 255) == FW_CSTOP);  /* latched */
    CHECK(fw_fsm_event(&f, FW_EV_OVER_TENSION, 40, 4, 6) == FW_ESTOP);    /* escalates */
    CHECK(fw_fsm_event(&f, FW_EV_END, 50, 4, 255) == FW_ESTOP);
    CHECK(f.count == 4u && f.dropped == 0u);
    fw_log_entry e;
    CHECK(fw_fsm_entry(&f, 2, &e) && e.t_ms == 30u && e.row == 4u && e.motor == 5u && e.from == FW_OK &&
          e.to == FW_CSTOP && e.event == FW_EV_SLACK);
    CHECK(!fw_fsm_entry(&f, 4, &e));
    fw_fsm_init(&f);
    for (uint32_t i = 0; i < FW_LOG_CAP + 3u; i++) {
        fw_fsm_event(&f, (i % 2u) ? FW_EV_ROW_ARRIVED : FW_EV_ROW_LATE, i, i, 255);
    }
    CHECK(f.count == FW_LOG_CAP && f.dropped == 3u);       /* a full log says how much it lost */
}
