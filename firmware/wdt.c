/**
 * @file wdt.c
 * @brief Watchdog in reset mode and the cause of the last reset (DS "Watchdog Timer" and
 * "System Control and Reset", HARDWARE.md 6.5).
 */
#include <avr/io.h>
#include <avr/wdt.h>

#include "wdt.h"

/* MCUSR flags (HARDWARE.md 6.5): [3] WDRF, [2] BORF, [1] EXTRF, [0] PORF. */
#define WDT_MCUSR_FLAGS ((uint8_t)(_BV(WDRF) | _BV(BORF) | _BV(EXTRF) | _BV(PORF)))

/* Saved in .init3, before .bss is cleared in .init4: so .noinit, which start-up never touches. */
static uint8_t s_reset_flags __attribute__((section(".noinit")));

static void wdt_early_init(void) __attribute__((naked, used, section(".init3")));

/*
 * Runs from the reset vector, between avr-libc's .init2 (r1 = 0, SREG = 0, stack pointer set)
 * and .init4 (copy .data, clear .bss). Naked: no prologue, no ret, it falls through to .init4.
 *
 * After a watchdog reset WDRF = 1 keeps WDE set and the watchdog runs at 16 ms; WDE can only be
 * cleared after WDRF (HARDWARE.md 6.5), hence MCUSR = 0 before wdt_disable().
 *
 * Optiboot reads and clears MCUSR before jumping here; newer builds hand the original value over
 * in r2 (HARDWARE.md 6.5; unconfirmed for the Uno's factory build). Nothing in avr-libc's start-up
 * before .init3 writes r2, so when MCUSR reads 0 the r2 value is taken instead. Without such a
 * bootloader r2 is only what the previous program left (or 0), so it is masked to the four
 * defined flags; an all-zero result is treated as an external reset by wdt_reset_cause().
 */
static void wdt_early_init(void)
{
    uint8_t flags = MCUSR;
    if (flags == 0u) {
        __asm__ __volatile__("mov %0, r2" : "=r"(flags));
    }
    s_reset_flags = (uint8_t)(flags & WDT_MCUSR_FLAGS);
    MCUSR = 0u;
    wdt_disable();
}

reset_cause_t wdt_reset_cause(void)
{
    const uint8_t f = s_reset_flags;

    /* Power-on sets PORF and may leave others set as well: it wins (DS MCUSR description). */
    if ((f & _BV(PORF)) != 0u) {
        return RESET_POWER;
    }
    if ((f & _BV(BORF)) != 0u) {
        return RESET_BROWNOUT;
    }
    if ((f & _BV(WDRF)) != 0u) {
        return RESET_WDT;
    }
    /* EXTRF, or no flag at all (a bootloader cleared MCUSR without passing it on, or a jump to
     * address 0): both reported as an external reset. */
    return RESET_EXTERNAL;
}

void wdt_start(void)
{
    /* Reset mode, WDP = 5: 0.5 s (HARDWARE.md 6.5). wdt_enable() does the timed WDCE sequence
     * with interrupts off. */
    wdt_enable(WDTO_500MS);
}

void wdt_kick(void)
{
    wdt_reset();
}
