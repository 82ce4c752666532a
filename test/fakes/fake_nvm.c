/**
 * @file fake_nvm.c
 * @brief A 1 KB EEPROM in RAM behind nvm_if_t.
 */
#include <string.h>
#include "fake_nvm.h"

uint8_t fake_nvm_bytes[FAKE_NVM_SIZE];

static void mem_read(void *ctx, uint16_t addr, void *dst, uint16_t len)
{
    (void)ctx;
    memcpy(dst, &fake_nvm_bytes[addr], len);
}

static void mem_write(void *ctx, uint16_t addr, const void *src, uint16_t len)
{
    (void)ctx;
    memcpy(&fake_nvm_bytes[addr], src, len);
}

const nvm_if_t fake_nvm = { mem_read, mem_write, 0 };
