/* Test schedule in the format of `tendril schedule export` (format 2), written by hand for the
   unit tests: 4 rows, 100 ms apart; counts relative to the zero reference; times in ms. */
#ifndef TENDRIL_SCHEDULE_H
#define TENDRIL_SCHEDULE_H
#include <stdint.h>
#define TENDRIL_SCHEDULE_STEPS 4
#define TENDRIL_SCHEDULE_MOTORS 9
#define TENDRIL_SCHEDULE_DT_MS 100
#define TENDRIL_SCHEDULE_HEADER_FORMAT 2
#define TENDRIL_SCHEDULE_PLAN_SHA256 "843cf049408fe9248c16d01e44b339e9fba628766f4b5a15b644e1719ec2ca40"
#define TENDRIL_SCHEDULE_SCHEDULE_SHA256 "a7fb0883baaf1ace7878b653cbbe2f7f9925e2509e373ba351e861ad9de3ccdd"
#define TENDRIL_SCHEDULE_ROBOT_SHA256 "9d4b9390e29a614783047ac97ca5d82cfcfe9a624b7a897ff49919126f064207"
#define TENDRIL_SCHEDULE_SCENE_SHA256 "6375b002a64df6c50ba7bdf3522fe2cbb66e40843c49526e1ef9101b949fd4b2"
#define TENDRIL_SCHEDULE_VERIFY_VERDICT "PASS"
#define TENDRIL_SCHEDULE_CHECKED_AGAINST_PLANNED_SCENE 1
static const float tendril_schedule_counts_per_mm[TENDRIL_SCHEDULE_MOTORS] = {38.2f, 38.2f, 38.2f, 38.2f, 38.2f, 38.2f, 38.2f, 38.2f, 38.2f};
static const float tendril_schedule_rate_limit_counts_per_s[TENDRIL_SCHEDULE_MOTORS] = {200.0f, 200.0f, 200.0f, 200.0f, 200.0f, 200.0f, 200.0f, 200.0f, 200.0f};
static const int32_t tendril_schedule_count_min[TENDRIL_SCHEDULE_MOTORS] = {-360, -360, -360, -490, -490, -490, -715, -715, -715};
static const int32_t tendril_schedule_count_max[TENDRIL_SCHEDULE_MOTORS] = {360, 360, 360, 8588, 8588, 8588, 13015, 13015, 13015};
#define TENDRIL_SCHEDULE_HAS_TENSION_BANDS 1
static const float tendril_schedule_tension_min_n[TENDRIL_SCHEDULE_MOTORS] = {0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f};
static const float tendril_schedule_tension_max_n[TENDRIL_SCHEDULE_MOTORS] = {40.0f, 40.0f, 40.0f, 40.0f, 40.0f, 40.0f, 40.0f, 40.0f, 40.0f};
static const uint32_t tendril_schedule_t_ms[TENDRIL_SCHEDULE_STEPS] = {
  0, 100, 200, 300
};
static const int32_t tendril_schedule_counts[TENDRIL_SCHEDULE_STEPS][TENDRIL_SCHEDULE_MOTORS] = {
  {0, 0, 0, 0, 0, 0, 0, 0, 0},
  {10, -10, 5, 20, 0, 0, 15, -15, 1},
  {20, -20, 10, 20, 10, 0, 30, -10, 2},
  {20, -20, 10, 0, 20, 10, 30, 0, 3},
};
#endif /* TENDRIL_SCHEDULE_H */
