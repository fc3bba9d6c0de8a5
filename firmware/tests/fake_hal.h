/* fake_hal.h - a HAL for the unit tests: each motor's count integrates its PWM (0.5 counts/s
 * per duty step), the load cells read set values (N), the serial line is two byte buffers. */
#ifndef FW_FAKE_HAL_H
#define FW_FAKE_HAL_H
#include "hal.h"
#include "controller.h"
#include "fw_config.h"
#include "../host/link_sim.h"

typedef struct fake_world {
    double pos[FW_MOTORS];
    int32_t pwm[FW_MOTORS];
    float tension[FW_MOTORS];
    int enc_error[FW_MOTORS];
    int stuck[FW_MOTORS];
    sim_line line;
    uint32_t us;
} fake_world;

void fake_bind(fw_hal *h, fake_world *w);
void fake_world_init(fake_world *w);
void fake_step(fake_world *w);   /* 1 ms of plant */
/* The unit tests' controller settings: PID gains for the fake plant, the [0.1, 40] N tension
 * band on every motor, rows from flash (stream 0) or from the serial stream (stream 1). */
void fake_controller_config(fw_controller_config *cfg, int stream);
#endif
