/**
 * @file cal_proc.h
 * @brief The field calibration procedures of the paper (section 2.2) as state machines fed with
 * samples and the time: gyro bias while still (eq. 18), six-position accelerometer (eqs. 15-17
 * plus cross-axis terms), magnetometer ellipsoid fit on the board (eqs. 19-20). They print the
 * protocol's `@cal` events and `#` prompts; the caller stores what they produce.
 */
#ifndef CAL_PROC_H
#define CAL_PROC_H

#include <stdbool.h>
#include <stdint.h>
#include "calib.h"
#include "mag_fit.h"

typedef enum {
    CALP_IDLE = 0,
    CALP_GYRO,
    CALP_ACCEL,
    CALP_MAG
} calp_sensor_t;

/** Stillness thresholds (README "Calibration"): per 250 ms block of samples. */
#define CALP_BLOCK_MS        250u
#define CALP_STILL_GYRO_DPS  0.5f   /**< standard deviation of each gyro axis */
#define CALP_STILL_ACC_MPS2  0.15f  /**< standard deviation of each accelerometer axis */
#define CALP_DRIFT_GYRO_DPS  0.5f   /**< change of a block mean against the previous block */
#define CALP_DRIFT_ACC_MPS2  0.15f
#define CALP_GYRO_STILL_MS   2000u  /**< averaging window of the gyro bias */
#define CALP_GYRO_TIMEOUT_MS 30000u
#define CALP_FACE_STILL_MS   1000u  /**< a face is taken after this long still */
#define CALP_FACE_MAX_DEG    10.0f  /**< how far a body axis may be from gravity */
#define CALP_ACCEL_TIMEOUT_MS 180000u
#define CALP_MAG_TIMEOUT_MS  90000u
#define CALP_MAG_COVERAGE_PCT 90u   /**< direction bins to visit before the fit is tried */

/** Statistics of one block. Each sensor's sums, sums of squares and previous means lie one
 * after the other in this order (block_add and the stillness program of cal_proc.c). */
typedef struct {
    float g_sum[3];
    float g_sq[3];
    float g_prev[3];
    float a_sum[3];
    float a_sq[3];
    float a_prev[3];
    uint16_t n;
    uint32_t start_ms;
    bool have_prev;
} calp_block_t;

/** The stillness detection of the gyro's and the accelerometer's procedures and the faces'
 * means: the magnetometer's procedure uses none of it, and shares its memory. The sums come
 * first (within an ldd/std's reach of the struct's address), the block last: it is the part that
 * the procedure's result may overlay when it is written (cal_proc.c, calp_result()). */
typedef struct {
    uint8_t still_blocks;      /**< consecutive still blocks (read up to 8; may wrap after) */
    bool prompted;             /**< a prompt was given for this still episode */
    float acc_sum[3];          /**< sums over the consecutive still blocks */
    float gyr_sum[3];
    uint16_t sum_n;            /**< samples in the sums: at most the 8 blocks of the gyro's 2 s
                                    when read (about 2,000 at 1 kHz); afterwards unread */
    float mean[6][3];          /**< accelerometer: specific force on each face, m/s^2, body */
    calp_block_t blk;
} calp_still_t;

typedef struct {
    calp_sensor_t sensor;
    calp_sensor_t next;        /**< a chain's next procedure, begun with the next sample */
    bool chain;                /**< `cal all`: gyro, then accel, then mag */
    uint8_t progress;          /**< faces taken (accel: bit per face, x+ x- y+ y- z+ z-),
                                    coverage tens printed (mag); also for displays */
    uint32_t start_ms;
    /* the sensors' parts (one at a time: the work areas share memory) */
    union {
        calp_still_t st;           /**< the gyro's and the accelerometer's */
        struct {
            mag_fit_area_t area;   /**< area.fit while collecting; area.solve.sv over its sums */
            bool solving;
        } mag;
    } u;
    /* inputs of the magnetometer fit's frame change */
    uint8_t asa[3];
} calp_t;

typedef enum {
    CALP_RUNNING = 0,  /**< nothing to do for the caller */
    CALP_DONE,         /**< @p out holds the new calibration: store it */
    CALP_FAILED        /**< failed; the previous calibration stays in force */
} calp_event_t;

/** @brief Nothing running. */
void calp_init(calp_t *p);

/**
 * @brief Start a procedure (prints `@cal <sensor> start` and the first prompt).
 * @param chain true for `cal all` (gyro first; @p sensor is ignored)
 */
void calp_start(calp_t *p, calp_sensor_t sensor, bool chain, const uint8_t asa[3],
                uint32_t now_ms);

/** @brief Stop a running procedure: `@cal <sensor> failed reason=aborted`. */
void calp_abort(calp_t *p);

/** @brief True while a procedure runs (or a chain waits for its next one). */
bool calp_is_running(const calp_t *p);

/**
 * @brief The work area when no procedure uses it (between the procedures of a chain, or idle),
 * else NULL: at least 300 bytes, aligned for floats.
 */
void *calp_scratch(calp_t *p);

/** Where calp_result() lies in the work area: after the first 124 bytes of calp_scratch (the
 *  caller's EEPROM buffer while it saves the result) and after the accelerometer's face means,
 *  inside the magnetometer solver's work arrays, before its result, which mag_result() reads
 *  while it fills calp_result() (all no longer needed when a procedure finishes). */
#define CALP_RESULT_OFFSET 128u

/**
 * @brief A calib_t in the work area for calp_feed()'s @p out: the caller needs none of its own
 * (117 bytes of the deepest stack path). Valid from a CALP_DONE until the next calp_feed().
 */
calib_t *calp_result(calp_t *p);

/**
 * @brief One accelerometer + gyro sample, uncalibrated, body frame (m/s^2, deg/s).
 * @param cal the calibration in force: a finished procedure copies it to @p out and replaces
 *            its own sensor's part
 * @return CALP_DONE with @p out filled, CALP_FAILED, or CALP_RUNNING
 */
calp_event_t calp_feed(calp_t *p, const float acc[3], const float gyr[3], uint32_t now_ms,
                       const calib_t *cal, calib_t *out);

/** @brief One new magnetometer sample: AK8963 16-bit counts, its own frame, before ASA. */
void calp_feed_mag(calp_t *p, const int16_t counts[3]);

/** @brief Face name for a face index 0..5: "x+", "x-", "y+", "y-", "z+", "z-" (in flash). */
const char *calp_face_name_P(uint8_t face);

/**
 * @brief Solve the six accelerometer face means (pure; for tests): offset b and matrix M with
 * calibrated = M (raw - b). @return false if the faces do not give a sane solution.
 */
bool calp_accel_solve(const float mean[6][3], float offset[3], float m[3][3]);

#endif /* CAL_PROC_H */
