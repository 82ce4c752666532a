/**
 * @file status.h
 * @brief The project's small signed status type: 0 is OK, negative values are errors.
 */
#ifndef STATUS_H
#define STATUS_H

#include <stdint.h>

typedef int8_t status_t;

#define STATUS_OK         0
#define STATUS_NACK      (-1)  /**< address or data byte not acknowledged */
#define STATUS_TIMEOUT   (-2)  /**< a bounded wait ran out */
#define STATUS_BUS       (-3)  /**< bus error, arbitration lost, stuck line */
#define STATUS_ID        (-4)  /**< a device answered with the wrong identity */
#define STATUS_NOT_READY (-5)  /**< no new data yet */
#define STATUS_ARG       (-6)  /**< bad argument */
#define STATUS_BUSY      (-7)  /**< a transfer is already running */
#define STATUS_OVERFLOW  (-8)  /**< sensor overflow or saturation */
#define STATUS_CRC       (-9)  /**< stored record failed its check */

#if defined(__GNUC__)
#define WARN_UNUSED __attribute__((warn_unused_result))
/* Keeps a function with big locals (records, calibrations, page buffers) out of its callers:
 * with -flto everything else would be inlined into main, whose frame would then hold all of
 * those locals at once (a 2 KB part has no room for that). */
#define NOINLINE __attribute__((noinline))
#else
#define WARN_UNUSED
#define NOINLINE
#endif

/* A pointer gcc may not take for a known address: with -flto it otherwise propagates the
 * address of the firmware's one instance of a struct into a function (inlined, or with one
 * caller) and every field access becomes a 4-byte absolute lds/sts instead of a 2-byte ldd/std
 * from a pointer. OPAQUE(p) costs no code. */
#if defined(__AVR__) && defined(__GNUC__)
#define OPAQUE(ptr) __asm__("" : "+r"(ptr))
#else
#define OPAQUE(ptr) ((void)0)
#endif

/* avr-gcc 5 (-mcall-prologues) saves and restores a function's call-saved registers with the
 * shared __prologue_saves__ / __epilogue_restores__ only when the registers it uses form one
 * run that ends at r29; a function that leaves a gap in the run pushes and pops each of them
 * in line instead, 4 bytes of code a register. SAVE_RUN("r15") in the function's body marks
 * the gap as used (no code; the register is then saved as well), so that the function takes
 * the shared sequences. Where it pays depends on gcc's register choice: measured per use. */
#if defined(__AVR__) && defined(__GNUC__)
#define SAVE_RUN(...) __asm__ volatile("" ::: __VA_ARGS__)
#else
#define SAVE_RUN(...) ((void)0)
#endif

#endif /* STATUS_H */
