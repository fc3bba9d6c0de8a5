/* supervisor.c - tension bands with a filter and a debounce. Units: N, ticks. */
#include "supervisor.h"

void fw_supervisor_init(fw_supervisor *s)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        s->filtered[m] = 0.0f; s->low_ticks[m] = 0; s->high_ticks[m] = 0;
    }
    s->primed = 0;
}

int fw_supervisor_step(fw_supervisor *s, const float *t, const float *lo, const float *hi, unsigned *motor)
{
    int event = FW_TENSION_OK;
    const unsigned need = FW_TENSION_DEBOUNCE_MS / FW_TICK_MS;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        float f = s->primed ? s->filtered[m] + FW_TENSION_FILTER_ALPHA * (t[m] - s->filtered[m]) : t[m];
        s->filtered[m] = f;
        s->low_ticks[m] = (f < lo[m]) ? s->low_ticks[m] + 1u : 0u;
        s->high_ticks[m] = (f > hi[m]) ? s->high_ticks[m] + 1u : 0u;
        if (s->high_ticks[m] >= need && event != FW_TENSION_OVER) {
            event = FW_TENSION_OVER; *motor = m;
        } else if (s->low_ticks[m] >= need && event == FW_TENSION_OK) {
            event = FW_TENSION_SLACK; *motor = m;
        }
    }
    s->primed = 1;
    return event;
}
