/* rows.c - row source: header arrays or the streamed ring with its block check. Units: ms, counts. */
#include "rows.h"
#include "crc32.h"

#define ROW_PAYLOAD 44u

void fw_rows_init_flash(fw_rows *r, const fw_schedule *s)
{
    r->flash = s; r->table = 0; r->first = 0; r->next = s->steps; r->staged = 0; r->total = s->steps;
    r->crc = FW_CRC32_INIT;
}

void fw_rows_init_stream(fw_rows *r, uint32_t total, const fw_schedule *table)
{
    r->flash = 0; r->table = (table != 0 && table->streamed) ? table : 0;
    r->first = 0; r->next = 0; r->staged = 0; r->total = total; r->crc = FW_CRC32_INIT;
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

uint32_t fw_rows_expected(const fw_rows *r)
{
    return r->next + r->staged;
}

bool fw_rows_last(const fw_rows *r, fw_row *out)
{
    uint32_t k = fw_rows_expected(r);
    if (r->flash != 0 || k == 0u || k - 1u < r->first) {
        return false;
    }
    *out = r->ring[(k - 1u) % FW_STREAM_ROWS];
    return true;
}

/* The block being staged is complete: playable when it matches the table, else dropped. */
static int close_block(fw_rows *r)
{
    const fw_schedule *s = r->table;
    uint32_t b = r->next / s->block_rows;
    uint32_t crc = fw_crc32_final(r->crc);
    int ok = b < s->blocks && crc == s->block_crc32[b] && r->ring[r->next % FW_STREAM_ROWS].t_ms == s->block_t0_ms[b];
    if (ok) {
        r->next += r->staged;
    }
    r->staged = 0;
    r->crc = FW_CRC32_INIT;
    return ok ? FW_PUSH_ACCEPTED : FW_PUSH_BLOCK_BAD;
}

int fw_rows_push(fw_rows *r, uint32_t k, const fw_row *row, const uint8_t *payload)
{
    if (r->flash != 0 || k != fw_rows_expected(r) || k >= r->total || k - r->first >= FW_STREAM_ROWS) {
        return FW_PUSH_REFUSED;
    }
    r->ring[k % FW_STREAM_ROWS] = *row;
    if (r->table == 0) {
        r->next++;
        return FW_PUSH_ACCEPTED;
    }
    r->crc = fw_crc32_update(r->crc, payload, ROW_PAYLOAD);
    r->staged++;
    uint32_t block_end = (r->next / r->table->block_rows + 1u) * r->table->block_rows;
    if (k + 1u == block_end || k + 1u == r->total) {
        return close_block(r);
    }
    return FW_PUSH_STAGED;
}

void fw_rows_release(fw_rows *r, uint32_t k)
{
    if (r->flash == 0 && k > r->first) {
        r->first = (k < r->next) ? k : r->next;
    }
}
