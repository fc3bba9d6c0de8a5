/* limits.h - the header's rate and position limits applied to setpoints and checked on the
 * measured counts. Units: counts, counts/s, s. */
#ifndef FW_LIMITS_H
#define FW_LIMITS_H
#include <stdbool.h>
#include <stdint.h>
/* sp limited to move at most rate * dt (+ one count of interpolation slack) from prev and to
 * stay within [cmin, cmax]. */
float fw_limit_setpoint(float prev, float sp, float rate_counts_per_s, float dt_s, int32_t cmin, int32_t cmax);
/* Whether a measured count is within [cmin - tol, cmax + tol]. */
bool fw_position_ok(int32_t measured, int32_t cmin, int32_t cmax, int32_t tol);
#endif
