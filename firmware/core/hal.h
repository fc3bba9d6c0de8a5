/* hal.h - the hardware abstraction the core calls; the core never touches a register.
 * Units: encoder counts (signed, + = the count direction of schedule.h), PWM duty steps in
 * [-FW_PWM_MAX, FW_PWM_MAX] (+ drives the count up), load-cell tension in N, clock in us
 * (wrapping uint32), serial as raw bytes. An adapter (firmware/due/, firmware/host/) fills it. */
#ifndef FW_HAL_H
#define FW_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct fw_hal {
    void *ctx;
    /* count of motor m; *error set when the decoder saw an illegal quadrature transition */
    int32_t (*encoder_read)(void *ctx, unsigned motor, bool *error);
    void (*pwm_write)(void *ctx, unsigned motor, int32_t duty);
    float (*load_cell_read_n)(void *ctx, unsigned motor);
    uint32_t (*clock_us)(void *ctx);
    size_t (*serial_read)(void *ctx, uint8_t *buf, size_t cap);       /* bytes received, <= cap */
    size_t (*serial_write)(void *ctx, const uint8_t *buf, size_t len); /* bytes accepted */
} fw_hal;

#endif
