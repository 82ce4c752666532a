/**
 * @file app.h
 * @brief The firmware's behaviour on the serial port (PROTOCOL.md), independent of the chip:
 * the boot report, the command set, and the data records of the active stream. The firmware
 * (firmware/main.c) feeds it received bytes, samples and the time; host tests do the same.
 */
#ifndef APP_H
#define APP_H

#include <stdbool.h>
#include <stdint.h>
#include "cal_proc.h"
#include "cal_store.h"
#include "calib.h"
#include "line_reader.h"
#include "motioncal.h"
#include "mpu9250.h"

typedef enum {
    STREAM_OFF = 0,
    STREAM_ANGLES,
    STREAM_SENSORS,
    STREAM_CAL,
    STREAM_RAW,
    STREAM_MOTIONCAL
} stream_t;

typedef enum {
    CAL_NONE = 0,     /**< nothing ever stored */
    CAL_LOADED,
    CAL_INVALID       /**< a stored record failed its checks */
} cal_status_t;

#define APP_RATE_DEFAULT_HZ 10u
#define APP_RATE_MIN_HZ     1u
#define APP_RATE_MAX_HZ     100u

typedef struct {
    line_reader_t line;
    const mpu9250_t *dev;      /**< detected sensors (dev->imu = IMU_NONE: nothing answered) */
    const nvm_if_t *nvm;       /**< where the calibration record lives */
    cal_status_t cal;
    calib_t calib;             /**< in force (identity parts where not calibrated) */
    stream_t stream;
    uint8_t rate_hz;
    uint32_t next_record_ms;
    bool have_sample;          /**< accelerometer and gyro have given a sample */
    uint32_t last_ms;          /**< time of the last sample */
    bool have_mag;             /**< the magnetometer has given a valid measurement */
    mpu9250_raw_t raw;         /**< last sample, chip frames */
    float accel_mps2[3];       /**< last sample, body frame, calibrated */
    float gyro_dps[3];
    float mag_ut[3];
    float mag_uncal_ut[3];     /**< last valid field, body frame, ASA applied, uncalibrated */
    /** Sums of the calibrated accel, gyro and field since the last record, turned into their
     *  means when a record is made: a record stands for its whole period (a boxcar filter), so
     *  its noise falls with the square root of the samples in it. */
    float rec[9];
    uint16_t rec_n;            /**< accel and gyro samples in rec[0..5] */
    uint8_t rec_mag_n;         /**< magnetometer samples in rec[6..8] */
    float gyr_euler_deg[3];    /**< gyro-only roll, pitch, yaw by integration (eqs. 11-12) */
    float gyr_rate_sum[3];     /**< body rates summed over GYR_INT_SAMPLES samples */
    uint8_t gyr_n;             /**< samples in gyr_rate_sum */
    bool gyr_started;          /**< integration initialised from the accelerometer and mag */
    calp_t calp;               /**< the running calibration procedure, if any */
    motioncal_rx_t mc;         /**< MotionCal calibration packet being received */
} app_t;

/**
 * @brief Defaults after reset: stream angles at 10 records per second; the calibration and the
 * declination are loaded from @p nvm (cal=none on a blank one, cal=invalid on a bad one).
 */
void app_init(app_t *app, const mpu9250_t *dev, const nvm_if_t *nvm);

/** @brief Print the @boot event; @p reset_P is "power", "external", "wdt" or "brownout". */
void app_report_boot(const app_t *app, const char *reset_P);

/** @brief Feed one received byte (commands run when their line ends). */
void app_feed_byte(app_t *app, uint8_t byte);

/** @brief Run one complete command line (for tests and for app_feed_byte). */
void app_run_line(app_t *app, char *line);

/**
 * @brief A new sample from the driver (one every 1 / ODR; the gyro integration counts on it).
 * @param now_ms the time, for the calibration procedures
 */
void app_on_sample(app_t *app, const mpu9250_raw_t *raw, uint32_t now_ms);

/** @brief The ODR the sample stream runs at (for the gyro integration's time step). */
#define APP_SAMPLE_HZ 1000u

/** @brief Emit the active stream's record when it is due. */
void app_tick(app_t *app, uint32_t now_ms);

#endif /* APP_H */
