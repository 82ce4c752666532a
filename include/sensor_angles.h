/**
 * @file sensor_angles.h
 * @brief Orientation from one sensor alone (paper section 2.1), body frame of PROTOCOL.md.
 *
 * The accelerometer measures specific force f (lying flat f = (0, 0, -g)); the paper's a_S is
 * the gravity vector seen in the body, a_S = -f, so eqs. 6-7 read roll = atan2(-f_y, -f_z),
 * pitch = atan2(f_x, sqrt(f_y^2 + f_z^2)). Pure functions: degenerate input gives 0, never NaN.
 */
#ifndef SENSOR_ANGLES_H
#define SENSOR_ANGLES_H

/**
 * @brief Roll and pitch in degrees from specific force, aerospace sequence (eqs. 6-7): roll in
 * (-180, 180], a roll within 0.005 deg of -180 given as 180 (two decimals would print it as
 * -180.00), pitch in [-90, 90].
 */
void angles_accel_roll_pitch(const float f[3], float *roll_deg, float *pitch_deg);

/**
 * @brief Tilt-compensated magnetic heading in [0, 360) degrees (eqs. 13-14 in their physical
 * form: the field is levelled with the roll and pitch it was measured at).
 */
float angles_mag_heading(const float m[3], float roll_deg, float pitch_deg);

/** @brief atan2(y, x) in degrees (one copy of the call and the conversion, shared). */
float angles_atan2_deg(float y, float x);

/** @brief Wrap an angle into [0, 360): the last 0.005 deg below 360 give 0 (two decimals would
 *  print them as 360.00); infinite, NaN or beyond +-1e6 give 0. */
float angles_wrap360(float deg);

#endif /* SENSOR_ANGLES_H */
