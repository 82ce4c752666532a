/**
 * @file test_units.c
 * @brief Units and axis mapping into the body frame, and the single-sensor angles.
 */
#include "imu_units.h"
#include "sensor_angles.h"
#include "unit.h"

#define TOL_MPS2 1e-4
#define TOL_DPS 1e-4
#define TOL_UT 1e-4
#define TOL_DEG 1e-3

static void test_units_accel_flat_board_reads_minus_g_on_body_z(void)
{
    /* breakout flat, components up: the chip's +Z reads +1 g (8192 counts at +-4 g) */
    const int16_t raw[3] = { 0, 0, 8192 };
    float b[3];
    imu_accel_body_mps2(raw, 1u, b);
    CHECK_NEAR(b[0], 0.0, TOL_MPS2);
    CHECK_NEAR(b[1], 0.0, TOL_MPS2);
    CHECK_NEAR(b[2], -9.80665, TOL_MPS2);
}

static void test_units_accel_scale_follows_full_scale_code(void)
{
    const int16_t raw[3] = { 16384, -16384, 2048 };
    float b[3];
    imu_accel_body_mps2(raw, 0u, b);  /* +-2 g: 16384 LSB/g */
    CHECK_NEAR(b[0], 9.80665, TOL_MPS2);
    CHECK_NEAR(b[1], 9.80665, TOL_MPS2);   /* body y = chip -Y */
    CHECK_NEAR(b[2], -9.80665 / 8.0, TOL_MPS2);
    imu_accel_body_mps2(raw, 3u, b);  /* +-16 g: 2048 LSB/g */
    CHECK_NEAR(b[0], 8.0 * 9.80665, 1e-3);
    CHECK_NEAR(b[2], -9.80665, TOL_MPS2);
}

static void test_units_gyro_maps_axes_and_scale(void)
{
    const int16_t raw[3] = { 328, 328, -328 };
    float b[3];
    imu_gyro_body_dps(raw, 2u, b);  /* 32.8 LSB per deg/s */
    CHECK_NEAR(b[0], 10.0, TOL_DPS);
    CHECK_NEAR(b[1], -10.0, TOL_DPS);
    CHECK_NEAR(b[2], 10.0, TOL_DPS);
    const int16_t r2[3] = { 131, 0, 0 };
    imu_gyro_body_dps(r2, 0u, b);
    CHECK_NEAR(b[0], 1.0, TOL_DPS);
}

static void test_units_mag_applies_asa_and_maps_ak8963_axes(void)
{
    /* AK8963 x = MPU y, AK8963 y = MPU x, AK8963 z = -MPU z (HARDWARE.md 3.4); body = (x,-y,-z)
     * of the MPU frame, so body = (ak_y, -ak_x, ak_z). */
    const uint8_t asa[3] = { 128u, 128u, 128u };  /* adjustment (128 + 128) / 256 = 1 */
    const int16_t raw[3] = { 1000, 2000, 3000 };
    float b[3];
    imu_mag_body_ut(raw, asa, b);
    const double lsb = 4912.0 / 32760.0;
    CHECK_NEAR(b[0], 2000 * lsb, TOL_UT);
    CHECK_NEAR(b[1], -1000 * lsb, TOL_UT);
    CHECK_NEAR(b[2], 3000 * lsb, TOL_UT);
    const uint8_t asa2[3] = { 255u, 0u, 176u };
    imu_mag_body_ut(raw, asa2, b);
    CHECK_NEAR(b[0], 2000 * lsb * (0 + 128) / 256.0, TOL_UT);
    CHECK_NEAR(b[1], -1000 * lsb * (255 + 128) / 256.0, TOL_UT);
    CHECK_NEAR(b[2], 3000 * lsb * (176 + 128) / 256.0, TOL_UT);
}

static void test_units_mag_and_accel_agree_on_one_physical_direction(void)
{
    /* A vector along the chip's +X: the accelerometer sees it on its X, the AK8963 on its Y.
     * Both must land on body +x. */
    const int16_t acc[3] = { 8192, 0, 0 };
    const int16_t mag[3] = { 0, 1000, 0 };
    const uint8_t asa[3] = { 128u, 128u, 128u };
    float a[3];
    float m[3];
    imu_accel_body_mps2(acc, 1u, a);
    imu_mag_body_ut(mag, asa, m);
    CHECK(a[0] > 9.0f && m[0] > 100.0f);
    CHECK_NEAR(a[1], 0.0, TOL_MPS2);
    CHECK_NEAR(m[1], 0.0, TOL_UT);
    /* the chip's +Z (up when flat): accel Z, AK8963 -Z; both body -z */
    const int16_t acc_z[3] = { 0, 0, 8192 };
    const int16_t mag_z[3] = { 0, 0, -1000 };
    imu_accel_body_mps2(acc_z, 1u, a);
    imu_mag_body_ut(mag_z, asa, m);
    CHECK(a[2] < -9.0f && m[2] < -100.0f);
}

