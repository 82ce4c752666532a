/**
 * @file imu_units.c
 * @brief Unit conversion and frame mapping.
 */
#include "imu_units.h"
#include "pgm.h"
#include "status.h"

/* PS 3.1/3.2 (HARDWARE.md 1.6): 131 / 65.5 / 32.8 / 16.4 LSB per deg/s, 16384 >> fs per g. */
static const uint16_t GYRO_LSB_PER_DPS_X10[4] PROGMEM = { 1310u, 655u, 328u, 164u };

/* AK8963 Table 8.3: +-4912 uT over +-32760 counts in 16-bit mode. */
#define AK8963_UT_PER_LSB (4912.0f / 32760.0f)

void imu_mpu_to_body(const float chip[3], float body[3])
{
    body[0] = chip[0];
    body[1] = -chip[1];
    body[2] = -chip[2];
}

void imu_ak_to_body(const float chip[3], float body[3])
{
    /* AK8963 axes in MPU terms: x_mag = y_mpu, y_mag = x_mpu, z_mag = -z_mpu. So the MPU-frame
     * vector is (y_mag, x_mag, -z_mag) and the body vector (y_mag, -x_mag, z_mag). */
    const float x = chip[0];
    body[0] = chip[1];
    body[1] = -x;
    body[2] = chip[2];
}

/* sum * (num / den) / n in the chip frame, then the MPU chip-to-body mapping. One copy for both
 * sensors: the scale's division and conversion are float calls (about 28 bytes each) that were
 * else written out in every caller. n <= 1 skips the division by n (x / 1 is x): a single sample,
 * converted at 1 kHz while a calibration runs, costs no extra division. */
static NOINLINE void mpu_scaled(const int32_t sum[3], uint16_t n, float num, uint16_t den,
                                float out[3])
{
    float k = num / (float)den;
    if (n > 1u) {
        k = k / (float)n;
    }
    float *o = out;
    for (uint8_t i = 0u; i < 3u; i++) {
        *o++ = (float)*sum++ * k;
    }
    imu_mpu_to_body(out, out);   /* in place: no copy of the chip-frame vector */
}

static void widen(const int16_t raw[3], int32_t out[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        out[i] = raw[i];
    }
}

void imu_accel_mean_mps2(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3])
{
    mpu_scaled(sum, n, IMU_G_MPS2, (uint16_t)(16384u >> (fs & 3u)), out);
}

void imu_gyro_mean_dps(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3])
{
    mpu_scaled(sum, n, 10.0f, PGM_READ_U16(&GYRO_LSB_PER_DPS_X10[fs & 3u]), out);
}

void imu_accel_body_mps2(const int16_t raw[3], uint8_t fs, float out[3])
{
    int32_t s[3];
    widen(raw, s);
    imu_accel_mean_mps2(s, 1u, fs, out);
}

void imu_gyro_body_dps(const int16_t raw[3], uint8_t fs, float out[3])
{
    int32_t s[3];
    widen(raw, s);
    imu_gyro_mean_dps(s, 1u, fs, out);
}

void imu_mag_body_ut(const int16_t raw[3], const uint8_t asa[3], float out[3])
{
    float *o = out;
    for (uint8_t i = 0u; i < 3u; i++) {
        *o++ = (float)*raw++ * ((float)*asa++ + 128.0f) * (AK8963_UT_PER_LSB / 256.0f);
    }
    imu_ak_to_body(out, out);   /* in place: no copy of the chip-frame vector */
}

float imu_temp_c(int16_t raw)
{
    return (float)raw / 333.87f + 21.0f;
}
