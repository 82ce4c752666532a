/**
 * @file physics.h
 * @brief The truth of the simulated board: orientation, motion, Earth field, temperature.
 *
 * Orientation is a unit quaternion body -> NED (body: x forward, y right, z down; PROTOCOL.md).
 * Motion is scripted as segments on one global time line (ns since the first power-on); every
 * query can look back into earlier segments, so a device model may ask for the truth at a
 * sample instant that lies before the latest scenario step.
 *
 * Within a segment the body rate is constant, so orientation and rate are exact:
 * q(t) = q0 * exp(w_b * (t - t0) / 2) for t0 <= t < t_end, q_end afterwards with rate 0.
 * The exception is a tumble: its rate has a constant magnitude and a smoothly varying
 * direction; orientation and rate are exact functions of one integrated path parameter.
 */
#ifndef PHYSICS_H
#define PHYSICS_H

#include <stdbool.h>
#include <stdint.h>

#define PHYS_G0_MPS2 9.80665  /**< standard gravity; g_ned = (0, 0, +G0) */

/** Unit quaternion, scalar first. */
typedef struct {
    double w;
    double x;
    double y;
    double z;
} quat_t;

/** Frames in which a vibration or a linear acceleration is given. */
typedef enum {
    PHYS_FRAME_BODY = 0,
    PHYS_FRAME_NED
} phys_frame_t;

/** True physical state at one instant, body frame unless stated. */
typedef struct {
    quat_t q;                 /**< body -> NED */
    double accel_mps2[3];     /**< specific force f_b = R^T (a_lin - g_ned) */
    double gyro_dps[3];       /**< body angular rate */
    double mag_ut[3];         /**< Earth field, clean (no hard/soft iron) */
    double temp_c;
} phys_truth_t;

typedef struct physics physics_t;

/** @brief New truth: lying flat, yaw 0, field 48 uT / dip 60 deg / decl 0 deg, 25 degC. */
physics_t *physics_new(void);

/** @brief Free the truth and its history. */
void physics_free(physics_t *p);

/**
 * @brief Earth field from @p t_ns on: strength, dip (positive = pointing down, northern
 * hemisphere), declination (magnetic north = true north rotated by decl, east positive).
 */
void physics_set_field(physics_t *p, uint64_t t_ns, double ut, double dip_deg, double decl_deg);

/** @brief Put the board at aerospace Euler angles (degrees) instantly; stops any motion. */
void physics_orient(physics_t *p, uint64_t t_ns, double roll_deg, double pitch_deg,
                    double yaw_deg);

/**
 * @brief Constant-rate rotation (slerp, shortest way) from the orientation at @p t_ns to the
 * target Euler angles, arriving at t_ns + dur_s.
 */
void physics_rotate_to(physics_t *p, uint64_t t_ns, double dur_s, double roll_deg,
                       double pitch_deg, double yaw_deg);

/** @brief Constant body rates (deg/s) for @p dur_s seconds from @p t_ns, then still. */
void physics_spin(physics_t *p, uint64_t t_ns, double dur_s, const double w_dps[3]);

/**
 * @brief Tumble for @p dur_s seconds from @p t_ns, then still: a smooth, deterministic
 * pseudo-random rotation. The body rate has the constant magnitude @p rate_dps; its direction
 * wanders smoothly: it is the body rate of Euler angles that change at incommensurate rates
 * (drawn from @p seed with the start phases), normalised. The path does not depend on the rate,
 * only how fast it is followed. See sim/SCENARIOS.md for how fast it covers all directions.
 * @return 0, or -1 out of memory (the board then stays still)
 */
int physics_tumble(physics_t *p, uint64_t t_ns, double dur_s, double rate_dps, uint32_t seed);

/**
 * @brief Sinusoidal vibration (linear acceleration) of amplitude @p amp_g at @p hz along
 * @p axis (0..2) of @p frame; hz <= 0 or amp_g == 0 switches it off.
 */
void physics_vibrate(physics_t *p, uint64_t t_ns, double hz, double amp_g, int axis,
                     phys_frame_t frame);

/** @brief Constant linear acceleration (m/s^2) in @p frame from @p t_ns on (zero = off). */
void physics_linear_accel(physics_t *p, uint64_t t_ns, const double a_mps2[3],
                          phys_frame_t frame);

/** @brief The truth at @p t_ns (any time, also before the latest change). */
void physics_truth(const physics_t *p, uint64_t t_ns, phys_truth_t *out);

/** @brief Time at which the current motion segment ends (0 if still). */
uint64_t physics_motion_end_ns(const physics_t *p);

/** @brief Forget segments that ended before @p t_ns (keeps memory bounded in long runs). */
void physics_trim(physics_t *p, uint64_t t_ns);

/* --- frame and angle helpers (pure) --- */

/** @brief Quaternion body -> NED from aerospace Euler angles (yaw, then pitch, then roll). */
quat_t quat_from_euler_deg(double roll_deg, double pitch_deg, double yaw_deg);

/** @brief Euler angles (degrees) of @p q: roll (-180, 180], pitch [-90, 90], yaw [0, 360). */
void quat_to_euler_deg(quat_t q, double *roll_deg, double *pitch_deg, double *yaw_deg);

/** @brief v_ned = R(q) v_body. */
void quat_rotate(quat_t q, const double v[3], double out[3]);

/** @brief Product a (x) b. */
quat_t quat_mul(quat_t a, quat_t b);

/** @brief Conjugate (the inverse of a unit quaternion). */
quat_t quat_conj(quat_t q);

/** @brief Rotation vector (rad, angle in [0, pi]) of a unit quaternion, the shortest way. */
void quat_to_rotvec(quat_t q, double v[3]);

/** @brief v_body = R(q)^T v_ned. */
void quat_rotate_inv(quat_t q, const double v[3], double out[3]);

/** @brief Board mapping, MPU accel/gyro chip frame: (bx, -by, -bz) (PROTOCOL.md). */
void physics_body_to_chip_imu(const double b[3], double chip[3]);

/**
 * @brief Board mapping, AK8963 chip frame: (-by, bx, bz). From chip = (bx, -by, -bz) and
 * HARDWARE.md 3.4: x_mag = y_accel = -by, y_mag = x_accel = bx, z_mag = -z_accel = bz.
 */
void physics_body_to_chip_mag(const double b[3], double chip[3]);

/** @brief Inverse of physics_body_to_chip_imu(): body = (cx, -cy, -cz). */
void physics_chip_imu_to_body(const double chip[3], double b[3]);

/** @brief Inverse of physics_body_to_chip_mag(): body = (y_ak, -x_ak, z_ak) (PROTOCOL.md). */
void physics_chip_mag_to_body(const double chip[3], double b[3]);

#endif /* PHYSICS_H */
