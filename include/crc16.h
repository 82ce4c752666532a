/**
 * @file crc16.h
 * @brief CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection).
 */
#ifndef CRC16_H
#define CRC16_H

#include <stdint.h>

/** @brief Continue a CRC over @p len bytes (start with 0xFFFF). */
uint16_t crc16_ccitt(uint16_t crc, const uint8_t *data, uint16_t len);

#endif /* CRC16_H */
