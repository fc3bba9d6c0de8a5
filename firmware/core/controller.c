/* controller.c - one control tick. Units: ms, counts, counts/s, PWM duty steps, N. */
#include "controller.h"
#include "limits.h"

#define DT_S ((float)FW_TICK_MS / 1000.0f)

static void event_at(fw_controller *c, uint8_t ev, uint32_t row, uint8_t motor)
{
    uint8_t before = c->fsm.state;
    uint8_t after = fw_fsm_event(&c->fsm, ev, c->uptime_ms, row, motor);
    if (after == FW_CSTOP && before != FW_CSTOP && motor < FW_MOTORS) {
        c->drive_off[motor] = 1;                 /* the motor that faulted stops pulling */
    }
}

static void event(fw_controller *c, uint8_t ev, uint8_t motor)
{
    event_at(c, ev, c->player.row, motor);
}

int fw_controller_init(fw_controller *c, const fw_hal *hal, const fw_schedule *s, const fw_controller_config *cfg)
{
    c->hal = hal; c->sched = s; c->cfg = *cfg;
    c->uptime_ms = 0; c->hold_ms = 0; c->playing = 0;
    fw_fsm_init(&c->fsm);
    fw_supervisor_init(&c->sup);
    fw_link_init(&c->link);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        fw_pid_init(&c->pid[m], &cfg->gains[m]);
        c->drive_off[m] = 0; c->still_ticks[m] = 0; c->pwm[m] = 0; c->rate[m] = 0.0f;
        bool err = false;
        c->meas[m] = c->last_meas[m] = hal->encoder_read(hal->ctx, m, &err);
        c->sp[m] = (float)c->meas[m];
    }
    c->header_error = fw_header_check(s, &c->header_row, &c->header_motor);
    if (c->header_error == FW_HEADER_OK && s->streamed && !cfg->stream) {
        c->header_error = FW_HEADER_BLOCKS;      /* a streamed header has no rows to play from flash */
    }
    c->player.row = 0;
    if (c->header_error != FW_HEADER_OK) {
        event(c, FW_EV_HEADER_REFUSED, 255);
        return c->header_error;
    }
    if (cfg->stream) {
        fw_rows_init_stream(&c->rows, s->steps, s);
    } else {
        fw_rows_init_flash(&c->rows, s);
    }
    c->player.t_ms = 0; c->player.have_b = 0; c->playing = 0;
    return FW_HEADER_OK;
}

void fw_controller_bands(const fw_controller *c, float *lo, float *hi)
{
    const fw_schedule *s = c->sched;
    uint32_t k = c->player.row, k1 = (k + 1u < s->steps) ? k + 1u : k;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        if (s->row_tension_min_n != 0) {   /* the band of the segment: the wider of its two rows */
            float a = s->row_tension_min_n[k][m], b = s->row_tension_min_n[k1][m];
            float x = s->row_tension_max_n[k][m], y = s->row_tension_max_n[k1][m];
            lo[m] = a < b ? a : b; hi[m] = x > y ? x : y;
        } else if (s->tension_min_n != 0) {
            lo[m] = s->tension_min_n[m]; hi[m] = s->tension_max_n[m];
        } else {
            lo[m] = c->cfg.tension_min_n[m]; hi[m] = c->cfg.tension_max_n[m];
        }
    }
}

static void read_inputs(fw_controller *c)
{
    const fw_hal *h = c->hal;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        bool err = false;
        c->last_meas[m] = c->meas[m];
        c->meas[m] = h->encoder_read(h->ctx, m, &err);
        c->tension[m] = h->load_cell_read_n(h->ctx, m);
        if (err) {
            event(c, FW_EV_ENCODER_ERROR, (uint8_t)m);
        }
        if (!fw_position_ok(c->meas[m], c->sched->count_min[m], c->sched->count_max[m], FW_POSITION_TOL_COUNTS)) {
            event(c, FW_EV_POSITION_LIMIT, (uint8_t)m);
        }
    }
}

static int started(fw_controller *c)
{
    fw_row second;
    /* play once the first segment is in (row 0 and, when there is one, row 1) */
    if (!c->playing && (c->rows.total < 2u || fw_rows_get(&c->rows, 1u, &second))) {
        c->playing = fw_player_start(&c->player, &c->rows) ? 1 : 0;
    }
    return c->playing;
}

