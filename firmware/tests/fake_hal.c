/* fake_hal.c - the unit tests' HAL (see fake_hal.h). Units: counts, duty steps, N, us. */
#include "fake_hal.h"

static int32_t enc(void *c, unsigned m, bool *err)
{
    fake_world *w = c;
    *err = w->enc_error[m] != 0;
    double p = w->pos[m];
    return (int32_t)(p >= 0.0 ? p + 0.5 : p - 0.5);
}
static void pwm(void *c, unsigned m, int32_t d) { ((fake_world *)c)->pwm[m] = d; }
static float load(void *c, unsigned m) { return ((fake_world *)c)->tension[m]; }
static uint32_t clk(void *c) { return ((fake_world *)c)->us; }
static size_t rd(void *c, uint8_t *b, size_t n) { return sim_queue_read(&((fake_world *)c)->line.to_fw, b, n); }
static size_t wr(void *c, const uint8_t *b, size_t n)
{
    fake_world *w = c;
    return sim_queue_write(&w->line, &w->line.to_host, b, n);
}

void fake_bind(fw_hal *h, fake_world *w)
{
    h->ctx = w; h->encoder_read = enc; h->pwm_write = pwm; h->load_cell_read_n = load;
    h->clock_us = clk; h->serial_read = rd; h->serial_write = wr;
}

void fake_world_init(fake_world *w)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        w->pos[m] = 0.0; w->pwm[m] = 0; w->tension[m] = 2.0f; w->enc_error[m] = 0; w->stuck[m] = 0;
    }
    sim_line_init(&w->line, 11);
    w->us = 0;
}

void fake_step(fake_world *w)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        if (!w->stuck[m]) {
            w->pos[m] += 0.5 * (double)w->pwm[m] * 1e-3;
        }
    }
    w->us += 1000u;
    sim_line_new_ms(&w->line);
}

void fake_controller_config(fw_controller_config *cfg, int stream)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_pid_gains g = {40.0f, 400.0f, 0.0f, 2.0f, (float)FW_PWM_MAX, 0.0f};
        cfg->gains[m] = g;
        cfg->tension_min_n[m] = 0.1f;
        cfg->tension_max_n[m] = 40.0f;
    }
    cfg->stream = stream;
}
