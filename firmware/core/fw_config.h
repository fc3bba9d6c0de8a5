/* fw_config.h - compile-time sizes and the controller's fixed settings.
 * Units: time in ms (schedule) and us (clock), positions in encoder counts, PWM in duty
 * steps (FW_PWM_MAX = full duty), tension in N. No physical constants of the plant live here. */
#ifndef FW_CONFIG_H
#define FW_CONFIG_H

#define FW_MOTORS 9u
#define FW_TICK_MS 1u              /* control period: 1 kHz */
#define FW_PWM_MAX 4095            /* 12-bit PWM (the Due's analogWriteResolution(12)) */
#define FW_STREAM_ROWS 128u        /* rows buffered from the serial stream (4 blocks of up to 32 rows) */
#define FW_LOG_CAP 64u             /* transition log entries kept until read */
#define FW_FRAME_PAYLOAD_MAX 48u   /* bytes of payload in one serial frame */
#define FW_TX_BUF 256u             /* serial bytes queued for sending */

/* fault detection, fixed by the controller design (see firmware/README.md) */
#define FW_POSITION_TOL_COUNTS 2       /* measured position may leave the header limits by this much */
#define FW_NO_MOTION_MS 50u            /* PWM above the fraction below, encoder unchanged this long: no motion */
#define FW_NO_MOTION_PWM_FRACTION 0.35f  /* |PWM| this high moves a free motor ~2000 counts/s */
#define FW_TRACK_FAULT_MM 1.0f          /* |setpoint - encoder| beyond this (x counts per mm): tracking fault */
#define FW_TENSION_FILTER_ALPHA 0.2f   /* first-order filter on the load cells, per tick */
#define FW_TENSION_DEBOUNCE_MS 10u     /* filtered tension outside its band this long: fault */
#define FW_HOLD_TIMEOUT_MS 1000u       /* HOLD (waiting for a row) this long: controlled stop */
#define FW_STATE_REPORT_MS 100u        /* a STATE frame this often */

#endif
