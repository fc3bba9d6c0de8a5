/* faults.c - transition table and the append-only log. Units: ms (schedule time), row index. */
#include "faults.h"

void fw_fsm_init(fw_fsm *f)
{
    f->state = FW_OK; f->count = 0; f->dropped = 0;
}

static uint8_t next_state(uint8_t s, uint8_t ev)
{
    if (s == FW_REFUSED || s == FW_ESTOP) {
        return s;                                    /* latched */
    }
    switch (ev) {
    case FW_EV_HEADER_REFUSED: return FW_REFUSED;
    case FW_EV_OVER_TENSION: case FW_EV_ENCODER_ERROR: case FW_EV_POSITION_LIMIT: return FW_ESTOP;
    case FW_EV_SLACK: case FW_EV_NO_MOTION: case FW_EV_ROW_INVALID: case FW_EV_TRACKING:
    case FW_EV_BLOCK_INVALID:
        return FW_CSTOP;
    case FW_EV_HOLD_TIMEOUT: return (s == FW_HOLD) ? FW_CSTOP : s;
    case FW_EV_ROW_LATE: return (s == FW_OK) ? FW_HOLD : s;
    case FW_EV_ROW_ARRIVED: return (s == FW_HOLD) ? FW_OK : s;
    case FW_EV_END: return (s == FW_OK) ? FW_DONE : s;
    default: return s;
    }
}

uint8_t fw_fsm_event(fw_fsm *f, uint8_t ev, uint32_t t_ms, uint32_t row, uint8_t motor)
{
    uint8_t to = next_state(f->state, ev);
    if (to == f->state) {
        return to;
    }
    if (f->count < FW_LOG_CAP) {
        fw_log_entry *e = &f->log[f->count];
        e->t_ms = t_ms; e->row = row; e->motor = motor; e->from = f->state; e->to = to; e->event = ev;
        f->count++;
    } else {
        f->dropped++;
    }
    f->state = to;
    return to;
}

int fw_fsm_entry(const fw_fsm *f, uint32_t i, fw_log_entry *out)
{
    if (i >= f->count) {
        return 0;
    }
    *out = f->log[i];
    return 1;
}
