/* protocol.c - frame encoding and the byte-wise decoder (resynchronises on the next 0x7E after
 * a bad length or CRC). No units: bytes. */
#include "protocol.h"
#include "crc16.h"

void fw_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

uint32_t fw_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

size_t fw_frame_encode(const fw_frame *f, uint8_t *out, size_t cap)
{
    size_t n = (size_t)f->len + FW_FRAME_OVERHEAD;
    if (f->len > FW_FRAME_PAYLOAD_MAX || n > cap) {
        return 0;
    }
    out[0] = FW_SOF; out[1] = f->len; out[2] = f->seq; out[3] = f->type;
    for (size_t i = 0; i < f->len; i++) {
        out[4 + i] = f->payload[i];
    }
    uint16_t crc = fw_crc16(out + 1, (size_t)f->len + 3u);
    out[4 + f->len] = (uint8_t)(crc >> 8);
    out[5 + f->len] = (uint8_t)crc;
    return n;
}

void fw_decoder_init(fw_decoder *d)
{
    d->stage = 0; d->got = 0; d->crc_rx = 0; d->crc_errors = 0; d->length_errors = 0;
    d->frame.len = 0; d->frame.seq = 0; d->frame.type = 0;
}

static uint16_t frame_crc(const fw_frame *f)
{
    uint16_t crc = 0xFFFFu;
    crc = fw_crc16_update(crc, f->len);
    crc = fw_crc16_update(crc, f->seq);
    crc = fw_crc16_update(crc, f->type);
    for (unsigned i = 0; i < f->len; i++) {
        crc = fw_crc16_update(crc, f->payload[i]);
    }
    return crc;
}

int fw_decoder_push(fw_decoder *d, uint8_t b)
{
    switch (d->stage) {
    case 0: if (b == FW_SOF) { d->stage = 1; } return FW_DECODE_MORE;
    case 1:
        if (b > FW_FRAME_PAYLOAD_MAX) { d->length_errors++; d->stage = (b == FW_SOF) ? 1 : 0; return FW_DECODE_BAD; }
        d->frame.len = b; d->stage = 2; return FW_DECODE_MORE;
    case 2: d->frame.seq = b; d->stage = 3; return FW_DECODE_MORE;
    case 3: d->frame.type = b; d->got = 0; d->stage = (d->frame.len > 0) ? 4 : 5; return FW_DECODE_MORE;
    case 4:
        d->frame.payload[d->got++] = b;
        if (d->got >= d->frame.len) { d->stage = 5; }
        return FW_DECODE_MORE;
    case 5: d->crc_rx = (uint16_t)(b << 8); d->stage = 6; return FW_DECODE_MORE;
    default:
        d->crc_rx = (uint16_t)(d->crc_rx | b);
        d->stage = 0;
        if (d->crc_rx != frame_crc(&d->frame)) { d->crc_errors++; return FW_DECODE_BAD; }
        return FW_DECODE_FRAME;
    }
}
