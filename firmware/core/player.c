/* player.c - interpolation of rows at the control rate. Units: ms, counts, counts/s. */
#include "player.h"

bool fw_player_start(fw_player *p, const fw_rows *rows)
{
    p->row = 0; p->have_b = 0;
    if (!fw_rows_get(rows, 0, &p->a)) {
        return false;
    }
    p->t_ms = p->a.t_ms;
    return true;
}

static void hold_at(const fw_row *r, float *sp, float *rate)
{
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        sp[m] = (float)r->c[m];
        rate[m] = 0.0f;
    }
}

int fw_player_sample(fw_player *p, const fw_rows *rows, float *sp, float *rate)
{
    while (1) {
        if (p->row + 1u >= rows->total) {
            hold_at(&p->a, sp, rate);
            return FW_PLAY_DONE;
        }
        if (!p->have_b) {
            if (!fw_rows_get(rows, p->row + 1u, &p->b)) {
                hold_at(&p->a, sp, rate);
                return FW_PLAY_WAIT;
            }
            p->have_b = 1;
        }
        if (p->t_ms < p->b.t_ms) {
            break;
        }
        p->a = p->b;           /* row + 1 reached: next segment */
        p->row++;
        p->have_b = 0;
    }
    uint32_t span = p->b.t_ms - p->a.t_ms;
    float f = (float)(p->t_ms - p->a.t_ms) / (float)span;
    for (unsigned m = 0; m < FW_MOTORS; m++) {
        float d = (float)(p->b.c[m] - p->a.c[m]);
        sp[m] = (float)p->a.c[m] + d * f;
        rate[m] = d * 1000.0f / (float)span;
    }
    return FW_PLAY_OK;
}

void fw_player_advance(fw_player *p)
{
    p->t_ms += FW_TICK_MS;
}
