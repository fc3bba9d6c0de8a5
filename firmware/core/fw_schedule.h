/* fw_schedule.h - the schedule as the core sees it: the contents of a format-2 schedule.h
 * (times in ms, counts relative to the zero reference, counts per mm, rate limits in counts/s,
 * position limits in counts, optional tension bands in N) and the start-up check of it. */
#ifndef FW_SCHEDULE_H
#define FW_SCHEDULE_H

#include <stdint.h>
#include "fw_config.h"

typedef struct fw_schedule {
    int format;                       /* UP_HEADER_FORMAT: the core understands 2 */
    uint32_t steps, motors;
    const char *plan_sha256, *schedule_sha256, *robot_sha256, *scene_sha256, *verdict;
    int checked_against_planned_scene;
    const uint32_t *t_ms;             /* [steps] */
    const int32_t (*counts)[FW_MOTORS];
    const float *counts_per_mm, *rate_limit_counts_per_s;   /* [FW_MOTORS] */
    const int32_t *count_min, *count_max;
    const float *tension_min_n, *tension_max_n;             /* NULL: no fixed bands in the header */
    const float (*row_tension_min_n)[FW_MOTORS];            /* NULL: no per-row bands */
    const float (*row_tension_max_n)[FW_MOTORS];
    /* streamed header (UP_STREAMED 1): t_ms and counts NULL; the rows come over serial in
     * blocks of block_rows rows, block b holding rows b*block_rows.. (the last may be short),
     * each checked against block_crc32[b] (CRC-32 of its ROW payloads) and block_t0_ms[b]
     * (its first row's time) before any of its rows is played */
    int streamed;
    uint32_t block_rows, blocks;
    const uint32_t *block_t0_ms, *block_crc32;   /* [blocks] */
} fw_schedule;

enum fw_header_error {
    FW_HEADER_OK = 0,
    FW_HEADER_FORMAT,        /* not format 2 */
    FW_HEADER_SHAPE,         /* steps 0 or motors != 9 */
    FW_HEADER_HASH,          /* a hash is not 64 lower-case hex digits */
    FW_HEADER_VERDICT,       /* verdict is not "PASS" */
    FW_HEADER_LIMITS,        /* counts per mm or rate <= 0, count_min > count_max, band min > max */
    FW_HEADER_TIME,          /* times do not increase */
    FW_HEADER_ROW_RANGE,     /* a row outside the position limits */
    FW_HEADER_ROW_RATE,      /* a row step faster than the rate limit */
    FW_HEADER_BLOCKS         /* streamed: block_rows outside 2..FW_STREAM_ROWS/4, blocks != ceil(steps/block_rows),
                                a table missing, or block times not increasing; or rows in a streamed header */
};

/* The first problem found (FW_HEADER_OK when none); *row and *motor say where (-1 if n/a). */
int fw_header_check(const fw_schedule *s, int32_t *row, int32_t *motor);
/* Whether row k (counts c, time t_ms) may follow the previous row (t_prev, c_prev) under s's
 * limits: FW_HEADER_OK, FW_HEADER_TIME, FW_HEADER_ROW_RANGE or FW_HEADER_ROW_RATE. */
int fw_row_check(const fw_schedule *s, uint32_t t_prev, const int32_t *c_prev, uint32_t t_ms,
                 const int32_t *c, int32_t *motor);
#endif
