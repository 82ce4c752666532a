/**
 * @file profile.h
 * @brief Cycle markers for the simulated board: a write of v to GPIOR0 starts marker v, a write
 * of v | 0x80 ends it; `marg-sim --profile` counts the cycles between (`make bench`). One
 * OUT instruction on the AVR in the build that make bench profiles (MARG_PROFILE defined);
 * nothing in the image that is flashed, nor on the host.
 */
#ifndef PROFILE_H
#define PROFILE_H

#if defined(__AVR__) && defined(MARG_PROFILE)
#include <avr/io.h>
#define PROFILE_MARK(v) (GPIOR0 = (uint8_t)(v))
#else
#define PROFILE_MARK(v) ((void)0)
#endif

#define PROFILE_MAG_ADD   1u   /**< one magnetometer sample into the fit's sums */
#define PROFILE_MAG_SOLVE 2u   /**< one bounded step of the fit's solve */
#define PROFILE_SAMPLE    3u   /**< app_on_sample(): everything a sample costs the main loop */
#define PROFILE_PREDICT   4u   /**< the filter's prediction from one gyro sample */
#define PROFILE_WINDOW    5u   /**< a correction window's end: means, gyro angles, correction */
#define PROFILE_CORRECT   6u   /**< the filter's correction alone (inside PROFILE_WINDOW) */
#define PROFILE_RECORD    7u   /**< one data record: Euler angles, formatting, queueing */
#define PROFILE_EULER     8u   /**< Euler angles from the quaternion (inside PROFILE_RECORD) */
#define PROFILE_PAGE      9u   /**< rendering one OLED page (128 bytes) */
#define PROFILE_READ      10u  /**< a FIFO count has come back (a count of them, no duration) */
#define PROFILE_SLEEP     11u  /**< the CPU asleep with nothing to do (the idle share) */
#define PROFILE_TWI_ISR   12u  /**< one TWI interrupt (a bus byte) */
#define PROFILE_FIFO_RESET 13u /**< the IMU's FIFO emptied (full or out of step): samples lost */
#define PROFILE_FIFO_READ 14u  /**< decoding and predicting one FIFO transfer's samples */
#define PROFILE_FRAME     15u  /**< one compass frame, all its pages and what runs between */
#define PROFILE_END       0x80u

#endif /* PROFILE_H */
