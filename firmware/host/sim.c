/* sim.c - the host simulation loop: the firmware core (compiled with the plan's schedule.h)
 * against the plant at 1 kHz, the host streaming the rows over the simulated serial line,
 * faults injected at a schedule time, and the statistics simulate.py reports. Static storage
 * only. Units: s, ms, us (tick timing, host wall clock), counts, N. */
#define _POSIX_C_SOURCE 199309L
#include "sim.h"
#include <math.h>
#include <time.h>
#include "hal_host.h"
#include "streamer.h"
#include "../core/schedule_flash.h"

static fw_controller ctl;
static sim_world world;
static sim_streamer host;
static fw_hal hal;
static uint32_t tick_hist[1001];   /* ticks by whole us, the last bin: 1000 us or more */

uint32_t sim_steps(void)
{
    return fw_flash_schedule()->steps;
}

/* planned count and tension of motor m at the controller's schedule time */
static void plan_at(const fw_schedule *s, const double *t0, unsigned m, double *c, double *t)
{
    uint32_t k = ctl.player.row, k1 = (k + 1u < s->steps) ? k + 1u : k;
    double f = 0.0;
    if (k1 != k && ctl.player.t_ms > s->t_ms[k]) {
        f = (double)(ctl.player.t_ms - s->t_ms[k]) / (double)(s->t_ms[k1] - s->t_ms[k]);
        f = f > 1.0 ? 1.0 : f;
    }
    *c = s->counts[k][m] + f * (double)(s->counts[k1][m] - s->counts[k][m]);
    *t = t0[9u * k + m] + f * (t0[9u * k1 + m] - t0[9u * k + m]);
}

static void init_world(const sim_config *cfg, const fw_schedule *s)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        sim_motor *mo = &world.motor[m];
        mo->p = cfg->motor[m];
        mo->theta_rad = sim_theta_of_counts(&mo->p, (double)s->counts[0][m]);
        mo->omega_rad_s = 0.0; mo->stalled = 0; mo->snapped = 0;
        mo->jam_rate_n_per_s = 0.0; mo->jam_extra_n = 0.0;
        mo->tension_n = sim_tension(mo, (double)s->counts[0][m], cfg->t0_n[m]);
        world.pwm[m] = 0; world.encoder_frozen[m] = 0; world.encoder_error[m] = 0;
    }
    world.rng = 0x9E3779B97F4A7C15ull ^ ((uint64_t)cfg->seed * 0xD1B54A32D192ED03ull);
    if (world.rng == 0u) { world.rng = 1u; }
    world.tick_us = 0;
    sim_line_init(&world.line, cfg->bytes_per_ms);
}

static void inject(const sim_config *cfg, const fw_schedule *s, int *done, sim_result *r)
{
    if (*done || cfg->fault == SIM_FAULT_NONE || cfg->fault == SIM_FAULT_LATE_ROW) {
        return;
    }
    if ((double)(ctl.player.t_ms - s->t_ms[0]) < cfg->fault_t_s * 1000.0 || !ctl.playing) {
        return;
    }
    unsigned m = (unsigned)cfg->fault_motor;
    sim_motor *mo = &world.motor[m];
    switch (cfg->fault) {
    case SIM_FAULT_STALL: mo->stalled = 1; break;
    case SIM_FAULT_ENCODER_LOSS: world.encoder_frozen[m] = 1; world.frozen_count[m] = sim_encoder(mo); break;
    case SIM_FAULT_SNAP: mo->snapped = 1; break;
    case SIM_FAULT_JAM: mo->jam_rate_n_per_s = cfg->jam_rate_n_per_s; break;
    default: world.line.cut = 1; break;
    }
    *done = 1;
    r->fault_at_s = (double)world.tick_us / 1e6;
}

static void init_result(sim_result *r)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        r->track_err_max[m] = 0.0; r->track_err_t_s[m] = 0.0; r->tension_min[m] = INFINITY; r->tension_max[m] = -INFINITY;
        r->band_margin_low[m] = INFINITY; r->band_margin_high[m] = INFINITY;
        r->counts_min[m] = INFINITY; r->counts_max[m] = -INFINITY; r->speed_max[m] = 0.0;
    }
    r->fault_at_s = -1.0;
    r->n_samples = 0; r->tick_us_max = 0.0; r->tick_us_mean = 0.0;
}

