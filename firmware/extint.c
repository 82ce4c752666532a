/**
 * @file extint.c
 * @brief INT0 (PD2, Uno D2) on the rising edge of the MPU9250's data-ready pulse
 * (DS "External Interrupts", HARDWARE.md 6.4).
 */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "extint.h"
#include "status.h"

/* 8 bits: the count only tells whether edges come (a byte is read in one instruction, so no
 * critical section either) */
static volatile uint8_t s_count;

/* Called once, after reset: s_count starts as .bss, 0. */
void extint_init(void)
{
    /* Input without pull-up: the MPU's INT pin is push-pull (HARDWARE.md 6.4). */
    DDRD &= (uint8_t)~_BV(DDD2);
    PORTD &= (uint8_t)~_BV(PORTD2);

    /* DS EICRA: disable INT0 while changing ISC0x (a change can raise a false request), then
     * clear INTF0 by writing 1 before enabling. ISC01:ISC00 = 11: rising edge. */
    EIMSK &= (uint8_t)~_BV(INT0);
    EICRA = (uint8_t)((EICRA & (uint8_t)~(_BV(ISC01) | _BV(ISC00))) | _BV(ISC01) | _BV(ISC00));
    EIFR = _BV(INTF0);
    EIMSK |= _BV(INT0);
}

uint8_t extint_count(void)
{
    return s_count;
}

ISR(INT0_vect)
{
    const uint8_t n = (uint8_t)(s_count + 1u);
    if (n != 0u) {   /* saturates at UINT8_MAX */
        s_count = n;
    }
}
