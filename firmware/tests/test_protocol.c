/* test_protocol.c - CRC-16/CCITT-FALSE against its published check value and frames: round
 * trip, a damaged byte refused, resynchronisation on the next frame. Units: bytes. */
#include "check.h"
#include "crc16.h"
#include "protocol.h"

static int decode_all(fw_decoder *d, const uint8_t *b, size_t n, int *bad)
{
    int frames = 0;
    for (size_t i = 0; i < n; i++) {
        int r = fw_decoder_push(d, b[i]);
        frames += r == FW_DECODE_FRAME;
        *bad += r == FW_DECODE_BAD;
    }
    return frames;
}

void test_protocol(void)
{
    const uint8_t check[] = "123456789";
    CHECK(fw_crc16(check, 9) == 0x29B1u);          /* the catalogued check value of CRC-16/CCITT-FALSE */
    fw_frame f = {3, 7, FW_FRAME_ROW, {0}};
    f.payload[0] = 0x7E; f.payload[1] = 1; f.payload[2] = 2;
    uint8_t wire[2 * (FW_FRAME_PAYLOAD_MAX + FW_FRAME_OVERHEAD)];
    size_t n = fw_frame_encode(&f, wire, sizeof wire);
    CHECK(n == 9u);
    fw_decoder d;
    fw_decoder_init(&d);
    int bad = 0;
    CHECK(decode_all(&d, wire, n, &bad) == 1 && bad == 0);
    CHECK(d.frame.seq == 7 && d.frame.type == FW_FRAME_ROW && d.frame.len == 3 && d.frame.payload[0] == 0x7E);
    /* a damaged frame, then a good one: the first is refused, the second decoded */
    size_t n2 = fw_frame_encode(&f, wire + n, sizeof wire - n);
    wire[5] ^= 0x10u;
    bad = 0;
    CHECK(decode_all(&d, wire, n + n2, &bad) == 1 && bad == 1 && d.crc_errors == 1u);
    f.len = FW_FRAME_PAYLOAD_MAX + 1u;
    CHECK(fw_frame_encode(&f, wire, sizeof wire) == 0u);
    uint8_t p[4];
    fw_put_u32(p, 0xDEADBEEFu);
    CHECK(fw_get_u32(p) == 0xDEADBEEFu && p[0] == 0xEF);
}
