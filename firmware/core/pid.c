/* pid.c - PID with anti-windup. Units: counts, counts/s, s, PWM duty steps. */
#include "pid.h"

void fw_pid_init(fw_pid *p, const fw_pid_gains *g)
{
    p->g = *g; p->integral = 0.0f; p->prev_error = 0.0f; p->d_filtered = 0.0f; p->primed = 0;
}

static float clampf(float x, float lo, float hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

float fw_pid_step(fw_pid *p, float setpoint, float setpoint_rate, float measured, float dt_s)
{
    float e = setpoint - measured;
    float de_raw = p->primed ? (e - p->prev_error) / dt_s : 0.0f;
    p->d_filtered += dt_s / (FW_PID_D_FILTER_S + dt_s) * (de_raw - p->d_filtered);
    float de = p->d_filtered;
    p->prev_error = e;
    p->primed = 1;
    float friction = setpoint_rate > 0.0f ? p->g.kfc : (setpoint_rate < 0.0f ? -p->g.kfc : 0.0f);
    float base = p->g.kp * e + p->g.kd * de + p->g.kff * setpoint_rate + friction;
    float trial = base + p->g.ki * (p->integral + e * dt_s);
    int saturated_same_way = (trial > p->g.out_max && e > 0.0f) || (trial < -p->g.out_max && e < 0.0f);
    if (!saturated_same_way) {
        p->integral += e * dt_s;
    }
    if (p->g.ki > 0.0f) {  /* the integral alone never asks for more than the limit */
        float imax = p->g.out_max / p->g.ki;
        p->integral = clampf(p->integral, -imax, imax);
    }
    return clampf(base + p->g.ki * p->integral, -p->g.out_max, p->g.out_max);
}
