/* rows.c - row source: header arrays or the streamed ring. Units: ms, counts. */
#include "rows.h"

void fw_rows_init_flash(fw_rows *r, const fw_schedule *s)
{
    r->flash = s; r->first = 0; r->next = s->steps; r->total = s->steps;
}

void fw_rows_init_stream(fw_rows *r, uint32_t total)
{
    r->flash = 0; r->first = 0; r->next = 0; r->total = total;
}

bool fw_rows_get(const fw_rows *r, uint32_t k, fw_row *out)
{
    if (k < r->first || k >= r->next) {
        return false;
    }
    if (r->flash != 0) {
        out->t_ms = r->flash->t_ms[k];
        for (unsigned m = 0; m < FW_MOTORS; m++) {
            out->c[m] = r->flash->counts[k][m];
        }
    } else {
        *out = r->ring[k % FW_STREAM_ROWS];
    }
    return true;
}

bool fw_rows_push(fw_rows *r, uint32_t k, const fw_row *row)
{
    if (r->flash != 0 || k != r->next || k >= r->total || r->next - r->first >= FW_STREAM_ROWS) {
        return false;
    }
    r->ring[k % FW_STREAM_ROWS] = *row;
    r->next++;
    return true;
}

void fw_rows_release(fw_rows *r, uint32_t k)
{
    if (r->flash == 0 && k > r->first) {
        r->first = (k < r->next) ? k : r->next;
    }
}
