/**
 * @file fake_nvm.h
 * @brief A 1 KB EEPROM in RAM behind nvm_if_t, for tests of code that stores the calibration.
 */
#ifndef FAKE_NVM_H
#define FAKE_NVM_H

#include <stdint.h>
#include "cal_store.h"

#define FAKE_NVM_SIZE 1024u

extern uint8_t fake_nvm_bytes[FAKE_NVM_SIZE];  /**< the EEPROM's contents */
extern const nvm_if_t fake_nvm;                /**< reads and writes fake_nvm_bytes */

#endif /* FAKE_NVM_H */
