/**
 * @file calib.c
 * @brief Calibration model.
 */
#include <string.h>
#include "calib.h"
#include "mag_fit.h"
#include "pgm.h"
#include "status.h"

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
 * below 0.5 (the runs between two diagonal entries). Every limit is a float whose low 16 bits
 * are zero: the table holds the upper half of its bits (F_*), and the test compares the bits as
 * integers (key() below), exactly as the float comparisons lo <= v <= hi do. */
#define F_0     0x0000u   /* 0 */
#define F_HALF  0x3F00u   /* 0.5 */
#define F_2     0x4000u   /* 2 */
#define F_5     0x40A0u   /* 5 */
#define F_50    0x4248u   /* 50 */
#define F_180   0x4334u   /* 180 */
#define F_200   0x4348u   /* 200 */
#define F_1000  0x447Au   /* 1000 */
#define F_NEG   0x8000u   /* the sign bit */
#define RANGE_MATRIX { 1u, F_HALF, F_2 }, { 3u, F_NEG | F_HALF, F_HALF }, { 1u, F_HALF, F_2 }, \
                     { 3u, F_NEG | F_HALF, F_HALF }, { 1u, F_HALF, F_2 }
static const struct {
    uint8_t count;
    uint16_t lo;  /* the float's bits >> 16 */
    uint16_t hi;
} RANGES[] PROGMEM = {
    { 3u, F_NEG | F_5, F_5 },       /* accel offset, m/s^2 */
    RANGE_MATRIX,                   /* accel matrix */
    { 3u, F_NEG | F_50, F_50 },     /* gyro bias, deg/s */
    { 3u, F_NEG | F_1000, F_1000 }, /* hard iron, uT */
    RANGE_MATRIX,                   /* soft iron */
    { 1u, F_NEG | F_0, F_200 },     /* field strength, uT (from -0) */
    { 1u, F_NEG | F_180, F_180 },   /* declination, deg */
};

/* The bits of a float as an unsigned integer that orders as the float does: the sign bit flipped
 * for a positive float, every bit for a negative one (-0 lies just below +0: the range of the
 * field strength starts at -0). A NaN lies beyond the infinities: outside every finite range,
 * as the float comparisons have it. */
static NOINLINE uint32_t key(uint32_t bits)
{
    return ((bits & 0x80000000uL) != 0u) ? ~bits : (bits ^ 0x80000000uL);
}

bool calib_is_plausible(const calib_t *c)
{
    /* the floats lead calib_t in record order (checked at compile time in cal_store.c) */
    const float *v = c->accel_offset_mps2;
    for (uint8_t r = 0u; r < (uint8_t)(sizeof RANGES / sizeof RANGES[0]); r++) {
        const uint32_t lo = key((uint32_t)PGM_READ_U16(&RANGES[r].lo) << 16);
        const uint32_t hi = key((uint32_t)PGM_READ_U16(&RANGES[r].hi) << 16);
        for (uint8_t i = PGM_READ_U8(&RANGES[r].count); i != 0u; i--, v++) {
            uint32_t bits;
            memcpy(&bits, v, sizeof bits);
            const uint32_t k = key(bits);
            if (k < lo || k > hi) {
                return false;  /* NaN fails here too */
            }
        }
    }
    return (c->flags & 0xF8u) == 0u;
}
