/* hal_host.h - the HAL on the host: encoders, PWM and load cells of the simulated plant, the
 * simulated serial line and a tick clock. Units: counts, PWM duty steps, N, us. */
#ifndef SIM_HAL_HOST_H
#define SIM_HAL_HOST_H
#include "link_sim.h"
#include "plant.h"
#include "../core/fw_config.h"
#include "../core/hal.h"

typedef struct sim_world {
    sim_motor motor[FW_MOTORS];
    int32_t pwm[FW_MOTORS];
    int encoder_frozen[FW_MOTORS];
    int32_t frozen_count[FW_MOTORS];
    int encoder_error[FW_MOTORS];    /* report one quadrature error on the next read */
    sim_line line;
    uint64_t rng;
    uint64_t tick_us;
} sim_world;

void sim_hal_bind(fw_hal *hal, sim_world *w);
/* Standard normal deviate from the world's xorshift64* generator (deterministic). */
double sim_gauss(sim_world *w);
#endif
