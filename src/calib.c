/**
 * @file calib.c
 * @brief Calibration model.
 */
#include <string.h>
#include "calib.h"
#include "pgm.h"

void calib_identity(calib_t *c)
{
    memset(c, 0, sizeof *c);  /* 0.0f is all-zero bits in IEEE-754 */
    for (uint8_t i = 0u; i < 3u; i++) {
        c->accel_m[i][i] = 1.0f;
        c->mag_m[i][i] = 1.0f;
    }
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

/* Plausible range of each stored float, in record order (cal_store.c): a value outside is no
 * calibration a real sensor can need. */
static const struct {
    uint8_t count;
    int16_t lo;   /* in units of 1/10 */
    int16_t hi;
} RANGES[] PROGMEM = {
    { 3u, -50, 50 },          /* accel offset, m/s^2 */
    { 9u, 0, 0 },             /* accel matrix: diagonal 0.5..2, off-diagonal below 0.5 */
    { 3u, -500, 500 },        /* gyro bias, deg/s */
    { 3u, -10000, 10000 },    /* hard iron, uT */
    { 9u, 0, 0 },             /* soft iron, like the accel matrix */
    { 1u, 0, 2000 },          /* field strength, uT */
    { 1u, -1800, 1800 },      /* declination, deg */
};

bool calib_is_plausible(const calib_t *c)
{
    /* the floats lead calib_t in record order (checked at compile time in cal_store.c) */
    const float *v = c->accel_offset_mps2;
    for (uint8_t r = 0u; r < (uint8_t)(sizeof RANGES / sizeof RANGES[0]); r++) {
        const uint8_t count = PGM_READ_U8(&RANGES[r].count);
        for (uint8_t i = 0u; i < count; i++, v++) {
            float lo = (float)(int16_t)PGM_READ_U16(&RANGES[r].lo) * 0.1f;
            float hi = (float)(int16_t)PGM_READ_U16(&RANGES[r].hi) * 0.1f;
            if (count == 9u) {
                const bool diag = (i % 4u) == 0u;
                lo = diag ? 0.5f : -0.5f;
                hi = diag ? 2.0f : 0.5f;
            }
            if (!(*v >= lo && *v <= hi)) {
                return false;  /* NaN fails here too */
            }
        }
    }
    return (c->flags & 0xF8u) == 0u;
}
