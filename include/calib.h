/**
 * @file calib.h
 * @brief The calibration model and its application: calibrated = M * (raw - offset) for each
 * sensor, in SI units and the body frame.
 */
#ifndef CALIB_H
#define CALIB_H

#include <stdbool.h>
#include <stdint.h>

/** Which parts of a calibration were measured (the rest are identity). */
#define CALIB_HAS_GYRO  0x01u
#define CALIB_HAS_ACCEL 0x02u
#define CALIB_HAS_MAG   0x04u

typedef struct {
    float accel_offset_mps2[3];
    float accel_m[3][3];      /**< scale and cross-axis terms */
    float gyro_bias_dps[3];
    float mag_offset_ut[3];   /**< hard iron */
    float mag_m[3][3];        /**< soft iron, symmetric */
    float mag_field_ut;       /**< field strength the soft iron was scaled to (0 = unknown) */
    float decl_deg;           /**< magnetic declination, east positive */
    uint8_t flags;            /**< CALIB_HAS_* */
} calib_t;

/** @brief Identity calibration, no declination. */
void calib_identity(calib_t *c);

/** @brief out = M * (in - offset); @p out may be @p in. */
void calib_apply(const float offset[3], const float m[3][3], const float in[3], float out[3]);

/** @brief Apply each sensor's part of @p c in place (body frame SI values). */
void calib_apply_accel(const calib_t *c, float v[3]);
void calib_apply_gyro(const calib_t *c, float v[3]);
void calib_apply_mag(const calib_t *c, float v[3]);

/**
 * @brief Plausibility of every stored value: finite, offsets and matrices inside what a real
 * sensor can need (accel offset < 5 m/s^2, gyro bias < 50 deg/s, hard iron < 1000 uT, matrix
 * diagonals 0.5..2, off-diagonals below 0.5, declination -180..180), and a soft iron of
 * positive determinant (neither singular nor mirroring).
 */
bool calib_is_plausible(const calib_t *c);

#endif /* CALIB_H */
