/**
 * @file nvm.c
 * @brief EEPROM access through avr-libc <avr/eeprom.h> (1024 B, HARDWARE.md 6.1).
 *
 * Addresses at or past NVM_SIZE are ignored: nvm_read returns 0xFF there (the value of an erased
 * cell) so the destination is always fully defined; nvm_update skips them and does not count them.
 */
#include <stdint.h>

#include <avr/eeprom.h>

#include "nvm.h"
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

void nvm_read(uint16_t addr, void *dst, uint16_t len)
{
    uint8_t *out = (uint8_t *)dst;
    const uint16_t n = nvm_in_range(addr, len);

    if (n != 0u) {
        eeprom_read_block(out, (const void *)(uintptr_t)addr, n);
    }
    for (uint16_t i = n; i < len; ++i) {
        out[i] = NVM_ERASED;
    }
}

uint16_t nvm_update(uint16_t addr, const void *src, uint16_t len)
{
    const uint8_t *in = (const uint8_t *)src;
    const uint16_t n = nvm_in_range(addr, len);
    uint16_t written = 0u;

    for (uint16_t i = 0u; i < n; ++i) {
        uint8_t *cell = (uint8_t *)(uintptr_t)(addr + i);
        /* Compare first: an unchanged byte costs neither the 3.3 ms write nor a wear cycle
         * (HARDWARE.md 6.1: 100,000 cycles per cell). */
        if (eeprom_read_byte(cell) != in[i]) {
            /* a byte takes 3.3 ms (DS Table 5-2); a whole record is ~0.4 s, close to the
             * watchdog's 0.5 s: keep it fed while the EEPROM works */
            wdt_kick();
            eeprom_update_byte(cell, in[i]);
            ++written;
        }
    }
    return written;
}