static void play(fw_controller *c)
{
    float sp[FW_MOTORS], rate[FW_MOTORS];
    uint8_t st = c->fsm.state;
    if (st != FW_OK && st != FW_HOLD) {
        for (unsigned m = 0; m < FW_MOTORS; m++) {
            c->rate[m] = 0.0f;                    /* frozen setpoints */
        }
        return;
    }
    if (!started(c)) {
        return;
    }
    int r = fw_player_sample(&c->player, &c->rows, sp, rate);
    if (r == FW_PLAY_WAIT) {
        event(c, FW_EV_ROW_LATE, 255);
        if (++c->hold_ms >= FW_HOLD_TIMEOUT_MS) {
            event(c, FW_EV_HOLD_TIMEOUT, 255);
        }
    } else {
        if (st == FW_HOLD) {
            event(c, FW_EV_ROW_ARRIVED, 255);
        }
        c->hold_ms = 0;
        if (r == FW_PLAY_DONE) {
            event(c, FW_EV_END, 255);
        } else {
            fw_player_advance(&c->player);
        }
    }
    if (c->player.row > 0u) {
        fw_rows_release(&c->rows, c->player.row);
    }
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        float prev = c->sp[m];
        c->sp[m] = fw_limit_setpoint(prev, sp[m], c->sched->rate_limit_counts_per_s[m], DT_S,
                                     c->sched->count_min[m], c->sched->count_max[m]);
        c->rate[m] = (r == FW_PLAY_OK) ? rate[m] : 0.0f;
    }
}

static void supervise(fw_controller *c)
{
    float lo[FW_MOTORS], hi[FW_MOTORS];
    fw_controller_bands(c, lo, hi);
    unsigned motor = 0;
    int ev = fw_supervisor_step(&c->sup, c->tension, lo, hi, &motor);
    if (ev == FW_TENSION_OVER) {
        event(c, FW_EV_OVER_TENSION, (uint8_t)motor);
    } else if (ev == FW_TENSION_SLACK) {
        event(c, FW_EV_SLACK, (uint8_t)motor);
    }
    const int32_t sat = (int32_t)(FW_NO_MOTION_PWM_FRACTION * (float)FW_PWM_MAX);
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        int still = c->meas[m] == c->last_meas[m] && (c->pwm[m] >= sat || c->pwm[m] <= -sat);
        c->still_ticks[m] = still ? c->still_ticks[m] + 1u : 0u;
        if (c->still_ticks[m] >= FW_NO_MOTION_MS / FW_TICK_MS) {
            event(c, FW_EV_NO_MOTION, (uint8_t)m);
        }
        float e = c->sp[m] - (float)c->meas[m];
        float lim = FW_TRACK_FAULT_MM * c->sched->counts_per_mm[m];
        if (!c->drive_off[m] && (e > lim || e < -lim)) {
            event(c, FW_EV_TRACKING, (uint8_t)m);
        }
    }
}

static void drive(fw_controller *c)
{
    const fw_hal *h = c->hal;
    int all_off = c->fsm.state == FW_ESTOP || c->fsm.state == FW_REFUSED;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        float u = fw_pid_step(&c->pid[m], c->sp[m], c->rate[m], (float)c->meas[m], DT_S);
        c->pwm[m] = (all_off || c->drive_off[m]) ? 0 : (int32_t)u;
        h->pwm_write(h->ctx, m, c->pwm[m]);
    }
}

void fw_controller_tick(fw_controller *c)
{
    if (c->fsm.state == FW_REFUSED) {
        for (unsigned m = 0; m < FW_MOTORS; m++) {
            c->hal->pwm_write(c->hal->ctx, m, 0);
        }
        return;
    }
    read_inputs(c);
    uint32_t row = 0;
    uint8_t motor = 255;
    uint8_t ev = fw_link_receive(&c->link, c->hal, &c->rows, c->sched, &row, &motor);
    if (ev != FW_EV_NONE) {
        event_at(c, ev, row, motor);            /* logged with the streamed row (a block's first row) */
    }
    play(c);
    supervise(c);
    drive(c);
    int report = (c->uptime_ms % FW_STATE_REPORT_MS) == 0u;
    fw_link_send(&c->link, c->hal, &c->fsm, report, c->player.row, c->player.t_ms, c->meas);
    c->uptime_ms += FW_TICK_MS;
}
