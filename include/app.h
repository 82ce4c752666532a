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
#include "compass.h"
#include "fault.h"
#include "fusion.h"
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
#define APP_FAULT_HOLD_MS   500u   /**< a saturated or overflowing reading's fault lasts this */
#define APP_STUCK_MS        1000u  /**< unchanged data this long is a stuck sensor ... */
#define APP_ALIVE_MS        100u   /**< ... while the other one changed this recently */

typedef struct {
    /* The bytes, flags and times first: within the 0..63 displacement of an ldd/std, for the
     * functions that reach app_t through a pointer (OPAQUE in app.c); the arrays and the
     * structs of the other modules after them. */
    const mpu9250_t *dev;      /**< detected sensors (dev->imu = IMU_NONE: nothing answered) */
    bool mag_fitted;           /**< dev->has_mag, copied at init (one load instead of three) */
    const nvm_if_t *nvm;       /**< where the calibration record lives */
    cal_status_t cal;
    stream_t stream;
    uint8_t rate_hz;
    uint32_t next_record_ms;
    uint32_t last_ms;          /**< time of the last sample */
    uint8_t rx_ms;             /**< low 8 bits of last_ms when the last byte came in */
    uint8_t cal_pending;       /**< APP_CAL_*: a sample (and a field) for the procedure */
    uint8_t win_took;          /**< samples in the window that waits (>= APP_WINDOW) */
    /** The data checks (app_on_sample, app_tick): when the accelerometer and gyro bytes last
     *  changed, when the field last did, and the last reading at the end of its range (IMU)
     *  or with the overflow flag (AK8963). Set at every sample: here, within reach of an
     *  ldd/std, not at the end. */
    uint32_t imu_changed_ms;
    uint32_t mag_changed_ms;
    uint32_t saturated_ms;
    uint32_t overflow_ms;
    /* from have_sample to the end of win[]: what app_sensors_restarted() clears at once */
    bool have_sample;          /**< a correction window of accelerometer and gyro is done */
    bool have_mag;             /**< the magnetometer has given a valid measurement */
    uint8_t win_n;
    bool win_mag;              /**< a new field sample came in this window */
    uint8_t win_ready;         /**< APP_WIN_*: a window waits for app_tick() */
    uint8_t corr_n;            /**< windows since the last correction */
    uint8_t corr_samples;      /**< ... and their samples */
    bool corr_mag;             /**< ... and a field sample came during them */
    bool gyr_started;          /**< integration initialised from the accelerometer and mag */
    uint8_t pair_n;            /**< samples in win[6..8] (0 .. APP_PREDICT_N - 1) */
    /** Sums of the window means (and of the field samples) since the last record, turned into
     *  their means when a record is made: a record stands for its whole period (a boxcar
     *  filter), so its noise falls with the square root of the samples in it. rec_n,
     *  rec_mag_n and rec[] are one run (cleared at once). */
    uint16_t rec_n;            /**< windows in rec[0..5] */
    uint8_t rec_mag_n;         /**< magnetometer samples in rec[6..8] */
    float rec[9];
    /** Correction window: raw accelerometer and gyro sums over APP_WINDOW samples (integers:
     *  4 additions per sample). Their means, calibrated, feed the records, the gyro-only angles
     *  and the filter's correction; only the gyro's prediction runs at every sample.
     *  win[6..8]: the gyro sums of the samples since the last prediction (APP_PREDICT_N).
     *  gyr_k and gyr_o follow: the prediction reaches them from win[6..8] by displacement. */
    int32_t win[9];
    float gyr_k[3];            /**< half angle of one sample per gyro count, body axis, rad */
    float gyr_o[3];            /**< minus the calibrated bias as a half angle per prediction */
    float accel_mps2[3];       /**< last window's mean, body frame, calibrated (while a
                                    calibration runs: the last sample, uncalibrated, for it) */
    float gyro_dps[3];
    float mag_ut[3];           /**< last field sample, body frame, calibrated */
    float mag_uncal_ut[3];     /**< last valid field, body frame, ASA applied, uncalibrated */
    float gyr_q[4];            /**< gyro-only attitude by integration (eqs. 11-12), q(body->NED) */
    mpu9250_raw_t raw;         /**< last sample, chip frames */
    calib_t calib;             /**< in force (identity parts where not calibrated) */
    fusion_t fus;              /**< the fused attitude */
    calp_t calp;               /**< the running calibration procedure, if any */
    motioncal_rx_t mc;         /**< MotionCal calibration packet being received */
    line_reader_t line;
    fault_t fault;             /**< the devices in fault (the bus's are set by the firmware) */
} app_t;

