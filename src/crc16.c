/**
 * @file crc16.c
 * @brief Bitwise CRC-16/CCITT: no table, a few dozen bytes of flash; check value of "123456789"
 * is 0x29B1.
 */
#include "crc16.h"

uint16_t crc16_ccitt(uint16_t crc, const uint8_t *data, uint16_t len)
{
    while (len-- > 0u) {
        crc ^= (uint16_t)((uint16_t)*data++ << 8);
        for (uint8_t bit = 0u; bit < 8u; bit++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}
