/**
 * @file nvm.h
 * @brief EEPROM access (1 KB, ATmega328P). Writes skip bytes that already hold the value.
 */
#ifndef NVM_H
#define NVM_H

#include <stdint.h>

#define NVM_SIZE 1024u

void nvm_read(uint16_t addr, void *dst, uint16_t len);

/** @brief Write only the bytes that differ (EEPROM wear); returns the number of bytes written. */
uint16_t nvm_update(uint16_t addr, const void *src, uint16_t len);

#endif /* NVM_H */
