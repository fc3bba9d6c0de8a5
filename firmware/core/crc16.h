/* crc16.h - CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor).
 * No units: bytes in, a 16-bit check value out. */
#ifndef FW_CRC16_H
#define FW_CRC16_H
#include <stddef.h>
#include <stdint.h>
uint16_t fw_crc16(const uint8_t *data, size_t len);
uint16_t fw_crc16_update(uint16_t crc, uint8_t byte);
#endif
