/**
 * @file pgm.h
 * @brief Flash-resident constants: avr-libc's PROGMEM on the AVR, plain const on the host.
 */
#ifndef PGM_H
#define PGM_H

#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define PGM_READ_U8(p)  pgm_read_byte(p)
#define PGM_READ_U16(p) pgm_read_word(p)
#define PGM_READ_PTR(p) ((const void *)pgm_read_word(p))
#define PGM_READ_FLOAT(p) pgm_read_float(p)
#else
#define PROGMEM
#define PSTR(s) (s)
#define PGM_READ_U8(p)  (*(const uint8_t *)(p))
#define PGM_READ_U16(p) (*(const uint16_t *)(p))
#define PGM_READ_PTR(p) (*(const void *const *)(p))
#define PGM_READ_FLOAT(p) (*(const float *)(p))
#define memcpy_P(d, s, n) memcpy((d), (s), (n))
#endif

#endif /* PGM_H */
