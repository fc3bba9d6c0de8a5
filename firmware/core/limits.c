/* limits.c - setpoint rate/position limiting. Units: counts, counts/s, s. */
#include "limits.h"

float fw_limit_setpoint(float prev, float sp, float rate, float dt_s, int32_t cmin, int32_t cmax)
{
    float step = rate * dt_s;
    if (sp > prev + step) {
        sp = prev + step;
    } else if (sp < prev - step) {
        sp = prev - step;
    }
    if (sp < (float)cmin) {
        sp = (float)cmin;
    } else if (sp > (float)cmax) {
        sp = (float)cmax;
    }
    return sp;
}

bool fw_position_ok(int32_t measured, int32_t cmin, int32_t cmax, int32_t tol)
{
    return measured >= cmin - tol && measured <= cmax + tol;
}
