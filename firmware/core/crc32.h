/* crc32.h - CRC-32/ISO-HDLC (the zlib/PNG CRC: reflected 0xEDB88320, init and final xor
 * 0xFFFFFFFF), bitwise (no table in flash), for the streamed header's block table. No units. */
#ifndef FW_CRC32_H
#define FW_CRC32_H
#include <stddef.h>
#include <stdint.h>
#define FW_CRC32_INIT 0xFFFFFFFFu
/* Continues a running CRC (start from FW_CRC32_INIT); the CRC of the bytes so far is the
 * running value xor 0xFFFFFFFF (fw_crc32_final). */
uint32_t fw_crc32_update(uint32_t crc, const uint8_t *p, size_t n);
uint32_t fw_crc32_final(uint32_t crc);
#endif
