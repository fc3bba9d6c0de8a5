/* rows.h - where the player takes rows from: the compiled-in schedule (flash) or the ring of
 * rows streamed over serial (schedules longer than flash). With a streamed header the rows
 * received are staged in the ring and become visible to the player only when their whole
 * block matches the header's block table (CRC-32 and first-row time). Units: ms, counts. */
#ifndef FW_ROWS_H
#define FW_ROWS_H

#include <stdbool.h>
#include <stdint.h>
#include "fw_schedule.h"

typedef struct fw_row {
    uint32_t t_ms;
    int32_t c[FW_MOTORS];
} fw_row;

typedef struct fw_rows {
    const fw_schedule *flash;      /* non-NULL: rows from the header */
    const fw_schedule *table;      /* non-NULL: streamed header, blocks checked against its table */
    fw_row ring[FW_STREAM_ROWS];   /* verified rows first..next-1, then staged rows next..next+staged-1 */
    uint32_t first, next;          /* verified row indices held: [first, next) */
    uint32_t staged;               /* rows of the block being received (not playable) */
    uint32_t crc;                  /* running CRC-32 of the staged rows' ROW payloads */
    uint32_t total;                /* rows in the whole schedule (the header's steps) */
} fw_rows;

enum fw_push_result {
    FW_PUSH_REFUSED = 0,   /* not the next expected row, past the end, or the ring is full */
    FW_PUSH_STAGED,        /* held; its block is not complete yet */
    FW_PUSH_ACCEPTED,      /* the row (and its block) is now playable */
    FW_PUSH_BLOCK_BAD      /* the row completed a block that does not match the table: all dropped */
};

void fw_rows_init_flash(fw_rows *r, const fw_schedule *s);
/* Streamed rows; table: the streamed header (blocks checked) or NULL (each row playable at once). */
void fw_rows_init_stream(fw_rows *r, uint32_t total, const fw_schedule *table);
bool fw_rows_get(const fw_rows *r, uint32_t k, fw_row *out);
/* The index of the next row to receive (next + staged). */
uint32_t fw_rows_expected(const fw_rows *r);
/* The last row received (verified or staged), k = fw_rows_expected - 1; false when none. */
bool fw_rows_last(const fw_rows *r, fw_row *out);
/* Append streamed row k (with its 44-byte ROW payload, hashed for the block check). */
int fw_rows_push(fw_rows *r, uint32_t k, const fw_row *row, const uint8_t *payload);
/* Forget streamed rows before k (the player no longer needs them). */
void fw_rows_release(fw_rows *r, uint32_t k);
#endif
