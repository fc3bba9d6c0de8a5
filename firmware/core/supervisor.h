/* supervisor.h - tension supervisor: each load cell, low-pass filtered, must stay inside its
 * band [min, max] (N); below min for FW_TENSION_DEBOUNCE_MS is slack, above max is
 * over-tension. Units: N, ticks of FW_TICK_MS. */
#ifndef FW_SUPERVISOR_H
#define FW_SUPERVISOR_H
#include "fw_config.h"

enum fw_tension_event { FW_TENSION_OK = 0, FW_TENSION_SLACK = 1, FW_TENSION_OVER = 2 };

typedef struct fw_supervisor {
    float filtered[FW_MOTORS];      /* N */
    unsigned low_ticks[FW_MOTORS], high_ticks[FW_MOTORS];
    int primed;
} fw_supervisor;

void fw_supervisor_init(fw_supervisor *s);
/* Feeds one tick of readings; returns an event and sets *motor to the motor it concerns
 * (over-tension wins over slack; the lowest motor index first). */
int fw_supervisor_step(fw_supervisor *s, const float *tension_n, const float *band_min_n,
                       const float *band_max_n, unsigned *motor);
#endif
