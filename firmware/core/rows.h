/* rows.h - where the player takes rows from: the compiled-in schedule (flash) or the ring of
 * rows streamed over serial (schedules longer than flash). Units: ms, counts. */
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
    fw_row ring[FW_STREAM_ROWS];   /* streamed rows first..next-1 */
    uint32_t first, next;          /* row indices held: [first, next) */
    uint32_t total;                /* rows in the whole schedule (the header's steps) */
} fw_rows;

void fw_rows_init_flash(fw_rows *r, const fw_schedule *s);
void fw_rows_init_stream(fw_rows *r, uint32_t total);
bool fw_rows_get(const fw_rows *r, uint32_t k, fw_row *out);
/* Append streamed row k; false when k is not the next expected row or the ring is full. */
bool fw_rows_push(fw_rows *r, uint32_t k, const fw_row *row);
/* Forget streamed rows before k (the player no longer needs them). */
void fw_rows_release(fw_rows *r, uint32_t k);
#endif