/**
 * @brief Defaults after reset: stream angles at 10 records per second; the calibration and the
 * declination are loaded from @p nvm (cal=none on a blank one, cal=invalid on a bad one).
 */
void app_init(app_t *app, const mpu9250_t *dev, const nvm_if_t *nvm);

/** @brief The magnetometer's name in @boot, info and the boot screen: "ak8963" or "none"
 *  (flash). */
const char *app_mag_name_P(bool fitted);

/** @brief The calibration status's name (cal=...): "none", "loaded" or "invalid" (flash). */
const char *app_cal_name_P(cal_status_t cal);

/** @brief Print the @boot event; @p reset_P is "power", "external", "wdt" or "brownout". */
void app_report_boot(const app_t *app, const char *reset_P);

/**
 * @brief The samples stopped or start again (a fault of the bus or the IMU, a new set-up of the
 * IMU): the estimates and records start over from the next samples, as after reset, with the
 * calibration in force; whether there is a magnetometer is taken from the driver again.
 */
void app_sensors_restarted(app_t *app);

/** A line holding a byte no keyboard types, followed by this much silence, is ended by
 *  app_tick() as its newline would end it (app.c, app_tick). */
#define APP_RX_SILENCE_MS 100u

/** @brief Feed one received byte (commands run when their line ends). */
void app_feed_byte(app_t *app, uint8_t byte);

/** @brief Run one complete command line (for tests and for app_feed_byte). */
void app_run_line(app_t *app, char *line);

/**
 * @brief A new sample from the driver (one every 1 / ODR; the gyro integration counts on it).
 * @param now_ms the time, for the calibration procedures
 */
void app_on_sample(app_t *app, const mpu9250_raw_t *raw, uint32_t now_ms);

/** @brief The ODR the sample stream runs at (the time step of the gyro's prediction). */
#define APP_SAMPLE_HZ 1000u
/** @brief Samples per correction window: 100 Hz, the magnetometer's rate. */
#define APP_WINDOW 10u
/** A window grows while the previous one waits for app_tick(), up to this many samples; the
 *  reader leaves further samples in the IMU's FIFO until there is room (app_sample_room). */
#define APP_WINDOW_MAX 40u
/** Samples per prediction: the quaternion turns by the sum of two samples, 500 times a second
 *  at 1 kHz (every sample is used; one turn costs about 5,000 cycles, and 1,000 of them a
 *  second would leave no time for the corrections and the display). A divisor of APP_WINDOW. */
#define APP_PREDICT_N 2u
/** Windows per correction: 50 corrections a second (one costs about 40,000 cycles; BROAD's
 *  error at that rate: test_replay.sh). The records still get every window's means. */
#define APP_CORRECT_EVERY 2u
#define APP_WIN_READY 0x01u  /**< app_t::win_ready: the means of a window are in */
#define APP_WIN_MAG 0x02u    /**< ... and a field sample came during it */
#define APP_CAL_SAMPLE 0x01u /**< app_t::cal_pending: app->raw is new for the procedure */
#define APP_CAL_MAG 0x02u    /**< ... and so is its field */

/**
 * @brief The fused attitude, aerospace ZYX, degrees; yaw is a true heading (declination added)
 * in [0, 360) when there is a magnetometer, else relative to the start.
 * @param e_deg roll, pitch, yaw
 */
void app_fused_euler(const app_t *app, float e_deg[3]);

/** @brief Emit the active stream's record when it is due. */
void app_tick(app_t *app, uint32_t now_ms);

/** @brief Whether n more samples can be given to app_on_sample() now (a window that has
 *  grown to APP_WINDOW_MAX while the previous one waits must not grow further). */
bool app_sample_room(const app_t *app, uint8_t n);

/**
 * @brief What the OLED compass shows now: the fused roll, pitch and heading (yaw plus the
 * declination; unknown without a magnetometer or before the first window), and the status
 * marks (calibrated, fault, stream on).
 */
void app_compass_view(const app_t *app, compass_view_t *view);

#endif /* APP_H */
