/**
 * @file term.c
 * @brief Number and string output. avr-libc's printf with floats costs about 1.5 KB of flash
 * (libprintf_flt); these few routines cost a fraction of it.
 */
#include "term.h"
#include "pgm.h"

#include <stdbool.h>
#include <string.h>

static term_putc_fn sink;

void term_init(term_putc_fn putc)
{
    sink = putc;
}

void term_putc(char c)
{
    if (sink != 0) {
        sink(c);
    }
}

void term_puts(const char *s)
{
    while (*s != '\0') {
        term_putc(*s++);
    }
}

void term_puts_P(const char *s)
{
    for (;;) {
        const char c = (char)PGM_READ_U8(s++);
        if (c == '\0') {
            break;
        }
        term_putc(c);
    }
}

/* A '-' when neg (and n is not 0), n's digits, the point before the last `decimals` of them
 * (none for 0) and at least one digit before it. They come from the last, one divide per
 * digit, into a buffer printed backwards (n < 2^32: at most 10 digits, the point and the sign;
 * the sign in the buffer, not printed first, keeps n out of the registers a call saves). */
static void put_digits(uint32_t n, uint8_t decimals, bool neg)
{
    char buf[13];
    char *p = buf;
    uint8_t digits = 0u;
    if (n == 0u) {
        neg = false;    /* a value that rounds to 0 prints as 0, without a sign */
    }
    do {
        *p++ = (char)('0' + (uint8_t)(n % 10u));
        n /= 10u;
        if (++digits == decimals) {
            *p++ = '.';
        }
    } while (n != 0u || digits <= decimals);
    if (neg) {
        *p++ = '-';
    }
    do {
        term_putc(*--p);
    } while (p != buf);
}

void term_u32(uint32_t v)
{
    put_digits(v, 0u, false);
}

void term_i32(int32_t v)
{
    const bool neg = v < 0;
    put_digits(neg ? (uint32_t)0u - (uint32_t)v : (uint32_t)v, 0u, neg);
}

/* 10^decimals, exact in float. */
static const float POW10[5] PROGMEM = { 1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f };

void term_fixed(float v, uint8_t decimals)
{
    /* sign, NaN and the clamp from the bits: |v| orders as its bit pattern does */
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    /* -0 too: it prints as 0 all the same (the sign from the top byte: one register) */
    const bool neg = ((uint8_t)(bits >> 24) & 0x80u) != 0u;
    bits &= 0x7FFFFFFFu;
    if (bits > 0x7F800000u) {
        term_puts_P(PSTR("nan"));
        return;
    }
    if (bits > 0x4B189680u) {             /* 1.0e7f */
        bits = 0x4B189680u;
    }
    float mag;
    memcpy(&mag, &bits, sizeof mag);
    if (decimals > 4u) {
        decimals = 4u;
    }
    /* keep mag * 10^decimals inside uint32 (big values print with fewer decimals than asked):
     * the product passes 4e9 exactly when mag passes 4e5 with 4 decimals, 4e6 with 3 (both
     * limits exact: 4e5 * 1e4 = 4e6 * 1e3 = 4e9), never below 3 (mag is at most 1e7); compared
     * as bits, the order of |v| */
    if (decimals == 4u && bits > 0x48C35000u) {   /* 4.0e5f */
        decimals = 3u;
    }
    if (decimals == 3u && bits > 0x4A742400u) {   /* 4.0e6f */
        decimals = 2u;
    }
    const float scaled = mag * PGM_READ_FLOAT(&POW10[decimals]);
    put_digits((uint32_t)(scaled + 0.5f), decimals, neg);
}

void term_eol(void)
{
    term_putc('\r');
    term_putc('\n');
}
