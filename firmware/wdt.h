/**
 * @file wdt.h
 * @brief Watchdog and reset cause.
 *
 * MCUSR is saved and cleared, and the watchdog stopped, in .init3 (before main, within the
 * 16 ms a watchdog reset leaves: HARDWARE.md 6.5).
 */
#ifndef WDT_H
#define WDT_H

#include <stdint.h>

typedef enum {
    RESET_POWER = 0,
    RESET_EXTERNAL,
    RESET_BROWNOUT,
    RESET_WDT
} reset_cause_t;

/** @brief Why the chip last reset (from the saved MCUSR; power-on wins over the others). */
reset_cause_t wdt_reset_cause(void);

/** @brief Start the watchdog in reset mode with a 500 ms time-out. */
void wdt_start(void);

/** @brief Restart the watchdog's count. */
void wdt_kick(void);

#endif /* WDT_H */
