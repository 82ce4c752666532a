/**
 * @file mpu9250_model.h
 * @brief Datasheet model of an MPU9250 (or MPU9255 / MPU6500) with its AK8963, as an I2C slave.
 *
 * The core (mpu9250_model.c) knows nothing of simavr: it is driven by I2C bus events and by
 * simulated time, and takes physical values (m/s^2, deg/s, uT, degC) from a truth callback,
 * encoding them itself (ranges, saturation, DLPF/ODR sample clock, error model, noise).
 * The simavr glue (mpu9250_part.c) connects it to the AVR's TWI and to PD2 (INT).
 *
 * Frames: accel/gyro values are in the MPU chip frame; the magnetic field is in the AK8963's
 * own chip frame (HARDWARE.md 3.4). Mapping from a body frame is the board's job, not the model's.
 */
#ifndef MPU9250_MODEL_H
#define MPU9250_MODEL_H

#include <stdbool.h>
#include <stdint.h>

/** True physical quantities at the sensor, chip frames. */
typedef struct {
    float accel_mps2[3];  /**< specific force (gravity reaction + linear acceleration) */
    float gyro_dps[3];
    float mag_ut[3];      /**< field at the AK8963, its own axes, before hard/soft iron */
    float temp_c;
} mpu_truth_t;

typedef void (*mpu_truth_fn)(void *ctx, uint64_t t_ns, mpu_truth_t *out);

typedef struct {
    uint8_t who_am_i;          /**< 0x71 MPU9250, 0x73 MPU9255, 0x70 MPU6500 (no AK8963) */
    bool has_mag;              /**< AK8963 present on the auxiliary bus */
    uint8_t asa[3];            /**< AK8963 fuse ROM ASAX..ASAZ */
    /* accelerometer: a_meas = M * a_true + bias + noise, M = diag(scale) + cross-axis terms */
    float accel_m[3][3];
    float accel_bias_mps2[3];
    float accel_noise_mps2;    /**< white noise, std dev per sample at the 94 Hz DLPF; the model
                                    scales it by sqrt(BW / 94 Hz) for other A_DLPF settings */
    /* gyroscope: w_meas = diag(scale) * w_true + bias + noise */
    float gyro_scale[3];
    float gyro_bias_dps[3];
    float gyro_noise_dps;      /**< same, at the 92 Hz DLPF, scaled by sqrt(BW / 92 Hz) */
    /* magnetometer (AK8963 frame): m_meas = S * m_true + hard_iron + noise, S symmetric */
    float mag_soft[3][3];
    float mag_hard_ut[3];
    float mag_noise_ut;
    uint32_t seed;             /**< noise generator seed */
} mpu_model_config_t;

/** @brief No errors, no noise, ASA = 128 (unity), MPU9250 with AK8963. */
void mpu_model_config_ideal(mpu_model_config_t *cfg);

/**
 * @brief Realistic errors drawn from @p seed (PS-MPU-9250A-01 section 3, HARDWARE.md 1.7):
 * accel bias up to 60 mg, scale +-3 %, cross-axis +-2 %, noise 8 mg rms at 94 Hz; gyro bias a
 * few deg/s, noise 0.1 deg/s rms; hard iron tens of uT, symmetric soft iron up to ~15 %,
 * mag noise ~0.3 uT; ASA in 160..190 as seen on real parts.
 */
void mpu_model_config_realistic(mpu_model_config_t *cfg, uint32_t seed);

typedef struct mpu_model mpu_model_t;

/** @brief Create a model in its power-on state (PWR_MGMT_1 = 0x01 ... see the RM). */
mpu_model_t *mpu_model_new(const mpu_model_config_t *cfg, mpu_truth_fn truth, void *truth_ctx);
void mpu_model_free(mpu_model_t *m);

/** @brief Power-on reset of both dies (a power cycle of the board). */
void mpu_model_power_on(mpu_model_t *m, uint64_t t_ns);

/* --- I2C slave side, one call per bus event (7-bit addresses) --- */

/** @brief START (or repeated START) with SLA+R/W. @return true = ACK (0x68 always when present;
 *  0x0C only in bypass mode with I2C_MST_EN = 0 and an AK8963 fitted). */
bool mpu_model_i2c_start(mpu_model_t *m, uint8_t addr7, bool read, uint64_t t_ns);
/** @brief Master writes a byte. @return true = ACK. */
bool mpu_model_i2c_write(mpu_model_t *m, uint8_t byte, uint64_t t_ns);
/** @brief Master reads a byte (register auto-increment). */
uint8_t mpu_model_i2c_read(mpu_model_t *m, uint64_t t_ns);
void mpu_model_i2c_stop(mpu_model_t *m, uint64_t t_ns);

/* --- time --- */

/** @brief Run the sample clock and the AK8963 measurement clock up to @p t_ns. */
void mpu_model_advance(mpu_model_t *m, uint64_t t_ns);
/** @brief Time of the next internal event (sample, INT edge, measurement), UINT64_MAX if none. */
uint64_t mpu_model_next_event_ns(const mpu_model_t *m);
/** @brief Level of the INT pin (after ACTL/LATCH/pulse semantics). */
bool mpu_model_int_level(const mpu_model_t *m);

/* --- fault injection (for the tests of later issues) --- */

/** @brief Absent: the device ACKs nothing (unplugged). */
void mpu_model_set_absent(mpu_model_t *m, bool absent);
/** @brief NACK the byte after @p n more bytes of the current or next transfers (-1 = off). */
void mpu_model_nack_after(mpu_model_t *m, int32_t n);
/** @brief Stuck: every data register reads the same bytes and no new samples latch. */
void mpu_model_set_stuck(mpu_model_t *m, bool stuck);
/** @brief The AK8963 stops producing new measurements (DRDY never set again). */
void mpu_model_set_mag_frozen(mpu_model_t *m, bool frozen);

/** @brief Read a register directly (test observation, no side effects). */
uint8_t mpu_model_peek(const mpu_model_t *m, uint8_t reg);
uint8_t mpu_model_ak_peek(const mpu_model_t *m, uint8_t reg);

#endif /* MPU9250_MODEL_H */
