/**
 * @file fusion.h
 * @brief Quaternion attitude filter (gyro + accelerometer + magnetometer), body frame of
 * PROTOCOL.md (x forward, y right, z down), earth frame NED with magnetic north along x.
 *
 * Mahony-type complementary filter with the robustness features of x-io Fusion: gyro-bias
 * integral only while still, acceleration rejection, magnetic rejection, both with a recovery
 * timeout (for the accelerometer, only samples of magnitude g that point elsewhere count
 * towards it: shaking never makes it trusted again), initialisation from the first
 * accelerometer (+ magnetometer) sample and a high gain during start-up and while still. The
 * magnetometer corrects heading only (it never tilts the estimate).
 * The state is a quaternion q(body -> NED); Euler angles are computed only on request.
 */
#ifndef FUSION_H
#define FUSION_H

#include <stdbool.h>
#include <stdint.h>

/** @name The filter's tuning (fixed: a settings copy would cost 56 bytes of the 2 KB SRAM) */
/** @{ */
#define FUSION_KP_ACC 0.5f          /**< accel feedback gain, rad/s per rad of tilt error */
#define FUSION_KP_MAG 0.1f          /**< mag feedback gain, rad/s per rad of heading error */
#define FUSION_KI 0.2f              /**< bias integral gain, 1/s^2 (used only while still) */
#define FUSION_KP_STEADY 2.0f       /**< gain of both corrections once still (and of the
                                         accelerometer's as long as it stays still) */
#define FUSION_STEADY_S 0.2f        /**< still this long: the steady gains, s */
#define FUSION_STEADY_END_S 3.0f    /**< still this long: the magnetometer's gain down to
                                         FUSION_KP_MAG_STILL, s */
#define FUSION_KP_MAG_STILL 0.5f    /**< mag gain still for longer (its bias loop with
                                         FUSION_KI damped: zeta 0.56) */
#define FUSION_KP_START 10.0f       /**< gain of both corrections during start-up */
#define FUSION_START_S 1.5f         /**< start-up duration, s */
#define FUSION_GRAVITY_MPS2 9.80665f
#define FUSION_ACC_REJECT_MPS2 0.98f /**< reject accel when | |f| - g | exceeds this, m/s^2 */
#define FUSION_ACC_REJECT_DEG 8.0f  /**< reject accel when its tilt disagrees by more, deg */
#define FUSION_MAG_REJECT_UT 8.0f   /**< reject mag when its vertical or horizontal part moves */
#define FUSION_REJECT_HOLD_S 0.1f   /**< a rejection lasts at least this long after a bad one */
#define FUSION_RECOVERY_S 10.0f     /**< rejected longer than this: accept again (re-learn) */
#define FUSION_STILL_DPS 5.0f       /**< still when |gyro - bias| is below this, deg/s, */
#define FUSION_STILL_TURN 0.035f     /**< ... and the measured down turned by less than this
                                         since the last correction, rad (|f| close to g
                                         tells no vibration from rest: shaking along an axis
                                         keeps |f| near g for half of every cycle) */
#define FUSION_STILL_S 1.5f         /**< ... for this long before the bias integral runs, s
                                         (no bias learning while recovering) */
#define FUSION_BIAS_MAX_RADPS 0.35f /**< the bias estimate's bound, rad/s (20 deg/s: the
                                         MPU9250 ZRO tolerance is +-5 deg/s) */
/** @} */

/** Filter state, caller-allocated. Treat the fields as read-only. */
typedef struct {
    float q[4];               /**< q(body -> NED), scalar first (w, x, y, z), normalised by
                                   each correction (between corrections its norm drifts by
                                   |w dt / 2|^2 per sample, far below 1e-3) */
    float fb_half[3];         /**< feedback rate times half the sample period, rad: added to
                                   every sample's half angle until the next correction */
    float bias_fb[3];         /**< integral feedback, rad/s (= -gyro bias) */
    float time_s;             /**< time since the first correction, saturates after start-up */
    float still_t;            /**< time the board has been still, s (saturates at
                                   FUSION_STEADY_END_S) */
    float acc_hold_t;         /**< accel rejected while > 0, s */
    float acc_bad_t;          /**< accumulated rejection time, for the recovery timeout, s */
    float mag_hold_t;         /**< mag rejected while > 0, s */
    float mag_bad_t;          /**< accumulated mag rejection time, s */
    float mag_ref_v;          /**< learned vertical field (along down), uT */
    float mag_ref_h;          /**< learned horizontal field, uT */
    float down_prev[3];       /**< the last correction's measured down (unit): stillness
                                   needs it to stay put */
    float g_lo2;              /**< (g - acc_reject)^2, precomputed */
    float g_hi2;              /**< (g + acc_reject)^2, precomputed */
    float tilt_sin2;          /**< 0.25 * sin^2(acc_reject_deg), precomputed */
    float still2;             /**< (still_dps in rad/s)^2, precomputed */
    float mag_reject_ut;      /**< FUSION_MAG_REJECT_UT, as a register of the programs */
    uint8_t flags;            /**< FUSION_FLAG_* */
} fusion_t;

