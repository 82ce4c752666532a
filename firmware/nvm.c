/**
 * @file nvm.c
 * @brief EEPROM access through avr-libc <avr/eeprom.h> (1024 B, HARDWARE.md 6.1).
 *
 * Addresses at or past NVM_SIZE are ignored: nvm_read returns 0xFF there (the value of an erased
 * cell) so the destination is always fully defined; nvm_update skips them and does not count them.
 */
#include <stdbool.h>
#include <stdint.h>

#include <avr/eeprom.h>

#include "nvm.h"
#include "status.h"
#include "wdt.h"

#define NVM_ERASED 0xFFu

/** Number of the @p len bytes from @p addr that lie inside the EEPROM. */
static uint16_t nvm_in_range(uint16_t addr, uint16_t len)
{
    if (addr >= NVM_SIZE) {
        return 0u;
    }
    const uint16_t room = (uint16_t)(NVM_SIZE - addr);
    return (len < room) ? len : room;
}

/**
 * Both directions in one walk (they share the range rule): @p update = false reads @p len bytes
 * into @p buf, 0xFF past the end; true writes the bytes of @p buf that differ and returns their
 * number (@p buf is then only read).
 */
static NOINLINE uint16_t nvm_walk(uint16_t addr, uint8_t *buf, uint16_t len, bool update)
{
    const uint16_t n = nvm_in_range(addr, len);
    uint16_t written = 0u;

    for (uint16_t i = 0u; i < len; ++i, ++buf) {
        uint8_t *cell = (uint8_t *)(uintptr_t)(addr + i);
        const uint8_t value = (i < n) ? eeprom_read_byte(cell) : NVM_ERASED;
        if (!update) {
            *buf = value;
        } else if ((i < n) && (value != *buf)) {
            /* Compared first: an unchanged byte costs neither the 3.3 ms write nor a wear
             * cycle (HARDWARE.md 6.1: 100,000 cycles per cell). A byte takes 3.3 ms (DS Table
             * 5-2); a whole record is ~0.4 s, close to the watchdog's 0.5 s: keep it fed while
             * the EEPROM works. */
            wdt_kick();
            eeprom_write_byte(cell, *buf);
            ++written;
        }
    }
    return written;
}

void nvm_read(uint16_t addr, void *dst, uint16_t len)
{
    (void)nvm_walk(addr, (uint8_t *)dst, len, false);
}

uint16_t nvm_update(uint16_t addr, const void *src, uint16_t len)
{
    return nvm_walk(addr, (uint8_t *)(uintptr_t)src, len, true);
}
