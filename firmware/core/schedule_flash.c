/* schedule_flash.c - compiles the exported schedule.h (format 2, name prefix tendril_schedule)
 * in unchanged and presents it as an fw_schedule. Refuses, at compile time, a header without
 * TENDRIL_SCHEDULE_HEADER_FORMAT 2. A streamed header (TENDRIL_SCHEDULE_STREAMED 1) brings no rows,
 * its block table instead. Units as schedule.h: ms, counts, counts/s, N. */
#include "schedule_flash.h"
#include "schedule.h"

#if !defined(TENDRIL_SCHEDULE_HEADER_FORMAT)
#error "schedule.h has no TENDRIL_SCHEDULE_HEADER_FORMAT: a format-1 header; re-export it with tendril schedule export"
#elif TENDRIL_SCHEDULE_HEADER_FORMAT != 2
#error "schedule.h: TENDRIL_SCHEDULE_HEADER_FORMAT is not 2, the only format this firmware understands"
#endif
#if TENDRIL_SCHEDULE_MOTORS != 9
#error "schedule.h: TENDRIL_SCHEDULE_MOTORS must be 9"
#endif

static const fw_schedule flash_schedule = {
    TENDRIL_SCHEDULE_HEADER_FORMAT, TENDRIL_SCHEDULE_STEPS, TENDRIL_SCHEDULE_MOTORS,
    TENDRIL_SCHEDULE_PLAN_SHA256, TENDRIL_SCHEDULE_SCHEDULE_SHA256, TENDRIL_SCHEDULE_ROBOT_SHA256,
    TENDRIL_SCHEDULE_SCENE_SHA256, TENDRIL_SCHEDULE_VERIFY_VERDICT, TENDRIL_SCHEDULE_CHECKED_AGAINST_PLANNED_SCENE,
#if defined(TENDRIL_SCHEDULE_STREAMED) && TENDRIL_SCHEDULE_STREAMED
    0, 0,
#else
    tendril_schedule_t_ms, tendril_schedule_counts,
#endif
    tendril_schedule_counts_per_mm, tendril_schedule_rate_limit_counts_per_s,
    tendril_schedule_count_min, tendril_schedule_count_max,
#if defined(TENDRIL_SCHEDULE_HAS_TENSION_BANDS) && TENDRIL_SCHEDULE_HAS_TENSION_BANDS
    tendril_schedule_tension_min_n, tendril_schedule_tension_max_n,
#else
    0, 0,
#endif
#if defined(TENDRIL_SCHEDULE_HAS_ROW_TENSION_BANDS) && TENDRIL_SCHEDULE_HAS_ROW_TENSION_BANDS
    tendril_schedule_row_tension_min_n, tendril_schedule_row_tension_max_n,
#else
    0, 0,
#endif
#if defined(TENDRIL_SCHEDULE_STREAMED) && TENDRIL_SCHEDULE_STREAMED
    1, TENDRIL_SCHEDULE_BLOCK_ROWS, TENDRIL_SCHEDULE_BLOCKS, tendril_schedule_block_t0_ms, tendril_schedule_block_crc32,
#else
    0, 0, 0, 0, 0,
#endif
};

const fw_schedule *fw_flash_schedule(void)
{
    return &flash_schedule;
}
