/* hal_host.c - HAL adapter for the host simulation. Units: counts, PWM duty steps, N, us. */
#include "hal_host.h"
#include <math.h>

static double uniform(sim_world *w)
{
    w->rng ^= w->rng >> 12; w->rng ^= w->rng << 25; w->rng ^= w->rng >> 27;
    uint64_t x = w->rng * 2685821657736338717ull;
    return ((double)(x >> 11) + 0.5) / 9007199254740992.0;
}

double sim_gauss(sim_world *w)
{
    double u1 = uniform(w), u2 = uniform(w);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static int32_t enc(void *ctx, unsigned m, bool *error)
{
    sim_world *w = ctx;
    *error = w->encoder_error[m] != 0;
    w->encoder_error[m] = 0;
    return w->encoder_frozen[m] ? w->frozen_count[m] : sim_encoder(&w->motor[m]);
}

static void pwm(void *ctx, unsigned m, int32_t duty)
{
    ((sim_world *)ctx)->pwm[m] = duty;
}

static float load(void *ctx, unsigned m)
{
    sim_world *w = ctx;
    return (float)(w->motor[m].tension_n + w->motor[m].p.load_noise_n * sim_gauss(w));
}

static uint32_t clock_us(void *ctx)
{
    return (uint32_t)((sim_world *)ctx)->tick_us;
}

static size_t ser_read(void *ctx, uint8_t *buf, size_t cap)
{
    return sim_queue_read(&((sim_world *)ctx)->line.to_fw, buf, cap);
}

static size_t ser_write(void *ctx, const uint8_t *buf, size_t len)
{
    sim_world *w = ctx;
    return sim_queue_write(&w->line, &w->line.to_host, buf, len);
}

void sim_hal_bind(fw_hal *hal, sim_world *w)
{
    hal->ctx = w; hal->encoder_read = enc; hal->pwm_write = pwm; hal->load_cell_read_n = load;
    hal->clock_us = clock_us; hal->serial_read = ser_read; hal->serial_write = ser_write;
}
