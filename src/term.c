/**
 * @file term.c
 * @brief Number and string output. avr-libc's printf with floats costs about 1.5 KB of flash
 * (libprintf_flt); these few routines cost a fraction of it.
 */
#include "term.h"
#include "pgm.h"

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

void term_u32(uint32_t v)
{
    char buf[10];
    uint8_t n = 0u;
    do {
        buf[n++] = (char)('0' + (uint8_t)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    while (n > 0u) {
        term_putc(buf[--n]);
    }
}

void term_i32(int32_t v)
{
    if (v < 0) {
        term_putc('-');
        term_u32((uint32_t)0u - (uint32_t)v);
    } else {
        term_u32((uint32_t)v);
    }
}

void term_fixed(float v, uint8_t decimals)
{
    if (v != v) {
        term_puts_P(PSTR("nan"));
        return;
    }
    if (decimals > 4u) {
        decimals = 4u;
    }
    float mag = (v < 0.0f) ? -v : v;
    if (mag > 1.0e7f) {
        mag = 1.0e7f;
    }
    uint32_t scale = 1u;
    for (uint8_t i = 0u; i < decimals; i++) {
        scale *= 10u;
    }
    /* keep mag * scale inside uint32 (big values print with fewer decimals than asked) */
    while (scale > 1u && mag * (float)scale > 4.0e9f) {
        scale /= 10u;
        decimals--;
    }
    uint32_t n = (uint32_t)(mag * (float)scale + 0.5f);
    if (v < 0.0f && n != 0u) {
        term_putc('-');
    }
    /* n's digits from the last, the point after the first `decimals` of them, at least one
     * digit before it (one divide per digit; n < 2^32 gives at most 10 digits and the point) */
    char buf[12];
    uint8_t len = 0u;
    uint8_t digits = 0u;
    do {
        buf[len++] = (char)('0' + (uint8_t)(n % 10u));
        n /= 10u;
        if (++digits == decimals) {
            buf[len++] = '.';
        }
    } while (n != 0u || digits <= decimals);
    while (len > 0u) {
        term_putc(buf[--len]);
    }
}

void term_eol(void)
{
    term_putc('\r');
    term_putc('\n');
}
