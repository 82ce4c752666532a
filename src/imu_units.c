/**
 * @file imu_units.c
 * @brief Unit conversion and frame mapping.
 */
#include "imu_units.h"

#include <stdbool.h>
#include <string.h>

#include "pgm.h"
#include "status.h"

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
#define SCALED_MAG 8u       /* SCALE[]'s magnetometer entry (mode bits 0-2 give the others) */

/* Units per count, num / den, indexed by mode bits 0-2 (SCALED_GYRO and the full-scale code):
 * PS 3.1/3.2 (HARDWARE.md 1.6): g over 16384 >> fs counts, 10 deg/s over 1310 / 655 / 328 /
 * 164 counts (131 / 65.5 / 32.8 / 16.4 LSB per deg/s); then the magnetometer's 4912 / 32760 /
 * 256 (AK8963 8.3.11, Table 8.3), reached as (4912 / 32760) / 256: the divisor is a power of
 * two, so the same float as the folded constant. Folded by the compiler: each is the correctly
 * rounded quotient, the float the division computed at run time before (the same bits from
 * avr-libc's division, checked for these nine on the simulated core, and on the host). */
static const float SCALE[9] PROGMEM = {
    IMU_G_MPS2 / 16384.0f, IMU_G_MPS2 / 8192.0f, IMU_G_MPS2 / 4096.0f, IMU_G_MPS2 / 2048.0f,
    10.0f / 1310.0f, 10.0f / 655.0f, 10.0f / 328.0f, 10.0f / 164.0f,
    AK8963_UT_PER_LSB / 256.0f,
};

/* Where each chip axis goes in the body frame: AXIS_TO(the body axis), plus AXIS_NEG when it
 * changes sign; the MPU's three axes, then the AK8963's (the mappings of imu_mpu_to_body()
 * and imu_ak_to_body()). */
#define AXIS_NEG 0x01u
#define AXIS_TO(i) ((uint8_t)((i) << 1))
static const uint8_t AXES[6] PROGMEM = {
    AXIS_TO(0), AXIS_TO(1) | AXIS_NEG, AXIS_TO(2) | AXIS_NEG,   /* MPU: x, -y, -z */
    AXIS_TO(1) | AXIS_NEG, AXIS_TO(0), AXIS_TO(2),  /* AK8963: x_mag -> -y, y_mag -> x, z */
};

/* sum * SCALE / n per chip axis, stored straight into its body axis. One copy for all three
 * sensors and both input widths: the division and conversion are float calls (about 28 bytes
 * each) that were else written out in every caller, and one small mode byte instead of the
 * float scale keeps every caller's argument set-up short. n <= 1 skips the division by n
 * (x / 1 is x): a single sample, converted at 1 kHz while a calibration runs, costs no
 * division at all. An int16 sample converts to float exactly as its int32 widening
 * does, so samples need no widened copy. A body axis of the opposite sign is the product with
 * -k: the same float, sign included (0 gives -0), as the negated product.
 *
 * With asa (the magnetometer): each sample times (ASA + 128), in integers (below 2^24, so
 * exact in float: the same value as the float product of the two), then times SCALE's
 * 4912 / 32760 / 256; and the AK8963's own frame. */
static NOINLINE void mpu_scaled(const void *src, uint16_t n, uint8_t mode, float out[3],
                                const uint8_t *asa)
{
    uint8_t scale = (uint8_t)(mode & (SCALED_GYRO | 3u));
    const uint8_t *axis = AXES;
    if (asa != 0) {
        scale = SCALED_MAG;
        axis = &AXES[3];
    }
    float k = PGM_READ_FLOAT(&SCALE[scale]);
    if (n > 1u) {
        k = k / (float)n;
    }
    const uint8_t *p = (const uint8_t *)src;
    for (const uint8_t *end = axis + 3; axis < end; axis++) {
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
        const uint8_t to = PGM_READ_U8(axis);
        out[to >> 1] = (float)v * (((to & AXIS_NEG) != 0u) ? -k : k);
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
