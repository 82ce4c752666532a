/**
 * @file profile.h
 * @brief Cycle markers for the simulated board: a write of v to GPIOR0 starts marker v, a write
 * of v | 0x80 ends it; `marg-sim --profile` counts the cycles between (`make bench`). One
 * OUT instruction on the AVR; nothing on the host.
 */
#ifndef PROFILE_H
#define PROFILE_H

#if defined(__AVR__)
#include <avr/io.h>
#define PROFILE_MARK(v) (GPIOR0 = (uint8_t)(v))
#else
#define PROFILE_MARK(v) ((void)0)
#endif

#define PROFILE_MAG_ADD   1u   /**< one magnetometer sample into the fit's sums */
#define PROFILE_MAG_SOLVE 2u   /**< one bounded step of the fit's solve */
#define PROFILE_END       0x80u

#endif /* PROFILE_H */
