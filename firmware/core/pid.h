/* pid.h - per-motor PID on encoder counts with velocity and friction feed-forward, anti-windup (integration
 * stops while the output is saturated in the error's direction; the integral is clamped) and a
 * PWM limit. Units: error in counts, rate in counts/s, output in PWM duty steps. */
#ifndef FW_PID_H
#define FW_PID_H

#define FW_PID_D_FILTER_S 0.005f  /* time constant of the derivative's filter, s */

typedef struct fw_pid_gains {
    float kp;        /* duty steps per count */
    float ki;        /* duty steps per count-second */
    float kd;        /* duty steps per count/s */
    float kff;       /* duty steps per count/s of setpoint rate */
    float out_max;   /* |output| limit, duty steps */
    float kfc;       /* duty steps added in the direction of a moving setpoint (Coulomb friction) */
} fw_pid_gains;

typedef struct fw_pid {
    fw_pid_gains g;
    float integral;   /* count-seconds */
    float prev_error; /* counts */
    float d_filtered; /* counts/s: the error's rate through a first-order filter (the encoder is whole counts) */
    int primed;
} fw_pid;

void fw_pid_init(fw_pid *p, const fw_pid_gains *g);
/* One step of dt_s seconds; returns the duty (|.| <= out_max). */
float fw_pid_step(fw_pid *p, float setpoint, float setpoint_rate, float measured, float dt_s);
#endif
