/* controller.h - the controller: one call of fw_controller_tick per FW_TICK_MS reads the HAL,
 * plays the schedule, runs the limits, PID, tension supervisor and fault state machine, and
 * writes the PWM and serial. Units: ms, counts, counts/s, PWM duty steps, N. */
#ifndef FW_CONTROLLER_H
#define FW_CONTROLLER_H

#include "faults.h"
#include "hal.h"
#include "link.h"
#include "pid.h"
#include "player.h"
#include "supervisor.h"

typedef struct fw_controller_config {
    fw_pid_gains gains[FW_MOTORS];
    float tension_min_n[FW_MOTORS], tension_max_n[FW_MOTORS];  /* bands when the header has none */
    int stream;      /* 0: rows from the header (flash); 1: rows streamed over serial */
} fw_controller_config;

typedef struct fw_controller {
    const fw_hal *hal;
    const fw_schedule *sched;
    fw_controller_config cfg;
    fw_rows rows;
    fw_player player;
    fw_pid pid[FW_MOTORS];
    fw_supervisor sup;
    fw_fsm fsm;
    fw_link link;
    float sp[FW_MOTORS], rate[FW_MOTORS];       /* setpoint (counts), its rate (counts/s) */
    int32_t meas[FW_MOTORS], last_meas[FW_MOTORS];
    int32_t pwm[FW_MOTORS];
    float tension[FW_MOTORS];
    uint8_t drive_off[FW_MOTORS];
    unsigned still_ticks[FW_MOTORS];
    uint32_t uptime_ms, hold_ms;
    int playing;                                /* row 0 has been read */
    int header_error;
    int32_t header_row, header_motor;
} fw_controller;

/* Checks the header; on refusal the controller stays in FW_REFUSED with every drive off.
 * Returns the fw_header_error (0 = accepted). */
int fw_controller_init(fw_controller *c, const fw_hal *hal, const fw_schedule *s, const fw_controller_config *cfg);
void fw_controller_tick(fw_controller *c);
/* The tension band (N) of each motor now: the row's (the wider of the segment's two rows), the
 * header's fixed band, or the configured one. */
void fw_controller_bands(const fw_controller *c, float *lo, float *hi);
#endif
