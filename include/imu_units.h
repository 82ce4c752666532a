/**
 * @file imu_units.h
 * @brief Raw counts to SI units, and every sensor's chip frame to the body frame (PROTOCOL.md:
 * x forward, y right, z down = MPU chip frame turned 180 degrees about its X axis).
 *
 * Pure functions: no state, no failure.
 */
#ifndef IMU_UNITS_H
#define IMU_UNITS_H

#include <stdint.h>

#define IMU_G_MPS2 9.80665f

/** @brief Accelerometer counts (MPU chip frame) at full-scale code @p fs to body m/s^2. */
void imu_accel_body_mps2(const int16_t raw[3], uint8_t fs, float out[3]);

/** @brief Gyroscope counts (MPU chip frame) at full-scale code @p fs to body deg/s. */
void imu_gyro_body_dps(const int16_t raw[3], uint8_t fs, float out[3]);

/**
 * @brief AK8963 16-bit counts (its own chip frame) to body uT, with the fuse-ROM sensitivity
 * adjustment H * (ASA + 128) / 256 (AK8963 8.3.11) and 4912/32760 uT per count.
 */
void imu_mag_body_ut(const int16_t raw[3], const uint8_t asa[3], float out[3]);

/** @brief Die temperature (PS 3.4.2: 333.87 LSB/degC, 0 LSB at 21 degC). */
float imu_temp_c(int16_t raw);

/**
 * @brief Mean of @p n accelerometer samples from their chip-frame sums, body frame, m/s^2.
 * The calibration is affine, so calibrating this mean equals the mean of calibrated samples.
 */
void imu_accel_mean_mps2(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3]);

/** @brief Mean of @p n gyro samples from their chip-frame sums, body frame, deg/s. */
void imu_gyro_mean_dps(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3]);

/** @brief Map an MPU chip-frame vector into the body frame (x, -y, -z); may be in place. */
void imu_mpu_to_body(const float chip[3], float body[3]);

/**
 * @brief Map an AK8963 chip-frame vector into the body frame (y, -x, z): HARDWARE.md 3.4; may be
 * in place.
 */
void imu_ak_to_body(const float chip[3], float body[3]);

#endif /* IMU_UNITS_H */