static void test_units_temperature(void)
{
    CHECK_NEAR(imu_temp_c(0), 21.0, 1e-4);
    CHECK_NEAR(imu_temp_c(3339), 21.0 + 3339 / 333.87, 1e-3);
}

/* specific force for a given roll/pitch (body frame, z down): f = -R^T g */
static void force_for(double roll, double pitch, float f[3])
{
    const double r = roll * M_PI / 180.0;
    const double p = pitch * M_PI / 180.0;
    const double g = 9.80665;
    f[0] = (float)(g * sin(p));
    f[1] = (float)(-g * cos(p) * sin(r));
    f[2] = (float)(-g * cos(p) * cos(r));
}

static void test_angles_accel_matches_analytic_roll_pitch(void)
{
    const double cases[][2] = { { 0, 0 }, { 30, 0 }, { 0, 30 }, { -35, 20 }, { 170, -60 },
                                { -120, 45 }, { 10, 89 } };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        float f[3];
        float roll;
        float pitch;
        force_for(cases[i][0], cases[i][1], f);
        angles_accel_roll_pitch(f, &roll, &pitch);
        CHECK_NEAR(roll, cases[i][0], 0.01);
        CHECK_NEAR(pitch, cases[i][1], 0.01);
    }
}

static void test_angles_accel_zero_vector_gives_level_not_nan(void)
{
    const float z[3] = { 0.0f, 0.0f, 0.0f };
    float roll;
    float pitch;
    angles_accel_roll_pitch(z, &roll, &pitch);
    CHECK(roll == roll && pitch == pitch);
    CHECK_NEAR(pitch, 0.0, TOL_DEG);
}

/* body-frame field for heading psi, pitch theta, roll phi (NED field: h north, v down) */
static void field_for(double yaw, double pitch, double roll, float m[3])
{
    const double h = 20.0;
    const double v = 40.0;
    const double y = yaw * M_PI / 180.0, p = pitch * M_PI / 180.0, r = roll * M_PI / 180.0;
    /* R = Rz(y) Ry(p) Rx(r) maps body to NED; body = R^T * ned */
    const double n[3] = { h, 0.0, v };
    const double cy = cos(y), sy = sin(y), cp = cos(p), sp = sin(p), cr = cos(r), sr = sin(r);
    const double R[3][3] = {
        { cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr },
        { sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr },
        { -sp, cp * sr, cp * cr },
    };
    for (int i = 0; i < 3; i++) {
        m[i] = (float)(R[0][i] * n[0] + R[1][i] * n[1] + R[2][i] * n[2]);
    }
}

static void test_angles_heading_tilted_matches_truth(void)
{
    const double cases[][3] = { { 0, 0, 0 }, { 90, 0, 0 }, { 225, 0, 0 }, { 30, 30, 0 },
                                { 300, 0, -35 }, { 135, -25, 30 }, { 10, 35, 35 } };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        float m[3];
        field_for(cases[i][0], cases[i][1], cases[i][2], m);
        const float hd = angles_mag_heading(m, (float)cases[i][2], (float)cases[i][1]);
        CHECK_NEAR(hd, cases[i][0], 0.01);
    }
}

static void test_angles_wrap360_half_open(void)
{
    CHECK_NEAR(angles_wrap360(360.0f), 0.0, 0.0);
    CHECK_NEAR(angles_wrap360(-0.5f), 359.5, 1e-4);
    CHECK_NEAR(angles_wrap360(725.0f), 5.0, 1e-3);
    CHECK(angles_wrap360(-1e-9f) < 360.0f);
    CHECK_NEAR(angles_wrap360(NAN), 0.0, 0.0);
}

int main(void)
{
    RUN(test_units_accel_flat_board_reads_minus_g_on_body_z);
    RUN(test_units_accel_scale_follows_full_scale_code);
    RUN(test_units_gyro_maps_axes_and_scale);
    RUN(test_units_mag_applies_asa_and_maps_ak8963_axes);
    RUN(test_units_mag_and_accel_agree_on_one_physical_direction);
    RUN(test_units_temperature);
    RUN(test_angles_accel_matches_analytic_roll_pitch);
    RUN(test_angles_accel_zero_vector_gives_level_not_nan);
    RUN(test_angles_heading_tilted_matches_truth);
    RUN(test_angles_wrap360_half_open);
    return unit_summary();
}
