/**
 * @file nvm.h
 * @brief EEPROM access (1 KB, ATmega328P). Writes skip bytes that already hold the value.
 */
#ifndef NVM_H
#define NVM_H

#include <stdint.h>

#define NVM_SIZE 1024u

/* Both with the signatures of nvm_if_t (cal_store.h), @p ctx unused. */

/** @brief Read @p len bytes from @p addr; 0xFF past the end of the EEPROM. */
void nvm_read(void *ctx, uint16_t addr, void *dst, uint16_t len);

/** @brief Write only the bytes that differ (EEPROM wear); bytes past the end are skipped. */
void nvm_update(void *ctx, uint16_t addr, const void *src, uint16_t len);

#endif /* NVM_H */
