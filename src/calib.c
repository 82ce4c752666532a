/**
 * @file calib.c
 * @brief Calibration model.
 */
#include <stddef.h>
#include <string.h>
#include "calib.h"
#include "fvm.h"
#include "mag_fit.h"
#include "pgm.h"
#include "status.h"

NOINLINE void calib_identity(calib_t *c)
{
    memset(c, 0, sizeof *c);  /* 0.0f is all-zero bits in IEEE-754 */
    mag_fit_identity(c->accel_m);   /* the fit's one copy of the identity */
    mag_fit_identity(c->mag_m);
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
/* the distinct ranges: lo, hi (the float's bits >> 16) */
enum { L_ACC, L_DIAG, L_OFF, L_GYRO, L_IRON, L_FIELD, L_DECL };
static const uint16_t LIMITS[][2] PROGMEM = {
    { F_NEG | F_5, F_5 },       /* accel offset, m/s^2 */
    { F_HALF, F_2 },            /* matrix diagonal */
    { F_NEG | F_HALF, F_HALF }, /* matrix off-diagonal */
    { F_NEG | F_50, F_50 },     /* gyro bias, deg/s */
    { F_NEG | F_1000, F_1000 }, /* hard iron, uT */
    { F_NEG | F_0, F_200 },     /* field strength, uT (from -0) */
    { F_NEG | F_180, F_180 },   /* declination, deg */
};
/* the runs of floats in record order: count << 4 | range */
#define RUN(n, l) ((uint8_t)(((n) << 4) | (l)))
#define RUNS_MATRIX RUN(1u, L_DIAG), RUN(3u, L_OFF), RUN(1u, L_DIAG), RUN(3u, L_OFF), \
                    RUN(1u, L_DIAG)
static const uint8_t RUNS[] PROGMEM = {
    RUN(3u, L_ACC), RUNS_MATRIX, RUN(3u, L_GYRO), RUN(3u, L_IRON), RUNS_MATRIX,
    RUN(1u, L_FIELD), RUN(1u, L_DECL)
};

/* The bits of a float as an unsigned integer that orders as the float does: the sign bit flipped
 * for a positive float, every bit for a negative one (-0 lies just below +0: the range of the
 * field strength starts at -0). A NaN lies beyond the infinities: outside every finite range,
 * as the float comparisons have it. */
static NOINLINE uint32_t key(uint32_t bits)
{
    return ((bits & 0x80000000uL) != 0u) ? ~bits : (bits ^ 0x80000000uL);
}

/* The soft iron must keep the field's dimensions and handedness: det M > 0 (a singular or
 * mirroring matrix fits the entries' ranges; with them, det > 0 also makes a symmetric M
 * positive definite: a diagonal >= 0.5 and off-diagonals <= 0.5 leave every 2 x 2 principal
 * minor >= 0). On the float stack machine (bank a the matrix): det expanded along row 0, as
 * the flag m00 A + m02 C > m01 B of its three cofactor terms (false for a NaN). */
enum { D00 = 0, D01, D02, D10, D11, D12, D20, D21, D22 };
#define MINOR(a, b, c, d) a, b, FVM_MUL, c, d, FVM_MUL, FVM_SUB, FVM_MUL
static const uint8_t P_DET_POSITIVE[] PROGMEM = {
    D00, MINOR(D11, D22, D12, D21), D02, MINOR(D10, D21, D11, D20), FVM_ADD,
    D01, MINOR(D10, D22, D12, D20), FVM_GT, FVM_END
};
/* calib_is_plausible() finds the soft iron 11 floats before the end of the floats */
typedef char calib_mag_m_place[(offsetof(calib_t, mag_m) == 18u * sizeof(float) &&
                                offsetof(calib_t, flags) == 29u * sizeof(float)) ? 1 : -1];

bool calib_is_plausible(const calib_t *c)
{
    /* the floats lead calib_t in record order (checked at compile time in cal_store.c) */
    const float *v = c->accel_offset_mps2;
    for (uint8_t r = 0u; r < (uint8_t)sizeof RUNS; r++) {
        const uint8_t run = PGM_READ_U8(&RUNS[r]);
        const uint16_t *lim = LIMITS[run & 15u];
        const uint32_t lo = key((uint32_t)PGM_READ_U16(&lim[0]) << 16);
        const uint32_t hi = key((uint32_t)PGM_READ_U16(&lim[1]) << 16);
        for (uint8_t i = (uint8_t)(run >> 4); i != 0u; i--, v++) {
            uint32_t bits;
            memcpy(&bits, v, sizeof bits);
            const uint32_t k = key(bits);
            if (k < lo || k > hi) {
                return false;  /* NaN fails here too */
            }
        }
    }
    if ((c->flags & 0xF8u) != 0u) {
        return false;
    }
    /* v is past the floats now: the soft iron is 11 floats back (mag_m, field, decl) */
    float *m = (float *)(uintptr_t)(v - 11);
    return (fvm_run(P_DET_POSITIVE, m, m) & 1u) != 0u;
}
