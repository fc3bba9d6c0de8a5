/* faults.h - the fault state machine and its transition log. States: OK (playing), HOLD
 * (waiting for a row, setpoints frozen), CSTOP (controlled stop: setpoints frozen, the faulty
 * motor's drive off; latched), ESTOP (every drive off; latched), DONE (last row reached),
 * REFUSED (the header was refused at start). Every change of state is logged with the
 * schedule time (ms), row and motor. */
#ifndef FW_FAULTS_H
#define FW_FAULTS_H
#include <stdint.h>
#include "fw_config.h"

enum fw_state { FW_OK = 0, FW_HOLD = 1, FW_CSTOP = 2, FW_ESTOP = 3, FW_DONE = 4, FW_REFUSED = 5 };

enum fw_event {
    FW_EV_NONE = 0,
    FW_EV_ROW_LATE,       /* the next row is not there when the player needs it -> HOLD */
    FW_EV_ROW_ARRIVED,    /* HOLD -> OK */
    FW_EV_HOLD_TIMEOUT,   /* HOLD for FW_HOLD_TIMEOUT_MS -> CSTOP */
    FW_EV_SLACK,          /* tension below its band -> CSTOP */
    FW_EV_NO_MOTION,      /* saturated drive, encoder unchanged (stall) -> CSTOP */
    FW_EV_ROW_INVALID,    /* a streamed row breaks the header's limits -> CSTOP */
    FW_EV_OVER_TENSION,   /* tension above its band -> ESTOP */
    FW_EV_ENCODER_ERROR,  /* quadrature error: position unknown -> ESTOP */
    FW_EV_POSITION_LIMIT, /* measured count outside the header's limits -> ESTOP */
    FW_EV_END,            /* last row reached -> DONE */
    FW_EV_HEADER_REFUSED, /* -> REFUSED */
    FW_EV_TRACKING,       /* |setpoint - encoder| beyond FW_TRACK_FAULT_MM -> CSTOP */
    FW_EV_BLOCK_INVALID   /* a streamed block does not match the header's block table -> CSTOP */
};

typedef struct fw_log_entry {
    uint32_t t_ms, row;
    uint8_t motor;        /* 255: not one motor */
    uint8_t from, to, event;
} fw_log_entry;

typedef struct fw_fsm {
    uint8_t state;
    fw_log_entry log[FW_LOG_CAP];  /* append-only: entries 0..count-1, never overwritten */
    uint32_t count;
    uint32_t dropped;       /* transitions not logged because the log was full (0 in every test) */
} fw_fsm;

void fw_fsm_init(fw_fsm *f);
/* Applies an event; returns the new state (logged when it differs from the old one). */
uint8_t fw_fsm_event(fw_fsm *f, uint8_t event, uint32_t t_ms, uint32_t row, uint8_t motor);
/* Log entry i (i < count) into *out; 0 when there is no such entry. Readers (the serial link,
 * a debugger, the host simulation) keep their own index, so no reader takes entries from another. */
int fw_fsm_entry(const fw_fsm *f, uint32_t i, fw_log_entry *out);
#endif