static void stats(sim_result *r, uint64_t tick, double *win_start)
{
    float lo[FW_MOTORS], hi[FW_MOTORS];
    fw_controller_bands(&ctl, lo, hi);
    int active = ctl.fsm.state == FW_OK || ctl.fsm.state == FW_HOLD;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        double t = world.motor[m].tension_n, c = sim_counts_exact(&world.motor[m]);
        if (active) {
            double e = fabs((double)ctl.sp[m] - (double)ctl.meas[m]);
            if (e > r->track_err_max[m]) {
                r->track_err_max[m] = e;
                r->track_err_t_s[m] = (double)tick / 1000.0;
            }
        }
        r->tension_min[m] = fmin(r->tension_min[m], t);
        r->tension_max[m] = fmax(r->tension_max[m], t);
        r->band_margin_low[m] = fmin(r->band_margin_low[m], t - lo[m]);
        r->band_margin_high[m] = fmin(r->band_margin_high[m], hi[m] - t);
        r->counts_min[m] = fmin(r->counts_min[m], c);
        r->counts_max[m] = fmax(r->counts_max[m], c);
        if (tick % 10u == 0u) {
            double v = fabs(c - win_start[m]) * 100.0;
            r->speed_max[m] = fmax(r->speed_max[m], v);
            win_start[m] = c;
        }
    }
}

static void sample(const sim_config *cfg, sim_result *r, uint64_t tick)
{
    if (tick % cfg->sample_every_ms != 0u || r->n_samples >= r->max_samples) {
        return;
    }
    double *row = r->samples + (size_t)r->n_samples * (2u + 4u * FW_MOTORS);
    row[0] = (double)tick / 1000.0;
    row[1] = ctl.fsm.state;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        row[2 + m] = ctl.sp[m];
        row[2 + FW_MOTORS + m] = sim_counts_exact(&world.motor[m]);
        row[2 + 2 * FW_MOTORS + m] = world.motor[m].tension_n;
        row[2 + 3 * FW_MOTORS + m] = world.pwm[m];
    }
    r->n_samples++;
}

static double timed_tick(void)
{
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    fw_controller_tick(&ctl);
    clock_gettime(CLOCK_MONOTONIC, &b);
    return (double)(b.tv_sec - a.tv_sec) * 1e6 + (double)(b.tv_nsec - a.tv_nsec) / 1e3;
}

static void step_plant(const sim_config *cfg, const fw_schedule *s)
{
    double dt = 1e-3 / (double)cfg->substeps;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        double c, t0;
        plan_at(s, cfg->t0_n, m, &c, &t0);
        for (uint32_t i = 0; i < cfg->substeps; i++) {
            sim_motor_step(&world.motor[m], (double)world.pwm[m] / (double)FW_PWM_MAX, c, t0, dt);
        }
    }
}

static void record_rows(const fw_schedule *s, sim_result *r, uint32_t *k)
{
    while (*k < s->steps && ctl.playing && ctl.player.t_ms >= s->t_ms[*k] &&
           (ctl.fsm.state == FW_OK || ctl.fsm.state == FW_DONE)) {
        for (unsigned m = 0; m < FW_MOTORS; m++) {
            r->row_counts[9u * *k + m] = sim_counts_exact(&world.motor[m]);
        }
        r->row_reached[*k] = 1;
        (*k)++;
    }
}

static void late_row(const sim_config *cfg, const fw_schedule *s, uint32_t *held_ms, sim_result *r)
{
    if (cfg->fault != SIM_FAULT_LATE_ROW || host.withheld == UINT32_MAX) {
        return;
    }
    if (ctl.fsm.state == FW_HOLD && ++*held_ms >= (uint32_t)(cfg->late_row_delay_s * 1000.0 + 0.5)) {
        host.withheld = UINT32_MAX;             /* the late row goes out now */
        r->fault_at_s = (double)world.tick_us / 1e6 - cfg->late_row_delay_s;
    }
    (void)s;
}

static uint32_t first_row_after(const fw_schedule *s, double t_s)
{
    for (uint32_t k = 1; k < s->steps; k++) {
        if ((double)(s->t_ms[k] - s->t_ms[0]) >= t_s * 1000.0) {
            return k;
        }
    }
    return s->steps - 1u;
}

/* The rows as the host holds them: the flash header's, or for a streamed header the caller's
 * arrays. The controller gets the compiled-in header, streamed or not. */
