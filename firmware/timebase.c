/**
 * @file timebase.c
 * @brief 1 ms tick from Timer0 in CTC mode: 16 MHz / 64 / (249 + 1) = 1000 Hz exactly
 * (DS "8-bit Timer/Counter0", CTC mode; HARDWARE.md 6.3).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/delay.h>

#include "timebase.h"

/* f = F_CPU / (N * (1 + OCR0A)) with N = 64 (HARDWARE.md 6.3). */
#define TIMEBASE_OCR0A    249u
#define TIMEBASE_US_PER_TICK 4u  /* 64 / 16 MHz */
#define TIMEBASE_US_PER_MS   1000u

static volatile uint32_t s_ms;

/* Called once, after reset: s_ms starts as .bss, 0. */
void timebase_init(void)
{
    TCCR0B = 0u;  /* stop while configuring */
    TIMSK0 = 0u;
    TCNT0 = 0u;
    TCCR0A = _BV(WGM01);  /* CTC, TOP = OCR0A */
    OCR0A = TIMEBASE_OCR0A;
    TIFR0 = _BV(OCF0A);   /* a flag is cleared by writing 1 (DS TIFR0) */
    TIMSK0 = _BV(OCIE0A);
    TCCR0B = (uint8_t)(_BV(CS01) | _BV(CS00));  /* clk / 64 */
}

uint32_t timebase_ms(void)
{
    uint32_t ms = 0u;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ms = s_ms;
    }
    return ms;
}

/** The ms count and TCNT0 of one moment. */
static inline __attribute__((always_inline)) uint8_t timebase_read(uint32_t *ms_out)
{
    uint32_t ms = 0u;
    uint8_t ticks = 0u;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ms = s_ms;
        ticks = TCNT0;
        /* A compare match whose ISR has not run yet (interrupts were off, or the match came
         * while in this block): the counter has restarted from 0 but s_ms is one short. The
         * flag is tested after reading TCNT0, so the match may have come just after that read
         * (ticks = 249): read TCNT0 again, which now belongs to the new millisecond. */
        if ((TIFR0 & _BV(OCF0A)) != 0u) {
            ticks = TCNT0;
            ms++;
        }
    }
    *ms_out = ms;
    return ticks;
}

uint32_t timebase_us(void)
{
    uint32_t ms;
    const uint8_t ticks = timebase_read(&ms);
    /* Wraps every 2^32 us (71.6 min); differences in uint32_t stay right across the wrap. */
    return ms * TIMEBASE_US_PER_MS + (uint16_t)ticks * TIMEBASE_US_PER_TICK;
}

/* A cycle-counted wait: it ends whatever Timer0 and the interrupt flag do, and interrupts can
 * only make each millisecond longer, never shorter (set-up's waits are minimum times: the
 * MPU9250's reset and start-up, the AK8963's mode changes). During set-up the tick and the
 * boot messages' UART interrupts lengthen it by a few per cent at most. */
void timebase_delay_ms(uint16_t ms)
{
    while (ms != 0u) {
        _delay_ms(1);
        --ms;
    }
}

ISR(TIMER0_COMPA_vect)
{
    /* through a pointer gcc may not take for the known address: ld/st through Z, 2 bytes
     * each, instead of lds/sts with the address, 4 */
    volatile uint32_t *ms = &s_ms;
    __asm__("" : "+z"(ms));
    (*ms)++;
}
