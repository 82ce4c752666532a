/**
 * @file nvm.c
 * @brief EEPROM access through the EEPROM registers (1024 B, HARDWARE.md 6.1; DS "EEPROM
 * Data Memory").
 *
 * Addresses at or past NVM_SIZE are ignored: nvm_read returns 0xFF there (the value of an erased
 * cell) so the destination is always fully defined; nvm_update skips them.
 */
#include <stdbool.h>
#include <stdint.h>

#include <avr/interrupt.h>
#include <avr/io.h>

#include "nvm.h"
#include "status.h"
#include "wdt.h"

#define NVM_ERASED 0xFFu

/**
 * Both directions in one walk (they share the range rule): @p update = false reads @p len bytes
 * into @p buf, 0xFF past the end; true writes the bytes of @p buf that differ (@p buf is then
 * only read). The flag comes first so that the two entry points below pass their arguments on
 * in the registers they arrived in.
 */
static NOINLINE void nvm_walk(bool update, uint16_t addr, uint8_t *buf, uint16_t len)
{
    for (; len != 0u; len--, addr++, buf++) {
        uint8_t value = NVM_ERASED;
        if (addr < NVM_SIZE) {   /* (addr + len never wraps: callers stay below 64 KB) */
            /* the steps of avr-libc's eeprom_read_byte and eeprom_write_byte, inline: one
             * address set-up for the read and the write (the library's copies cost more flash
             * than these few instructions) */
            while ((EECR & _BV(EEPE)) != 0u) {
                /* a write still running: the address and data registers are its own */
            }
            EEAR = addr;
            EECR |= _BV(EERE);
            value = EEDR;
            if (update && (value != *buf)) {
                /* Compared first: an unchanged byte costs neither the 3.3 ms write nor a wear
                 * cycle (HARDWARE.md 6.1: 100,000 cycles per cell). A byte takes 3.3 ms (DS
                 * Table 5-2); a whole record is ~0.4 s, close to the watchdog's 0.5 s: keep it
                 * fed while the EEPROM works. */
                wdt_kick();
                EEDR = *buf;
                /* EEPM = 0: erase and write in one operation; EEPE within four cycles of
                 * EEMPE (DS EECR), so with interrupts off (an out and an sbi) */
                const uint8_t sreg = SREG;
                cli();
                EECR = _BV(EEMPE);
                EECR |= _BV(EEPE);
                SREG = sreg;
            }
        }
        if (!update) {
            *buf = value;
        }
    }
}

void nvm_read(void *ctx, uint16_t addr, void *dst, uint16_t len)
{
    (void)ctx;
    nvm_walk(false, addr, (uint8_t *)dst, len);
}

void nvm_update(void *ctx, uint16_t addr, const void *src, uint16_t len)
{
    (void)ctx;
    nvm_walk(true, addr, (uint8_t *)(uintptr_t)src, len);
}