#define FUSION_FLAG_INIT 0x01u          /**< the quaternion has been initialised */
#define FUSION_FLAG_MAG_REF 0x02u       /**< a magnetic reference has been learned */
#define FUSION_FLAG_ACC_REJECTED 0x04u  /**< last correction ignored the accelerometer */
#define FUSION_FLAG_MAG_REJECTED 0x08u  /**< last correction ignored the magnetometer */
#define FUSION_FLAG_STILL 0x10u         /**< last correction ran the bias integral */

/**
 * @brief Initialise the filter (tuning: the FUSION_* constants above).
 * @param f state to initialise
 */
void fusion_init(fusion_t *f);

/**
 * @brief Forget the attitude, the bias and the references.
 * @param f state
 */
void fusion_reset(fusion_t *f);

/**
 * @brief Prediction from one gyro sample: q += q (x) (0, h + fb_half), no normalisation.
 * About 25 float operations: run it for every sample (the firmware: every pair of samples).
 * @param f state (nothing happens before the first correction has initialised it)
 * @param half_angle_rad half the rotation of this sample, body frame, rad: w dt / 2 with the
 *        calibrated rate w (rad/s) and the sample period dt (s); the caller may fold the gyro's
 *        scale into one multiply-add per axis
 */
void fusion_predict(fusion_t *f, const float half_angle_rad[3]);

/**
 * @brief Correction from the accelerometer (and magnetometer): normalises q, sets the feedback
 * used by the next predictions, learns the gyro bias while still. The first valid call
 * initialises the attitude from the accelerometer and magnetometer. Run it at the
 * magnetometer's rate (or every sample), with the mean of the samples since the last one.
 * @param f state
 * @param gyr_dps mean calibrated rate since the last correction, deg/s (stillness test), or NULL
 * @param acc_mps2 mean specific force, m/s^2, body frame (flat: (0, 0, -g)), or NULL
 * @param mag_ut calibrated field, uT, body frame, or NULL when there is no new sample
 * @param dt_s time since the previous correction, s (ignored unless in (0, 1])
 * @param sample_dt_s period of the predictions that follow, s (sets fb_half)
 */
void fusion_correct(fusion_t *f, const float *gyr_dps, const float *acc_mps2,
                    const float *mag_ut, float dt_s, float sample_dt_s);

/**
 * @brief One full step at one rate: fusion_correct() then fusion_predict() with the same
 * sample (for host tools and tests; the firmware runs the two at their own rates).
 * @param f state
 * @param gyr_dps angular rate, deg/s, body frame
 * @param acc_mps2 specific force, m/s^2, body frame (flat: (0, 0, -g))
 * @param mag_ut calibrated field, uT, body frame, or NULL when there is no new sample
 * @param dt_s time since the previous update, s (ignored unless in (0, 1])
 */
void fusion_update(fusion_t *f, const float gyr_dps[3], const float acc_mps2[3],
                   const float mag_ut[3], float dt_s);

/**
 * @brief Euler angles of the estimate, aerospace ZYX, degrees (yaw from magnetic north: the
 * caller adds its declination).
 * @param f state
 * @param roll_deg out, (-180, 180]
 * @param pitch_deg out, [-90, 90]
 * @param yaw_deg out, [0, 360), clockwise seen from above
 */
void fusion_euler(const fusion_t *f, float *roll_deg, float *pitch_deg, float *yaw_deg);

/**
 * @brief Estimated gyro bias (what the filter subtracts), deg/s.
 * @param f state
 * @param bias_dps out, 3 values
 */
/**
 * The quaternion helpers the filter is made of, public for the gyro-only integration
 * (q = q(body -> NED), scalar first). quat_turn: q += q (x) (0, h), h the half rotation
 * angles in rad (no normalisation). quat_normalise: false (q untouched) when q is no longer
 * a finite non-zero quaternion. quat_from_euler / quat_euler: roll, pitch, yaw in degrees,
 * aerospace sequence ZYX; quat_euler gives roll and pitch by the accelerometer's formulas on
 * the rotated gravity (so through pitch +-90 the same way) and yaw in [0, 360).
 */
void quat_turn(float q[4], const float h[3]);
bool quat_normalise(float q[4]);
void quat_from_euler(float q[4], const float e_deg[3]);
void quat_euler(const float q[4], float e_deg[3]);
/** q from one sample: roll and pitch of the specific force acc, yaw the tilt-compensated
 * heading of mag plus decl_deg, wrapped to [0, 360) (0 when mag is NULL). */
void quat_from_sample(float q[4], const float acc[3], const float *mag, float decl_deg);

void fusion_gyro_bias(const fusion_t *f, float bias_dps[3]);

#endif /* FUSION_H */
