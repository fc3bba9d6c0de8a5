/* crc16.c - CRC-16/CCITT-FALSE, bitwise (no table: 0 bytes of flash for one). No units. */
#include "crc16.h"

uint16_t fw_crc16_update(uint16_t crc, uint8_t byte)
{
    crc = (uint16_t)(crc ^ ((uint16_t)byte << 8));
    for (unsigned i = 0; i < 8u; i++) {
        crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

uint16_t fw_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc = fw_crc16_update(crc, data[i]);
    }
    return crc;
}
