/* protocol.h - the framed serial protocol: frame layout, types, encoder and byte-wise decoder.
 * Frame: 0x7E, LEN (payload bytes, <= FW_FRAME_PAYLOAD_MAX), SEQ (u8, wraps), TYPE, payload,
 * CRC-16/CCITT-FALSE over LEN..payload (big-endian). Multi-byte fields little-endian.
 * Units inside payloads: ms, encoder counts, N x 100 (int16), as each type says. */
#ifndef FW_PROTOCOL_H
#define FW_PROTOCOL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include "fw_config.h"

#define FW_SOF 0x7Eu
#define FW_FRAME_OVERHEAD 6u

enum fw_frame_type {
    FW_FRAME_ROW = 1,    /* host->fw: u32 row index, u32 t_ms, 9 x i32 counts (44 bytes) */
    FW_FRAME_ACK = 2,    /* fw->host: u8 seq accepted, u32 rows buffered up to (exclusive) */
    FW_FRAME_NAK = 3,    /* fw->host: u8 seq expected next */
    FW_FRAME_STATE = 4,  /* fw->host: u8 state, u32 row, u32 t_ms, 9 x i32 counts (45 bytes) */
    FW_FRAME_LOG = 5     /* fw->host: one transition: u32 t_ms, u32 row, u8 motor, u8 from, u8 to, u8 code */
};

typedef struct fw_frame {
    uint8_t len, seq, type;
    uint8_t payload[FW_FRAME_PAYLOAD_MAX];
} fw_frame;

typedef struct fw_decoder {
    uint8_t stage;   /* 0 wait SOF, 1 LEN, 2 SEQ, 3 TYPE, 4 payload, 5 CRC hi, 6 CRC lo */
    uint8_t got;
    uint16_t crc_rx;
    fw_frame frame;
    uint32_t crc_errors, length_errors;
} fw_decoder;

enum fw_decode_result { FW_DECODE_MORE = 0, FW_DECODE_FRAME = 1, FW_DECODE_BAD = 2 };

/* Writes the frame into out (cap bytes); returns its size, 0 when it does not fit. */
size_t fw_frame_encode(const fw_frame *f, uint8_t *out, size_t cap);
void fw_decoder_init(fw_decoder *d);
/* Feed one byte; FW_DECODE_FRAME when d->frame holds a complete frame with a good CRC. */
int fw_decoder_push(fw_decoder *d, uint8_t byte);

void fw_put_u32(uint8_t *p, uint32_t v);
uint32_t fw_get_u32(const uint8_t *p);
#endif
