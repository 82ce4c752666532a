/**
 * @file calib.c
 * @brief Calibration model.
 */
#include <string.h>
#include "calib.h"
#include "mag_fit.h"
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
    float d[3];  /* all of in is read before out is written: out may be in */
    for (uint8_t i = 0u; i < 3u; i++) {
        d[i] = in[i] - offset[i];
    }
    /* row i of M times d, summed in the order m0 d0 + m1 d1 + m2 d2 (the fit's dot product:
     * one copy of that loop in the firmware) */
    for (uint8_t i = 0u; i < 3u; i++) {
        out[i] = mag_fit_dot(m[i], d, 3u, 1u, 1u);
    }
}

void calib_apply_accel(const calib_t *c, float v[3])
{
    calib_apply(c->accel_offset_mps2, c->accel_m, v, v);  /* in place: see calib_apply */
}

void calib_apply_gyro(const calib_t *c, float v[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        v[i] -= c->gyro_bias_dps[i];
    }
}

void calib_apply_mag(const calib_t *c, float v[3])
{
    calib_apply(c->mag_offset_ut, c->mag_m, v, v);
}

/* Plausible range of each stored float, in record order (cal_store.c): a value outside is no
 * calibration a real sensor can need. A matrix row by row: diagonal 0.5..2, off-diagonal
 * below 0.5 (the runs between two diagonal entries). */
#define RANGE_MATRIX { 1u, 5, 20 }, { 3u, -5, 5 }, { 1u, 5, 20 }, { 3u, -5, 5 }, { 1u, 5, 20 }
static const struct {
    uint8_t count;
    int16_t lo;   /* in units of 1/10 */
    int16_t hi;
} RANGES[] PROGMEM = {
    { 3u, -50, 50 },          /* accel offset, m/s^2 */
    RANGE_MATRIX,             /* accel matrix */
    { 3u, -500, 500 },        /* gyro bias, deg/s */
    { 3u, -10000, 10000 },    /* hard iron, uT */
    RANGE_MATRIX,             /* soft iron */
    { 1u, 0, 2000 },          /* field strength, uT */
    { 1u, -1800, 1800 },      /* declination, deg */
};

bool calib_is_plausible(const calib_t *c)
{
    /* the floats lead calib_t in record order (checked at compile time in cal_store.c) */
    const float *v = c->accel_offset_mps2;
    for (uint8_t r = 0u; r < (uint8_t)(sizeof RANGES / sizeof RANGES[0]); r++) {
        const float lo = (float)(int16_t)PGM_READ_U16(&RANGES[r].lo) * 0.1f;
        const float hi = (float)(int16_t)PGM_READ_U16(&RANGES[r].hi) * 0.1f;
        for (uint8_t i = PGM_READ_U8(&RANGES[r].count); i != 0u; i--, v++) {
            if (!(*v >= lo && *v <= hi)) {
                return false;  /* NaN fails here too */
            }
        }
    }
    return (c->flags & 0xF8u) == 0u;
}