static const fw_schedule *host_view(const sim_config *cfg)
{
    static fw_schedule host_rows;
    host_rows = *fw_flash_schedule();
    if (cfg->rows_t_ms != 0 && cfg->rows_counts != 0) {
        host_rows.t_ms = cfg->rows_t_ms;
        host_rows.counts = (const int32_t (*)[FW_MOTORS])cfg->rows_counts;
    }
    return &host_rows;
}

int sim_run(const sim_config *cfg, sim_result *r)
{
    const fw_schedule *s = host_view(cfg);
    if (s->t_ms == 0) {
        r->header_error = FW_HEADER_BLOCKS;              /* a streamed header and no rows to stream */
        r->final_state = FW_REFUSED;
        return 1;
    }
    init_world(cfg, s);
    init_result(r);
    sim_hal_bind(&hal, &world);
    sim_streamer_init(&host, s, cfg->lead_rows, cfg->corrupt_every);
    if (cfg->fault == SIM_FAULT_LATE_ROW) {
        host.withheld = first_row_after(s, cfg->fault_t_s);
    }
    fw_controller_config fc;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fc.gains[m] = cfg->gains[m]; fc.tension_min_n[m] = cfg->tension_min_n[m]; fc.tension_max_n[m] = cfg->tension_max_n[m];
    }
    for (uint32_t k = 0; k < s->steps; k++) { r->row_reached[k] = 0; }
    fc.stream = 1;
    r->header_error = (uint32_t)fw_controller_init(&ctl, &hal, fw_flash_schedule(), &fc);
    r->header_row = ctl.header_row; r->header_motor = ctl.header_motor;
    for (unsigned b = 0; b <= 1000u; b++) { tick_hist[b] = 0; }
    uint64_t limit = (uint64_t)(s->t_ms[s->steps - 1u] - s->t_ms[0]) + 30000u;
    uint64_t end = UINT64_MAX, tick = 0;
    uint32_t krec = 0, held = 0;
    int injected = 0;
    double win[FW_MOTORS], tsum = 0.0;
    for (unsigned m = 0; m < FW_MOTORS; m++) { win[m] = sim_counts_exact(&world.motor[m]); }
    for (; tick < limit && tick < end; tick++) {
        world.tick_us = tick * 1000u;
        sim_line_new_ms(&world.line);
        sim_streamer_tick(&host, &world.line);
        inject(cfg, s, &injected, r);
        late_row(cfg, s, &held, r);
        double us = timed_tick();
        tsum += us;
        tick_hist[us >= 1000.0 ? 1000 : (unsigned)us]++;
        r->tick_us_max = us > r->tick_us_max ? us : r->tick_us_max;
        if (ctl.fsm.state != FW_OK && ctl.fsm.state != FW_HOLD) {
            for (unsigned m = 0; m < FW_MOTORS; m++) {
                world.motor[m].jam_rate_n_per_s = 0.0;   /* the robot stopped: nothing drags the caught tendon */
            }
        }
        step_plant(cfg, s);
        stats(r, tick, win);
        record_rows(s, r, &krec);
        sample(cfg, r, tick);
        uint8_t st = ctl.fsm.state;
        if (end == UINT64_MAX && (st == FW_DONE || st == FW_CSTOP || st == FW_ESTOP || st == FW_REFUSED)) {
            end = tick + (uint64_t)(cfg->settle_s * 1000.0);
        }
    }
    r->tick_us_mean = tick ? tsum / (double)tick : 0.0;
    uint64_t seen = 0;
    r->tick_us_p999 = 1000.0;
    for (unsigned b = 0; b <= 1000u; b++) {
        seen += tick_hist[b];
        if ((double)seen >= 0.999 * (double)tick) { r->tick_us_p999 = (double)(b + 1u); break; }
    }
    r->end_t_s = (double)tick / 1000.0;
    r->final_state = ctl.fsm.state;
    r->log_count = ctl.fsm.count; r->log_dropped = ctl.fsm.dropped; r->log_frames_received = host.log_frames;
    for (uint32_t i = 0; i < ctl.fsm.count; i++) { r->log[i] = ctl.fsm.log[i]; }
    r->naks = ctl.link.naks_sent; r->crc_errors = ctl.link.dec.crc_errors; r->rows_rejected = ctl.link.rows_rejected;
    r->blocks_rejected = ctl.link.blocks_rejected;
    return 0;
}
