/**
 * @file term.h
 * @brief Text output to the serial port (or to a test's buffer) without printf: RAM and
 * flash strings, integers and fixed-point decimals.
 */
#ifndef TERM_H
#define TERM_H

#include <stdint.h>

typedef void (*term_putc_fn)(char c);

/** @brief Set where characters go (the UART on the board, a buffer in host tests). */
void term_init(term_putc_fn putc);

void term_putc(char c);
void term_puts(const char *s);
/** @brief A string held in flash (pgm.h). */
void term_puts_P(const char *s);
void term_u32(uint32_t v);
void term_i32(int32_t v);
/**
 * @brief @p v with @p decimals digits after the point, rounded half away from zero.
 * Values beyond +-1e7 are clamped; NaN prints as "nan" (it must never reach here).
 */
void term_fixed(float v, uint8_t decimals);
/** @brief End a line: "\r\n" (PROTOCOL.md). */
void term_eol(void);

#endif /* TERM_H */
