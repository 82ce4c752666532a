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
#else
#define PROGMEM
#define PSTR(s) (s)
#define PGM_READ_U8(p)  (*(const uint8_t *)(p))
#define PGM_READ_U16(p) (*(const uint16_t *)(p))
#define PGM_READ_PTR(p) (*(const void *const *)(p))
#endif

#endif /* PGM_H */
