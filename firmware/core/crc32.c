/* crc32.c - CRC-32/ISO-HDLC, bit by bit. No units. */
#include "crc32.h"

uint32_t fw_crc32_update(uint32_t crc, const uint8_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        crc ^= p[i];
        for (unsigned b = 0; b < 8u; b++) {
            crc = (crc & 1u) ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
        }
    }
    return crc;
}

uint32_t fw_crc32_final(uint32_t crc)
{
    return crc ^ 0xFFFFFFFFu;
}
