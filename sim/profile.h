/**
 * @file profile.h
 * @brief Cycle profiling by GPIOR0 markers and stack-depth measurement by SRAM paint.
 *
 * Markers: the firmware writes v (bit 7 clear) to GPIOR0 (data 0x3E) when a stage starts and
 * v | 0x80 when it ends; the cycles between a start and the next end of the same v are
 * counted per v. Only writes to GPIOR0 cost anything (an io write callback).
 *
 * Stack: the firmware paints the free SRAM with 0xC5 from the end of .bss up; the first byte
 * above that start which is no longer 0xC5 is the deepest the stack has reached.
 */
#ifndef PROFILE_H
#define PROFILE_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <simavr/sim_avr.h>

#define PROFILE_PAINT 0xC5u

typedef struct {
    uint64_t count;
    uint64_t sum;
    uint64_t min;
    uint64_t max;
    uint64_t open_at;   /**< cycle of the pending start */
    bool open;
} profile_marker_t;

typedef struct {
    profile_marker_t m[128];
    uint64_t writes;
    uint64_t unmatched_ends;
} profile_t;

/** @brief Count markers written to GPIOR0 of @p avr (call for every new avr_t). */
void profile_attach(profile_t *p, struct avr_t *avr);

/** @brief Print the table (marker, count, mean, min, max cycles) to @p out. */
void profile_print(const profile_t *p, FILE *out);

/** Stack measurement state: keeps the peak over power cycles. */
typedef struct {
    uint16_t start;      /**< first painted address (end of .bss), 0 = unknown */
    uint16_t ramend;
    uint16_t peak_used;  /**< bytes, max over all measurements */
    uint16_t min_free;
    bool measured;
} stack_meter_t;

/** @brief Measure the current SRAM of @p avr and fold it into the peak. */
void stack_meter_measure(stack_meter_t *s, const struct avr_t *avr);

/** @brief "stack: peak N bytes used, M free" */
void stack_meter_print(const stack_meter_t *s, FILE *out);

#endif /* PROFILE_H */
