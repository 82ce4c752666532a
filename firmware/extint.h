/**
 * @file extint.h
 * @brief INT0 on PD2 (Uno D2): the MPU9250's data-ready line, rising edge.
 */
#ifndef EXTINT_H
#define EXTINT_H

#include <stdbool.h>
#include <stdint.h>

void extint_init(void);

/** @brief Number of edges seen since boot (saturates at 255); 0 means the line may not be
 *  wired. */
uint8_t extint_count(void);

#endif /* EXTINT_H */
