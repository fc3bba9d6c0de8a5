/* header_check.c - refuses a schedule header the core does not understand or whose rows
 * break the header's own limits. Units: ms, counts, counts/s, N. */
#include "fw_schedule.h"

static int is_hash(const char *h)
{
    if (h == 0) {
        return 0;
    }
    unsigned n = 0;
    for (; h[n] != '\0'; n++) {
        char c = h[n];
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) {
            return 0;
        }
    }
    return n == 64u;
}

static int is_pass(const char *v)
{
    return v != 0 && v[0] == 'P' && v[1] == 'A' && v[2] == 'S' && v[3] == 'S' && v[4] == '\0';
}

int fw_row_check(const fw_schedule *s, uint32_t t_prev, const int32_t *c_prev, uint32_t t_ms,
                 const int32_t *c, int32_t *motor)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        *motor = (int32_t)m;
        if (c[m] < s->count_min[m] || c[m] > s->count_max[m]) {
            return FW_HEADER_ROW_RANGE;
        }
    }
    *motor = -1;
    if (c_prev == 0) {
        return FW_HEADER_OK;
    }
    if (t_ms <= t_prev) {
        return FW_HEADER_TIME;
    }
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        int64_t jump = (int64_t)c[m] - (int64_t)c_prev[m];
        if (jump < 0) {
            jump = -jump;
        }
        /* the times are rounded to whole ms: allow the rounding (1 ms) and one count */
        double allowed = (double)s->rate_limit_counts_per_s[m] * ((double)(t_ms - t_prev) + 1.0) / 1000.0 + 1.0;
        if ((double)jump > allowed) {
            *motor = (int32_t)m;
            return FW_HEADER_ROW_RATE;
        }
    }
    return FW_HEADER_OK;
}

static int check_limits(const fw_schedule *s, int32_t *motor)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        *motor = (int32_t)m;
        if (!(s->counts_per_mm[m] > 0.0f) || !(s->rate_limit_counts_per_s[m] > 0.0f) ||
            s->count_min[m] > s->count_max[m]) {
            return FW_HEADER_LIMITS;
        }
        if (s->tension_min_n != 0 && !(s->tension_min_n[m] <= s->tension_max_n[m])) {
            return FW_HEADER_LIMITS;
        }
    }
    *motor = -1;
    return FW_HEADER_OK;
}

static int check_blocks(const fw_schedule *s, int32_t *row)
{
    uint32_t b = s->block_rows;
    if (b < 2u || b > FW_STREAM_ROWS / 4u || s->blocks != (s->steps + b - 1u) / b || s->block_t0_ms == 0 ||
        s->block_crc32 == 0 || s->t_ms != 0 || s->counts != 0 || s->row_tension_min_n != 0) {
        return FW_HEADER_BLOCKS;
    }
    for (uint32_t k = 1; k < s->blocks; k++) {
        if (s->block_t0_ms[k] <= s->block_t0_ms[k - 1u]) {
            *row = (int32_t)(k * b);
            return FW_HEADER_BLOCKS;
        }
    }
    return FW_HEADER_OK;
}

int fw_header_check(const fw_schedule *s, int32_t *row, int32_t *motor)
{
    *row = -1;
    *motor = -1;
    if (s->format != 2) {
        return FW_HEADER_FORMAT;
    }
    if (s->steps == 0u || s->motors != FW_MOTORS) {
        return FW_HEADER_SHAPE;
    }
    if (!is_hash(s->plan_sha256) || !is_hash(s->schedule_sha256) || !is_hash(s->robot_sha256) ||
        !is_hash(s->scene_sha256)) {
        return FW_HEADER_HASH;
    }
    if (!is_pass(s->verdict)) {
        return FW_HEADER_VERDICT;
    }
    int e = check_limits(s, motor);
    if (e != FW_HEADER_OK) {
        return e;
    }
    if (s->streamed) {
        return check_blocks(s, row);      /* the rows are checked as they arrive (rows.c, link.c) */
    }
    for (uint32_t k = 0; k < s->steps; k++) {
        *row = (int32_t)k;
        e = fw_row_check(s, k ? s->t_ms[k - 1] : 0u, k ? s->counts[k - 1] : 0, s->t_ms[k], s->counts[k], motor);
        if (e != FW_HEADER_OK) {
            return e;
        }
    }
    *row = -1;
    return FW_HEADER_OK;
}
