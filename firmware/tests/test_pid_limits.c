/* test_pid_limits.c - the PID's output limit and anti-windup (the integral does not grow while
 * saturated, so the output leaves saturation as soon as the error changes sign), and the
 * setpoint's rate and position limits. Units: counts, duty steps, s. */
#include "check.h"
#include "limits.h"
#include "pid.h"

void test_pid_limits(void)
{
    fw_pid_gains g = {10.0f, 100.0f, 0.0f, 0.0f, 1000.0f, 0.0f};
    fw_pid p;
    fw_pid_init(&p, &g);
    float u = 0.0f;
    for (int i = 0; i < 2000; i++) {
        u = fw_pid_step(&p, 500.0f, 0.0f, 0.0f, 1e-3f);   /* 500 counts away: saturated */
    }
    CHECK(u == 1000.0f);
    CHECK(p.integral < 0.01f);                            /* no wind-up: integration stopped at once */
    u = fw_pid_step(&p, -1.0f, 0.0f, 0.0f, 1e-3f);
    CHECK(u < 0.0f);                                      /* leaves saturation on the first reversed error */
    fw_pid_init(&p, &g);
    for (int i = 0; i < 1000; i++) {
        u = fw_pid_step(&p, 1.0f, 0.0f, 0.0f, 1e-3f);      /* small error: the integral acts */
    }
    CHECK_NEAR(u, 10.0f + 100.0f * 1.0f, 0.5f);           /* kp e + ki e t after 1 s */
    /* the derivative of a one-count encoder step is filtered (5 ms): kd x 1000 counts/s x 1/6 */
    fw_pid_gains gd = {0.0f, 0.0f, 1.0f, 0.0f, 1e6f, 0.0f};
    fw_pid_init(&p, &gd);
    fw_pid_step(&p, 0.0f, 0.0f, 0.0f, 1e-3f);
    u = fw_pid_step(&p, 0.0f, 0.0f, -1.0f, 1e-3f);
    CHECK_NEAR(u, 1000.0f * 1e-3f / (FW_PID_D_FILTER_S + 1e-3f), 0.01f);
    CHECK_NEAR(fw_limit_setpoint(0.0f, 10.0f, 200.0f, 1e-3f, -100, 100), 0.2f, 1e-6f);
    CHECK_NEAR(fw_limit_setpoint(0.0f, -10.0f, 200.0f, 1e-3f, -100, 100), -0.2f, 1e-6f);
    CHECK(fw_limit_setpoint(99.9f, 101.0f, 200.0f, 1e-3f, -100, 100) == 100.0f);
    CHECK(fw_position_ok(102, -100, 100, 2) && !fw_position_ok(103, -100, 100, 2));
}
