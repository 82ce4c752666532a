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

/* n's digits, the point before the last `decimals` of them (none for 0) and at least one digit
 * before it. They come from the last, one divide per digit, into a buffer printed backwards
 * (n < 2^32: at most 10 digits and the point). */
static void put_digits(uint32_t n, uint8_t decimals)
{
    char buf[12];
    char *p = buf;
    uint8_t digits = 0u;
    do {
        *p++ = (char)('0' + (uint8_t)(n % 10u));
        n /= 10u;
        if (++digits == decimals) {
            *p++ = '.';
        }
    } while (n != 0u || digits <= decimals);
    do {
        term_putc(*--p);
    } while (p != buf);
}

void term_u32(uint32_t v)
{
    put_digits(v, 0u);
}

void term_i32(int32_t v)
{
    if (v < 0) {
        term_putc('-');
        v = (int32_t)((uint32_t)0u - (uint32_t)v);
    }
    put_digits((uint32_t)v, 0u);
}

/* 10^decimals, exact in float. */
static const float POW10[5] PROGMEM = { 1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f };

void term_fixed(float v, uint8_t decimals)
{
    /* sign, NaN and the clamp from the bits: |v| orders as its bit pattern does */
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    const bool neg = (bits >> 31) != 0u;   /* -0 too: it prints as 0 all the same */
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
    /* keep mag * scale inside uint32 (big values print with fewer decimals than asked) */
    float scaled;
    for (;;) {
        scaled = mag * PGM_READ_FLOAT(&POW10[decimals]);
        if (decimals == 0u || !(scaled > 4.0e9f)) {
            break;
        }
        decimals--;
    }
    const uint32_t n = (uint32_t)(scaled + 0.5f);
    if (neg && n != 0u) {
        term_putc('-');
    }
    put_digits(n, decimals);
}

void term_eol(void)
{
    term_putc('\r');
    term_putc('\n');
}
