/**
 * @file calib.c
 * @brief Calibration model.
 */
#include "calib.h"

static void identity3(float m[3][3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            m[i][j] = (i == j) ? 1.0f : 0.0f;
        }
    }
}

void calib_identity(calib_t *c)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        c->accel_offset_mps2[i] = 0.0f;
        c->gyro_bias_dps[i] = 0.0f;
        c->mag_offset_ut[i] = 0.0f;
    }
    identity3(c->accel_m);
    identity3(c->mag_m);
    c->mag_field_ut = 0.0f;
    c->decl_deg = 0.0f;
    c->flags = 0u;
}

void calib_apply(const float offset[3], const float m[3][3], const float in[3], float out[3])
{
    const float d[3] = { in[0] - offset[0], in[1] - offset[1], in[2] - offset[2] };
    for (uint8_t i = 0u; i < 3u; i++) {
        out[i] = m[i][0] * d[0] + m[i][1] * d[1] + m[i][2] * d[2];
    }
}

void calib_apply_accel(const calib_t *c, float v[3])
{
    const float in[3] = { v[0], v[1], v[2] };
    calib_apply(c->accel_offset_mps2, c->accel_m, in, v);
}

void calib_apply_gyro(const calib_t *c, float v[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        v[i] -= c->gyro_bias_dps[i];
    }
}

void calib_apply_mag(const calib_t *c, float v[3])
{
    const float in[3] = { v[0], v[1], v[2] };
    calib_apply(c->mag_offset_ut, c->mag_m, in, v);
}

static bool within(float v, float lo, float hi)
{
    return v >= lo && v <= hi;  /* false for NaN */
}

static bool matrix_ok(const float m[3][3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            if (!(i == j ? within(m[i][j], 0.5f, 2.0f) : within(m[i][j], -0.5f, 0.5f))) {
                return false;
            }
        }
    }
    return true;
}

bool calib_is_plausible(const calib_t *c)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        if (!within(c->accel_offset_mps2[i], -5.0f, 5.0f) ||
            !within(c->gyro_bias_dps[i], -50.0f, 50.0f) ||
            !within(c->mag_offset_ut[i], -1000.0f, 1000.0f)) {
            return false;
        }
    }
    return matrix_ok(c->accel_m) && matrix_ok(c->mag_m) && within(c->mag_field_ut, 0.0f, 200.0f) &&
           within(c->decl_deg, -180.0f, 180.0f) && (c->flags & 0xF8u) == 0u;
}
