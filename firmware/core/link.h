/* link.h - the controller's end of the serial protocol: ROW frames in (checked against the
 * header's limits, acknowledged, NAK'd when out of order or damaged), ACK/NAK, STATE and LOG
 * frames out; with a streamed header, rows are playable only once their block matches the
 * header's block table (rows.h). Units: ms, counts; bytes on the wire as protocol.h says. */
#ifndef FW_LINK_H
#define FW_LINK_H
#include "faults.h"
#include "hal.h"
#include "protocol.h"
#include "rows.h"

typedef struct fw_link {
    fw_decoder dec;
    uint8_t tx[FW_TX_BUF];
    uint32_t tx_len;
    uint32_t log_sent;          /* log entries already sent as LOG frames */
    uint32_t rows_rejected;     /* streamed rows that broke the limits */
    uint32_t blocks_rejected;   /* streamed blocks that did not match the header's block table */
    uint32_t naks_sent;
    uint8_t tx_seq;
} fw_link;

void fw_link_init(fw_link *l);
/* Reads the serial bytes of this tick into rows. Returns FW_EV_ROW_INVALID (with *motor, *row)
 * when a streamed row breaks the header's limits (checked against the row before it, also
 * across blocks), FW_EV_BLOCK_INVALID (*row: the block's first row, *motor 255) when a
 * completed block does not match the streamed header's table, else FW_EV_NONE. */
uint8_t fw_link_receive(fw_link *l, const fw_hal *hal, fw_rows *rows, const fw_schedule *s,
                        uint32_t *row, uint8_t *motor);
/* Queues LOG frames for new log entries and, when due, a STATE frame; writes what the HAL takes. */
void fw_link_send(fw_link *l, const fw_hal *hal, const fw_fsm *f, int send_state, uint32_t row,
                  uint32_t t_ms, const int32_t *counts);
#endif
