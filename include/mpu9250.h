/**
 * @file mpu9250.h
 * @brief MPU9250 / MPU9255 / MPU6500 + AK8963 driver over the abstract I2C bus.
 *
 * Set-up talks to the AK8963 in bypass mode, then hands it to the MPU's internal I2C master,
 * which copies ST1..ST2 into EXT_SENS_DATA every sample: one 23-byte burst from INT_STATUS
 * then carries the data-ready flag, accelerometer, temperature, gyroscope and magnetometer.
 */
#ifndef MPU9250_H
#define MPU9250_H

#include <stdbool.h>
#include <stdint.h>
#include "i2c_bus.h"
#include "status.h"

#define MPU9250_ADDR 0x68u  /**< AD0 low */

/** Bytes of one burst: INT_STATUS, 14 accel/temp/gyro, 8 AK8963 (ST1, 6 data, ST2). */
#define MPU9250_BURST_LEN 23u

/** @name The FIFO (RM 4.17): every sample pushes accel then gyro, 12 big-endian bytes */
/** @{ */
#define MPU9250_FIFO_SAMPLE 12u
#define MPU9250_FIFO_SIZE 512u
#define MPU9250_REG_FIFO_COUNT 0x72u   /**< FIFO_COUNTH, then L (reading H latches both) */
#define MPU9250_REG_FIFO_DATA 0x74u    /**< FIFO_R_W */
#define MPU9250_REG_MAG_DATA 0x49u     /**< EXT_SENS_DATA_00: the AK8963's ST1 .. ST2 */
#define MPU9250_MAG_DATA_LEN 8u
#define MPU9250_REG_USER_CTRL 0x6Au
/** @} */

typedef enum {
    IMU_NONE = 0,
    IMU_MPU9250,
    IMU_MPU9255,
    IMU_MPU6500
} imu_kind_t;

typedef struct {
    uint8_t smplrt_div;  /**< ODR = 1 kHz / (1 + div) (RM 4.4, DLPF 1..6) */
    uint8_t dlpf_cfg;    /**< gyro DLPF_CFG 1..6 */
    uint8_t a_dlpf_cfg;  /**< accel A_DLPF_CFG 0..7 */
    uint8_t gyro_fs;     /**< 0..3: +-250, 500, 1000, 2000 dps */
    uint8_t accel_fs;    /**< 0..3: +-2, 4, 8, 16 g */
} mpu9250_config_t;

/** @brief Defaults: 1 kHz, gyro 92 Hz, accel 99 Hz, +-1000 dps, +-4 g. */
extern const mpu9250_config_t MPU9250_CONFIG_DEFAULT;

typedef struct {
    const i2c_bus_t *bus;
    imu_kind_t imu;
    bool has_mag;
    uint8_t asa[3];          /**< AK8963 fuse ROM sensitivity adjustment */
    mpu9250_config_t cfg;
} mpu9250_t;

/** One sample, raw counts in the chips' own frames. */
typedef struct {
    bool fresh;              /**< INT_STATUS said RAW_DATA_RDY */
    int16_t accel[3];        /**< MPU chip frame */
    int16_t temp;
    int16_t gyro[3];         /**< MPU chip frame */
    int16_t mag[3];          /**< AK8963 chip frame, before ASA */
    bool mag_new;            /**< ST1.DRDY: a measurement not seen before */
    bool mag_overflow;       /**< ST2.HOFL: the measurement is invalid */
} mpu9250_raw_t;

/** @brief One read of WHO_AM_I: STATUS_OK when something answers at MPU9250_ADDR. */
status_t mpu9250_probe(const i2c_bus_t *bus);

/**
 * @brief Probe, reset and configure the IMU and its magnetometer.
 * @return STATUS_OK with dev->imu and dev->has_mag set (an MPU6500, or an AK8963 that does not
 *         answer, is OK with has_mag = false); STATUS_NACK / STATUS_TIMEOUT when no IMU answers;
 *         STATUS_ID for an unknown WHO_AM_I; dev->imu = IMU_NONE after any error.
 */
status_t mpu9250_init(mpu9250_t *dev, const i2c_bus_t *bus, const mpu9250_config_t *cfg)
    WARN_UNUSED;

/** @brief Length of the per-sample burst (from INT_STATUS) for this device. */
uint8_t mpu9250_burst_len(const mpu9250_t *dev);

/** @brief Read one burst (blocking, over the bus) and decode it. */
status_t mpu9250_read(const mpu9250_t *dev, mpu9250_raw_t *out) WARN_UNUSED;

/** @brief Decode a burst read from INT_STATUS (pure). */
void mpu9250_decode(const mpu9250_t *dev, const uint8_t *burst, mpu9250_raw_t *out);

/** @brief One FIFO sample (MPU9250_FIFO_SAMPLE bytes) into out->accel and out->gyro; out->fresh
 *  is set, the other fields are left alone. */
void mpu9250_decode_fifo(const uint8_t *sample, mpu9250_raw_t *out);

/** @brief The AK8963's ST1 .. ST2 as copied by the MPU's I2C master (MPU9250_MAG_DATA_LEN
 *  bytes from MPU9250_REG_MAG_DATA) into out->mag, mag_new (ST1.DRDY) and mag_overflow. */
void mpu9250_decode_mag(const mpu9250_t *dev, const uint8_t *st1_to_st2, mpu9250_raw_t *out);

/** @brief The USER_CTRL value that empties the FIFO and keeps everything else running. */
uint8_t mpu9250_fifo_reset_ctrl(const mpu9250_t *dev);

/** @brief Name for reports, in flash (pgm.h): "mpu9250", "mpu9255", "mpu6500" or "none". */
const char *mpu9250_imu_name_P(imu_kind_t imu);

#endif /* MPU9250_H */
