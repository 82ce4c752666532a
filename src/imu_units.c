/**
 * @file imu_units.c
 * @brief Unit conversion and frame mapping.
 */
#include "imu_units.h"

#include <stdbool.h>
#include <string.h>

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

/* What mpu_scaled() converts: the full-scale code in bits 0-1, and these. */
#define SCALED_GYRO 0x04u   /* deg/s from the gyro's LSB per deg/s, else m/s^2 */
#define SCALED_WIDE 0x08u   /* the input is int32 sums, else int16 samples */

/* sum * (num / den) / n in the chip frame, then the chip-to-body mapping. One copy for all
 * three sensors and both input widths: the scale's division and conversion are float calls
 * (about 28 bytes each) that were else written out in every caller, and one small mode byte
 * instead of the float scale keeps every caller's argument set-up short. n <= 1 skips the
 * division by n (x / 1 is x): a single sample, converted at 1 kHz while a calibration runs,
 * costs no extra division. An int16 sample converts to float exactly as its int32 widening
 * does, so samples need no widened copy.
 *
 * With asa (the magnetometer): each sample times (ASA + 128), in integers (below 2^24, so
 * exact in float: the same value as the float product of the two), then times
 * 4912 / 32760 / 256 (AK8963 8.3.11, Table 8.3), reached as (4912 / 32760) / 256: the divisor
 * is a power of two, so the same float as the folded constant; and the AK8963's own frame. */
static NOINLINE void mpu_scaled(const void *src, uint16_t n, uint8_t mode, float out[3],
                                const uint8_t *asa)
{
    const uint8_t fs = (uint8_t)(mode & 3u);
    float num = IMU_G_MPS2;
    uint16_t den = (uint16_t)(16384u >> fs);
    if (asa != 0) {
        num = AK8963_UT_PER_LSB;
        den = 256u;
    } else if ((mode & SCALED_GYRO) != 0u) {
        num = 10.0f;
        den = PGM_READ_U16(&GYRO_LSB_PER_DPS_X10[fs]);
    }
    float k = num / (float)den;
    if (n > 1u) {
        k = k / (float)n;
    }
    const uint8_t *p = (const uint8_t *)src;
    float *o = out;
    for (uint8_t i = 0u; i < 3u; i++) {
        int32_t v;
        if ((mode & SCALED_WIDE) != 0u) {
            memcpy(&v, p, sizeof v);
            p += sizeof v;
        } else {
            int16_t h;
            memcpy(&h, p, sizeof h);
            p += sizeof h;
            v = h;
            if (asa != 0) {
                v *= (int32_t)((uint16_t)*asa++ + 128u);
            }
        }
        *o++ = (float)v * k;
    }
    /* in place: no copy of the chip-frame vector */
    if (asa != 0) {
        imu_ak_to_body(out, out);
    } else {
        imu_mpu_to_body(out, out);
    }
}

void imu_accel_mean_mps2(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3])
{
    mpu_scaled(sum, n, (uint8_t)((fs & 3u) | SCALED_WIDE), out, 0);
}

void imu_gyro_mean_dps(const int32_t sum[3], uint16_t n, uint8_t fs, float out[3])
{
    mpu_scaled(sum, n, (uint8_t)((fs & 3u) | SCALED_WIDE | SCALED_GYRO), out, 0);
}

void imu_accel_body_mps2(const int16_t raw[3], uint8_t fs, float out[3])
{
    mpu_scaled(raw, 1u, (uint8_t)(fs & 3u), out, 0);
}

void imu_gyro_body_dps(const int16_t raw[3], uint8_t fs, float out[3])
{
    mpu_scaled(raw, 1u, (uint8_t)((fs & 3u) | SCALED_GYRO), out, 0);
}

void imu_mag_body_ut(const int16_t raw[3], const uint8_t asa[3], float out[3])
{
    mpu_scaled(raw, 1u, 0u, out, asa);
}

float imu_temp_c(int16_t raw)
{
    return (float)raw / 333.87f + 21.0f;
}
