/**
 * @file timebase.h
 * @brief 1 ms time base on Timer0 in CTC mode (16 MHz / 64 / 250, HARDWARE.md 6.3).
 */
#ifndef TIMEBASE_H
#define TIMEBASE_H

#include <stdint.h>

void timebase_init(void);

/** @brief Milliseconds since timebase_init() (wraps after 49 days). */
uint32_t timebase_ms(void);

/** @brief Microseconds since timebase_init(), 4 us resolution (ms count + TCNT0). */
uint32_t timebase_us(void);

/** @brief Busy-wait at least @p ms milliseconds (cycle-counted: interrupts may be on or off). */
void timebase_delay_ms(uint16_t ms);

#endif /* TIMEBASE_H */
