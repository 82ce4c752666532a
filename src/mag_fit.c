/**
 * @file mag_fit.c
 * @brief Ellipsoid fit of magnetometer samples from exact running sums (PAPER.txt 2.2.3).
 *
 * Accumulation. With d = m - ref, |d| <= 2047 per axis, every monomial of degree <= 4 is below
 * 2047^4 < 2^44 in magnitude, and n <= 2^19 - 1 samples keep each sum below 2^63: exact int64.
 * Each sum is a product of two factors of f = (x, y, z, xx, xy, xz, yy, yz, zz, 1) (the squares
 * 16x16->32, below 2^22): one table-driven loop of 32x32->64 multiply-accumulates (libgcc's
 * __mulsidi3 on the AVR), never the general 64x64 multiply.
 *
 * Solve, as a state machine of bounded steps:
 *  1. shift the sums exactly (uint64 modular arithmetic, bytewise) to the integer min/max
 *     midpoint, which becomes the new ref: per axis, four Pascal passes S_e -= k S_(e-1) over the
 *     monomials in descending degree order;
 *  2. normalise: moments = sum / (n s^deg) with s = the largest half-range, so the data lie in
 *     [-1, 1] about an origin well inside the ellipsoid and the normal matrix is well scaled:
 *     each of the 34 sums is converted once, into the solver's work arrays, at a place chosen
 *     (table POS) so that the solver may overlay the sums (mag_fit_area_t): no float lands on a
 *     sum not yet read, nor in the Cholesky factor before the moment there is used;
 *  3. least squares of q(x) = x^T A x + 2 b^T x = 1 over the 9 monomials x^2 ... z: Cholesky of
 *     the 10 x 10 moment matrix of (x^2 ... z, 1), with a relative pivot test on the first 9
 *     columns. Its last row is the forward substitution L^-1 v and its last pivot the minimum
 *     mean squared algebraic residual 1 - v^T M^-1 v; back substitution gives p in place;
 *  4. no eigen-decomposition: A > 0 by its leading minors, c = -A^-1 b from the adjugate,
 *     gamma = 1 + c^T A c, A' = A / gamma, R' = det(A')^(-1/6), and W' = R' A'^(1/2) (det 1) by
 *     Denman-Beavers iterations on R'^2 A' (each an adjugate and an average);
 *  5. direction spread: the smallest eigenvalue of the calibrated covariance by Newton on its
 *     characteristic polynomial (again adjugates), then the gates.
 * The frame change y = T m of the config (body axes, uT) comes between 4's centre and its
 * square root: centre_y = T centre, A_y = T^-T A T^-1 (adjugate of T, two products).
 * One adjugate routine serves these, the host's mag_fit_transform() (a polar decomposition)
 * and its matrix inverse. Only + - * / and sqrt are used, which are exact-rounded
 * alike in avr-libc and on the host: both builds give the same bits. Most of it runs on the
 * float stack machine of fvm.h (below the solve's helpers), which evaluates the same operations
 * in the same order (its comparisons, |x| and min are exact too).
 *
 * Residual: q(x) - 1 = gamma (rho^2 - 1) with rho = |A'^(1/2)(x - c)|, so from the moments
 * mean (rho^2 - 1)^2 = e2 / gamma^2 exactly, e2 the last pivot; the reported figure is half its
 * square root, which equals RMS(rho - 1) to first order.
 */
#include "mag_fit.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fvm.h"
#include "pgm.h"
#include "status.h"

/* Size matters more than speed here: keep the shared helpers out of line. KEEP_PTR also stops
 * gcc -flto from cloning a function for the firmware's one solver (a ".constprop" clone turns
 * every field access into a 4-byte absolute lds/sts instead of a 2-byte ldd/std); where the
 * fields lie beyond that reach anyway (load_step(): h.nm through an OPAQUE pointer instead),
 * plain NOINLINE is smaller. */
#if defined(__GNUC__)
#define NOINLINE __attribute__((noinline))
#else
#define NOINLINE
#endif

#if defined(__GNUC__)
#define ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define ALWAYS_INLINE inline
#endif
#if defined(__GNUC__) && !defined(__clang__)
#define KEEP_PTR __attribute__((noinline, noclone))
#else
#define KEEP_PTR
#endif

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "mul_sub() works on the little-endian bytes of the int64 sums"
#endif

/* The accumulator's SRAM budget (C99 has no static assert: a negative array size fails). */
typedef char mag_fit_size_check[(sizeof(mag_fit_t) <= 340u) ? 1 : -1];
/* The solve's e part must end before l[45]: the solution l[45..53] and residual l[54] stay. */
typedef char mag_fit_e_check[(offsetof(mag_fit_solver_t, u.e.a[2][2]) <
                              offsetof(mag_fit_solver_t, u.l[45])) ? 1 : -1];
/* The work arrays as the tables place the moments (float W_L + t is l[t], W_S s, mom first),
 * ending where the sums end in mag_fit_area_t, the solver there starting at the sums: the
 * floats written from the begin on (res, cfg, ...) lie past the sums, the others in them. */
#define W_S 12u
#define W_L 13u
typedef char mag_fit_work_check[(offsetof(mag_fit_solver_t, s) == W_S * sizeof(float) &&
                                 offsetof(mag_fit_solver_t, u.l) == W_L * sizeof(float) &&
                                 offsetof(mag_fit_solver_t, res) ==
                                     MAG_FIT_WORK * sizeof(float) &&
                                 sizeof(((mag_fit_t *)0)->s) == MAG_FIT_WORK * sizeof(float) &&
                                 offsetof(mag_fit_area_t, solve.sv) ==
                                     offsetof(mag_fit_t, s)) ? 1 : -1];

/* Solve phases, in order. */
enum {
    PH_SHIFT = 0, /* h.sh: axis, pass, monomial */
    PH_LOAD,      /* idx: LOAD_OPS sums per step */
    PH_CHOL,      /* idx: column 0..9 of the moment matrix */
    PH_BACK,      /* idx: 0..8, row 8 - idx */
    PH_CENTRE,
    PH_FRAME,     /* idx: 3 steps */
    PH_SCALE,
    PH_SQRT,      /* idx: 2 steps per Denman-Beavers iteration, and 1 */
    PH_COV,
    PH_COV_MUL,
    PH_LMIN,      /* idx: Newton iteration */
    PH_GATES,
    PH_DONE
};

/* Relative Cholesky pivot (pivot / original diagonal) below which the fit is ill-conditioned:
 * float rounding (2^-24) is amplified by at most about its inverse, 1e3. Measured: the real
 * recordings of the tests have >= 0.24, a flat turn in a tilted plane 3e-6. */
#define CHOL_MIN_PIVOT 1e-3f
/* Denman-Beavers iterations of the square root of a det-1 matrix (Newton on each eigenvalue):
 * 6 reach the float rounding for eigenvalues within [1/30, 30], i.e. ellipsoid axis ratios up
 * to about 12 (1.0 for a sphere, 2.2 in the real recordings; 100 in A's eigenvalues leaves
 * 5e-6). The polar iterations of mag_fit_transform() likewise for singular values within
 * [1/5, 5] of W T^-1 |det T|^(1/3) (about 1 +- 0.3 on the board). */
#define SQRT_ITER 6u
/* Newton iterations for the smallest eigenvalue of the calibrated covariance: monotone from 0,
 * linear at worst (2/3 per iteration for three equal eigenvalues, 1.5e-3 left after 16). */
#define LMIN_ITER 16u
/* Shift multiply-subtracts per solve step (about 1,100 AVR cycles each with the bookkeeping). */
#define SHIFT_OPS 10u
/* Sums converted to moments per solve step. */
#define LOAD_OPS 12u
/* The packed 10 x 10 Cholesky factor: row i starts at TRI(i); row 9 is w = L^-1 v, then p. */
#define TRI(i) ((uint8_t)((uint8_t)((i) * ((i) + 1u)) >> 1)) /* i (i + 1) <= 90: 8 bits */
#define L_P 45u
#define L_E2 54u

/* The 10 x 10 moment matrix of the regressors (x^2 y^2 z^2 xy xz yz x y z 1), packed lower
 * triangle: where each product's moment lies in the work arrays (POS of its sum), mom[9] for the
 * constant. The unknowns of the plain monomials are a b c 2d 2e 2f 2g 2h 2i: scaling the
 * columns changes neither the solution nor the pivot ratios. */
#define MOM_ONE 9u /* mom[9], set to 1 when the conversion ends */
static const uint8_t MOMENT[55] PROGMEM = {
    38u, 44u, 59u, 53u, 63u, 66u, 41u, 50u, 54u, 44u, 42u, 52u, 56u,
    47u, 53u, 47u, 60u, 64u, 52u, 54u, 63u, 18u, 32u, 39u, 27u, 33u,
    40u, 3u, 27u, 30u, 48u, 32u, 40u, 46u, 4u, 6u, 33u, 46u, 37u,
    40u, 39u, 48u, 5u, 7u, 8u, 3u, 6u, 8u, 4u, 5u, 7u, 0u,
    1u, 2u, MOM_ONE
};

/* Where the moment of each sum (slot order) lies in the work arrays, a float index from mom[0]
 * (W_L + t: l[t]). x y z and the squares at mom[0..8], there until the covariance; the degree-3
 * and -4 moments in the Cholesky factor, each at an entry computed after the moment's last use
 * (column by column, row by row within one). Converted from slot 33 down to 9, then 0 up to 8:
 * the float of slot k lands at index >= 2 k for k >= 9 (sums 33 .. k are read then), at k for
 * k <= 8 (sums 0 .. k), so no unread sum is overwritten where the solver overlays the sums
 * (float index 2 k and 2 k + 1 hold sum k then). test_mag_fit's area test compares the bits of
 * such solves with those of a solver apart. */
static const uint8_t POS[MAG_FIT_NSUM] PROGMEM = {
    0u, 1u, 2u, 3u, 4u, 5u, 6u, 7u, 8u, 18u, 27u, 33u,
    32u, 40u, 39u, 30u, 46u, 48u, 37u, 38u, 41u, 42u, 44u, 47u,
    53u, 50u, 52u, 54u, 56u, 59u, 60u, 63u, 64u, 66u
};
#define POS_HIGH 25u /* conversions of slots 33 .. 9 first */

/* Each sum in slot order as a product f[hi] f[lo] of f = (x, y, z, xx, xy, xz, yy, yz, zz, 1),
 * packed hi << 4 | lo. */
static const uint8_t PAIRS[MAG_FIT_NSUM] PROGMEM = {
    0x09u, 0x19u, 0x29u,                                            /* x y z */
    0x39u, 0x49u, 0x59u, 0x69u, 0x79u, 0x89u,                       /* xx .. zz */
    0x30u, 0x31u, 0x32u, 0x60u, 0x42u, 0x80u, 0x61u, 0x62u, 0x81u, 0x82u, /* xxx .. zzz */
    0x33u, 0x34u, 0x35u, 0x36u, 0x37u, 0x38u, 0x46u, 0x47u, 0x48u, 0x58u, /* xxxx .. xzzz */
    0x66u, 0x67u, 0x68u, 0x78u, 0x88u                               /* yyyy .. zzzz */
};

/* The shift: for each axis and slot (x y z | xx xy xz yy yz zz | xxx xxy ...: by degree, then
 * a descending, then b descending), the slot of the monomial with one power of that axis fewer
 * (63 for the constant: the count n) | (that power - 1) << 6; 0xFF where the power is 0. */
#define LOW_NONE 0xFFu
#define LOW_COUNT 63u
static const uint8_t LOWER[3][MAG_FIT_NSUM] PROGMEM = {
    { 0x3Fu, 0xFFu, 0xFFu, 0x40u, 0x01u, 0x02u, 0xFFu, 0xFFu, 0xFFu, 0x83u, 0x44u, 0x45u,
      0x06u, 0x07u, 0x08u, 0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xC9u, 0x8Au, 0x8Bu, 0x4Cu, 0x4Du,
      0x4Eu, 0x0Fu, 0x10u, 0x11u, 0x12u, 0xFFu, 0xFFu, 0xFFu, 0xFFu, 0xFFu },
    { 0xFFu, 0x3Fu, 0xFFu, 0xFFu, 0x00u, 0xFFu, 0x41u, 0x02u, 0xFFu, 0xFFu, 0x03u, 0xFFu,
      0x44u, 0x05u, 0xFFu, 0x86u, 0x47u, 0x08u, 0xFFu, 0xFFu, 0x09u, 0xFFu, 0x4Au, 0x0Bu,
      0xFFu, 0x8Cu, 0x4Du, 0x0Eu, 0xFFu, 0xCFu, 0x90u, 0x51u, 0x12u, 0xFFu },
    { 0xFFu, 0xFFu, 0x3Fu, 0xFFu, 0xFFu, 0x00u, 0xFFu, 0x01u, 0x42u, 0xFFu, 0xFFu, 0x03u,
      0xFFu, 0x04u, 0x45u, 0xFFu, 0x06u, 0x47u, 0x88u, 0xFFu, 0xFFu, 0x09u, 0xFFu, 0x0Au,
      0x4Bu, 0xFFu, 0x0Cu, 0x4Du, 0x8Eu, 0xFFu, 0x0Fu, 0x50u, 0x91u, 0xD2u }
};

#define CFG_MIN_COVERAGE_PCT 60u
static const mag_fit_config_t CFG_DEFAULT PROGMEM = {
    MAG_FIT_MIN_SAMPLES, CFG_MIN_COVERAGE_PCT, 40u, true, 10.0f, 1.0f, 15.0f, 100.0f, NULL
};

/* d -= x k (mod 2^64) on little-endian bytes: 8 byte steps, no 64 x 64 multiply. */
static void mul_sub(uint8_t *d, const uint8_t *x, int16_t k)
{
    const bool add = k < 0;
    const uint16_t kk = (uint16_t)(add ? -k : k);
    uint32_t pc = 0u;              /* product and its carry */
    uint16_t c = add ? 0u : 1u;    /* d - P = d + ~P + 1 */
    for (uint8_t i = 0u; i < 8u; i++) {
        pc += (uint32_t)x[i] * kk;
        const uint8_t pb = add ? (uint8_t)pc : (uint8_t)~(uint8_t)pc;
        pc >>= 8;
        c = (uint16_t)(c + d[i] + pb);
        d[i] = (uint8_t)c;
        c >>= 8;
    }
}

/* sum_k a[k sa] b[k sb], k < n: public, shared with cal_proc.c and calib.c (mag_fit.h). Out
 * of line: with fewer callers gcc -flto inlines it into mat3_mul(), mag_fit_adj3() and
 * calib_apply() (+200 bytes). */
NOINLINE float mag_fit_dot(const float *a, const float *b, uint8_t n, uint8_t sa, uint8_t sb)
{
    float acc = 0.0f;
    for (; n != 0u; n--) {
        acc += *a * *b;
        a += sa;
        b += sb;
    }
    return acc;
}

/* v[k] *= c, k < n: public, shared with cal_proc.c */
NOINLINE void mag_fit_scale(float *v, uint8_t n, float c)
{
    for (; n != 0u; n--) {
        *v++ *= c;
    }
}

/* out = op(a) op(b), 3 x 3; tr bit 0 transposes a, bit 1 b. out must not alias a or b. */
static void mat3_mul(const float a[3][3], const float b[3][3], float out[3][3], uint8_t tr)
{
    const uint8_t ai = (tr & 1u) ? 1u : 3u; /* step to the next row of op(a) */
    const uint8_t bj = (tr & 2u) ? 3u : 1u; /* step to the next column of op(b) */
    float *o = &out[0][0];
    const float *ar = &a[0][0];
    for (uint8_t i = 0u; i < 3u; i++) {
        const float *bc = &b[0][0];
        for (uint8_t j = 0u; j < 3u; j++) {
            *o++ = mag_fit_dot(ar, bc, 3u, (uint8_t)(4u - ai), (uint8_t)(4u - bj));
            bc += bj;
        }
        ar += ai;
    }
}

/* v = I: public, shared with calib.c (mag_fit.h) */
NOINLINE void mag_fit_identity(float v[3][3])
{
    memset(v, 0, 9u * sizeof(float));
    for (uint8_t i = 0u; i < 3u; i++) {
        v[i][i] = 1.0f;
    }
}

/* out = adj(m), so m^-1 = adj / det: column i is the cross product of rows i+1 and i+2 (a
 * symmetric m gives a bitwise symmetric adj). out must not alias m. @return det m. Public:
 * cal_proc.c inverts the accelerometer matrix with it too. The 27 products and differences run
 * on the float stack machine (m bank a, out bank b): 72 bytes of program instead of the loops'
 * indexing and calls. */
#define ADJ_M(r, c) ((uint8_t)(3u * ((r) % 3u) + ((c) % 3u)))
#define ADJ_O(r, c) ((uint8_t)(FVM_SPLIT + 3u * (r) + (c)))
#define ADJ(i, j)                                                                          \
    ADJ_M((i) + 1u, (j) + 1u), ADJ_M((i) + 2u, (j) + 2u), FVM_MUL, ADJ_M((i) + 1u, (j) + 2u), \
    ADJ_M((i) + 2u, (j) + 1u), FVM_MUL, FVM_SUB, FVM_ST(ADJ_O(j, i))
#define ADJ_COL(i) ADJ(i, 0u), ADJ(i, 1u), ADJ(i, 2u)
static const uint8_t P_ADJ3[] PROGMEM = { ADJ_COL(0u), ADJ_COL(1u), ADJ_COL(2u), FVM_END };

NOINLINE float mag_fit_adj3(const float m[3][3], float out[3][3])
{
    (void)fvm_run(P_ADJ3, (float *)(uintptr_t)&m[0][0], &out[0][0]); /* reads bank a only */
    return mag_fit_dot(m[0], &out[0][0], 3u, 1u, 3u);
}

/* *det = det m, out = adj(m): the solve keeps its determinants in the solver (one store
 * here instead of one at each step) */
static NOINLINE void adj_det(const float m[3][3], float out[3][3], float *det)
{
    *det = mag_fit_adj3(m, out);
}

/* x = x / 2 + c y^T with c = 0.5 / *det: the averaging step of the Denman-Beavers and polar
 * iterations, y an adjugate and *det its determinant (the one division here, not at each
 * caller). */
static NOINLINE void mix(float x[3][3], const float y[3][3], const float *det)
{
    const float c = 0.5f / *det;
    float *xp = &x[0][0];
    for (uint8_t i = 0u; i < 3u; i++) {
        const float *yc = &y[0][i];
        for (uint8_t j = 0u; j < 3u; j++) {
            *xp = 0.5f * *xp + c * *yc;
            xp++;
            yc += 3;
        }
    }
}

/* x^(-1/3) for a positive normal x: the exponent trick to within 3.5 %, then 3 Newton steps
 * y <- y (4 - x y^3) / 3 (the relative error e becomes about 2 e^2). Only + - * (and the one
 * division that makes 1 / 3) and integer operations, which are exact-rounded alike on the AVR
 * and the host, so both builds agree to the bit (avr-libc's cbrt() and glibc's cbrtf() differ in
 * the last bit for ~40 % of inputs). */
enum { CB_X, CB_Y, CB_4, CB_THIRD, CB_N }; /* inv_cbrt()'s fvm registers */
#define CB_STEP \
    CB_Y, CB_4, CB_X, CB_Y, FVM_MUL, CB_Y, FVM_MUL, CB_Y, FVM_MUL, FVM_SUB, FVM_MUL, CB_THIRD, \
    FVM_MUL, FVM_ST(CB_Y)
/* y <- y (4 - x y y y) (1 / 3) three times, as C would evaluate it; 4 = 2 2 and 1 / 3 from a
 * division, both exact or correctly rounded like the literals. (One step run three times from
 * C would save 22 bytes but add 2,300 cycles to the longest solve step, PH_SCALE's.) */
static const uint8_t P_CBRT[] PROGMEM = {
    FVM_K_2, FVM_DUP, FVM_MUL, FVM_ST(CB_4), FVM_K_1, FVM_K_2, FVM_K_1, FVM_ADD, FVM_DIV,
    FVM_ST(CB_THIRD), CB_STEP, CB_STEP, CB_STEP, FVM_END
};

static float inv_cbrt(float x)
{
    float r[CB_N];
    uint32_t i;
    memcpy(&i, &x, sizeof i);
    i = 0x54A2FA8Cu - i / 3u;
    r[CB_X] = x;
    memcpy(&r[CB_Y], &i, sizeof i);
    (void)fvm_run(P_CBRT, r, r);
    return r[CB_Y];
}

void mag_fit_config_default(mag_fit_config_t *cfg)
{
    memcpy_P(cfg, &CFG_DEFAULT, sizeof *cfg);
}

void mag_fit_init(mag_fit_t *fit)
{
    memset(fit, 0, sizeof *fit);
}

uint32_t mag_fit_count(const mag_fit_t *fit)
{
    return fit->n;
}

/* *s += a b, the 32 x 32 -> 64 multiply-accumulate (libgcc's __mulsidi3), written once in
 * mag_fit_add()'s loop: inlined there, about 56 bytes less than the call (and faster). */
/* (float)v from its two 32-bit halves, hi 2^32 + lo, without libgcc's 64-bit conversion
 * (about 160 bytes of code on the AVR). Two roundings instead of one: within 1.5 units in the
 * last place of the exact conversion, the same bits on the AVR and the host (the 32-bit
 * conversions, the product by a power of two and the sum are exact-rounded alike). */
static NOINLINE float i64_to_float(const int64_t *v)
{
    uint32_t w[2];   /* little-endian (mul_sub() needs it too): w[1] the high half */
    memcpy(w, v, sizeof w);
    return (float)(int32_t)w[1] * 4294967296.0f + (float)w[0];
}

static ALWAYS_INLINE void mac(int64_t *s, int32_t a, int32_t b)
{
    *s += (int64_t)a * b;
}

bool mag_fit_add(mag_fit_t *fit, const int16_t m[3])
{
    const uint32_t n = fit->n;
    if (fit->solving != 0u || n >= MAG_FIT_N_MAX) {
        return false;
    }
    const bool first = n == 0u;
    int32_t f[10]; /* x y z, xx xy xz yy yz zz, 1 */
    for (uint8_t i = 0u; i < 3u; i++) {
        const int16_t x = m[i];
        if (first) {
            fit->ref[i] = x;
            fit->min[i] = x;
            fit->max[i] = x;
        }
        f[i] = (int32_t)x - fit->ref[i];
        if ((uint32_t)(f[i] + MAG_FIT_D_MAX) > 2u * MAG_FIT_D_MAX) {
            return false;
        }
    }
    /* The extremes, and v = 2 (m - midpoint) for the direction bin: integer, no rounding;
     * |v| <= 2 * 4094 as every accepted sample and the extremes lie within MAG_FIT_D_MAX of ref,
     * so 4 v fits an int16. */
    int16_t v[3];
    int16_t vmax = 0;
    uint8_t ax = 0u;
    for (uint8_t i = 0u; i < 3u; i++) {
        const int16_t x = m[i];
        int16_t *lo = &fit->min[i];
        int16_t *hi = &fit->max[i];
        if (x < *lo) {
            *lo = x;
        }
        if (x > *hi) {
            *hi = x;
        }
        const int16_t w = (int16_t)((x - *lo) + (x - *hi));
        v[i] = w;
        const int16_t aw = (w < 0) ? (int16_t)-w : w;
        if (aw > vmax) {
            vmax = aw;
            ax = i;
        }
    }
    int32_t *q = &f[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = i; j < 3u; j++) {
            *q++ = (int32_t)(int16_t)f[i] * (int16_t)f[j];
        }
    }
    *q = 1;
    fit->n = n + 1u;
    for (uint8_t i = 0u; i < MAG_FIT_NSUM; i++) {
        const uint8_t pr = PGM_READ_U8(&PAIRS[i]);
        mac(&fit->s[i], f[pr >> 4], f[pr & 15u]);
    }
    /* Face = dominant axis and sign; within it 3 x 3 cells split at +-vmax / 4: the tangent-plane
     * cut that makes the nine solid angles equal to 2.5 % (centre +1.2, edge -2.5, corner
     * +2.2 %). */
    if (vmax != 0) {
        /* the cell from the two other axes in index order (any fixed order numbers the nine
         * cells of a face one to one: only the count of bins is ever read) */
        uint8_t bin = (uint8_t)(2u * ax + ((v[ax] < 0) ? 1u : 0u));
        const int16_t *vo = v;
        for (uint8_t o = 0u; o < 3u; o++) {
            const int16_t w = (int16_t)(4 * *vo++);
            if (o != ax) {
                bin = (uint8_t)(bin * 3u + ((w > vmax) ? 2u : ((w < -vmax) ? 0u : 1u)));
            }
        }
        fit->bins[bin >> 3] |= (uint8_t)(1u << (bin & 7u));
    }
    return true;
}

uint8_t mag_fit_coverage_pct(const mag_fit_t *fit)
{
    uint8_t count = 0u;
    for (uint8_t i = 0u; i < sizeof fit->bins; i++) {
        for (uint8_t b = fit->bins[i]; b != 0u; b &= (uint8_t)(b - 1u)) {
            count++;
        }
    }
    return (uint8_t)((count * 100u + MAG_FIT_BINS / 2u) / MAG_FIT_BINS);
}

bool mag_fit_minmax(const mag_fit_t *fit, float offset[3], float scale[3])
{
    /* scale = mean half-range / half-range = (sum of ranges) / (3 range), exact integers (the
     * ranges are at most 2 MAG_FIT_D_MAX) */
    int16_t sum = 0;
    bool ok = fit->n > 0u;
    for (uint8_t i = 0u; i < 3u; i++) {
        const int16_t r = (int16_t)(fit->max[i] - fit->min[i]);
        sum = (int16_t)(sum + r);
        ok = ok && r > 0;
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        const int16_t r = (int16_t)(fit->max[i] - fit->min[i]);
        offset[i] = ok ? 0.5f * (float)((int32_t)fit->min[i] + fit->max[i]) : 0.0f;
        scale[i] = ok ? (float)sum / (float)(3 * r) : 0.0f;
    }
    return ok;
}

/* ------------------------------------------------------------------------------------ solve */

/* The work arrays as one array of floats, indexed as POS and MOMENT do (mom is first). */
static float *work(mag_fit_solver_t *sv)
{
    return (float *)(void *)sv;
}

static NOINLINE mag_fit_status_t finish(mag_fit_solver_t *sv, mag_fit_status_t st)
{
    sv->status = st;
    sv->phase = PH_DONE;
    mag_fit_t *fit = sv->fit;
    if (fit->solving == 1u) {
        fit->solving = 0u; /* spent sums (2) stay refused */
    }
    return st;
}

/*
 * The straight-line float arithmetic of the solve runs on the float stack machine (fvm.h): one
 * byte per operand or operator instead of a call of about 28 bytes. Every program evaluates its
 * expressions in the order and association the C did (only + - * / and sqrt, each rounded once),
 * so both builds still give the same bits. Registers: bank a is the solver from s (s, then the
 * e part of the union), bank b from l[45] (the solution p, the residual e2, then res's floats);
 * the normalisation, the gates, the covariance and the Cholesky pass other bases.
 */
#define RA(m) ((uint8_t)((offsetof(mag_fit_solver_t, m) - offsetof(mag_fit_solver_t, s)) / 4u))
#define RB(m) ((uint8_t)(FVM_SPLIT + (offsetof(mag_fit_solver_t, m) - \
                                      offsetof(mag_fit_solver_t, u.l[L_P])) / 4u))
enum {
    R_S = RA(s), R_GAMMA = RA(u.e.gamma), R_D = RA(u.e.d), R_DY = RA(u.e.dy),
    R_DZ = RA(u.e.dz), R_LAM = RA(u.e.lam), R_T = RA(u.e.t),
    R_H = RA(u.e.h[0][0]), R_G = RA(u.e.g[0][0]), R_Z = RA(u.e.z[0][0]), R_A = RA(u.e.a[0][0]),
    R_P = RB(u.l[L_P]), R_E2 = RB(u.l[L_E2]), R_C = RB(res.centre[0]), R_W = RB(res.w[0][0]),
    R_FIELD = RB(res.field), R_RES = RB(res.residual_pct)
};
/* entry (i, j) of the 3 x 3 matrix at register m */
#define M3(m, i, j) ((uint8_t)((m) + 3u * (i) + (j)))
/* The registers are float offsets: the floats from s to the end of res must be contiguous on
 * both builds, the solution must lie just before res, and a[0][0] and z[2][2] within bank a. */
typedef char mag_fit_reg_check[
    ((offsetof(mag_fit_solver_t, u) - offsetof(mag_fit_solver_t, s)) % 4u == 0u &&
     offsetof(mag_fit_solver_t, res) == offsetof(mag_fit_solver_t, u.l[L_E2 + 1u]) &&
     offsetof(mag_fit_solver_t, h.nm.inv[5]) == offsetof(mag_fit_solver_t, h.nm.s) &&
     R_A < FVM_SPLIT && M3(R_Z, 2u, 2u) < FVM_SPLIT && R_P == FVM_SPLIT && R_RES < 64u) ? 1 : -1];

/* the small integers the constants are made of, exactly: 10 = 2 (2 2 + 1) */
#define K_10 FVM_K_2, FVM_K_2, FVM_K_2, FVM_MUL, FVM_K_1, FVM_ADD, FVM_MUL
#define K_25 FVM_K_2, FVM_K_2, FVM_MUL, FVM_K_1, FVM_ADD, FVM_DUP, FVM_MUL

static NOINLINE uint8_t run(mag_fit_solver_t *sv, const uint8_t *prog)
{
    return fvm_run(prog, &sv->s, &sv->u.l[L_P]);
}

/* The normalisation (bank a from h.nm.inv, range and n there as C converted them):
 * s = range / 2, inv[d] = 1 / (n s^d) by repeated division, as the C loop did. */
enum { I_INV = 0, I_S = 5 };
#define INV_NEXT(d) I_S, FVM_DIV, FVM_DUP, FVM_ST(I_INV + (d))
static const uint8_t P_INV[] PROGMEM = {
    FVM_K_HALF, I_S, FVM_MUL, FVM_ST(I_S), FVM_K_1, I_INV, FVM_DIV, FVM_DUP, FVM_ST(I_INV),
    INV_NEXT(1), INV_NEXT(2), INV_NEXT(3), I_S, FVM_DIV, FVM_ST(I_INV + 4u), FVM_END
};

/* The pivot of a Cholesky column (bank a the step's scratch): flag x > 1e-3 m (1e-3 = 1 / 1000
 * rounds alike), then 1 / L_jj = 1 / sqrt(x) and x = 1, so that the slot keeps 1 / L_jj. The
 * entries off the diagonal stay in C: they are the most of the step's cycles. */
enum { CH_M, CH_X, CH_INV, CH_N };
static const uint8_t P_PIVOT[] PROGMEM = {
    CH_X, FVM_K_1, K_10, FVM_DUP, FVM_DUP, FVM_MUL, FVM_MUL, FVM_DIV, CH_M, FVM_MUL, FVM_GT,
    FVM_K_1, CH_X, FVM_SQRT, FVM_DIV, FVM_ST(CH_INV), FVM_K_1, FVM_ST(CH_X), FVM_END
};

/* a b c d e f g h i from the unknowns a b c 2d 2e 2f 2g 2h 2i (bank a A, bank b p): A, and
 * b = (g h i) halved in place at p + 6 */
#define AB_DIAG(i) FVM_SPLIT + (i), FVM_ST(M3(0u, i, i))
#define AB_OFF(k, i, j) \
    FVM_SPLIT + (k), FVM_K_HALF, FVM_MUL, FVM_DUP, FVM_ST(M3(0u, i, j)), FVM_ST(M3(0u, j, i))
#define AB_B(k) FVM_SPLIT + (k), FVM_K_HALF, FVM_MUL, FVM_ST(FVM_SPLIT + (k))
static const uint8_t P_AB[] PROGMEM = {
    AB_DIAG(0u), AB_DIAG(1u), AB_DIAG(2u), AB_OFF(3u, 0u, 1u), AB_OFF(4u, 0u, 2u),
    AB_OFF(5u, 1u, 2u), AB_B(6u), AB_B(7u), AB_B(8u), FVM_END
};
/* A > 0 by its leading minors (Sylvester): flags a_00 > 0, adj_22 > 0, det > 0 */
static const uint8_t P_POSDEF[] PROGMEM = {
    R_A, FVM_K_0, FVM_GT, M3(R_G, 2u, 2u), FVM_K_0, FVM_GT, R_D, FVM_K_0, FVM_GT, FVM_END
};
/* y = adj b / det (b = p[6..8]), centre -= s y (centre holds ref), gamma += b_i y_i */
#define CENTRE_AXIS(i)                                                                     \
    M3(R_G, i, 0u), R_P + 6u, FVM_MUL, M3(R_G, i, 1u), R_P + 7u, FVM_MUL, FVM_ADD,          \
    M3(R_G, i, 2u), R_P + 8u, FVM_MUL, FVM_ADD, R_D, FVM_DIV, FVM_DUP, R_S, FVM_MUL,        \
    R_C + (i), FVM_SWAP, FVM_SUB, FVM_ST(R_C + (i)), R_P + 6u + (i), FVM_MUL, FVM_ADD
static const uint8_t P_CENTRE[] PROGMEM = {
    FVM_K_1, CENTRE_AXIS(0u), CENTRE_AXIS(1u), CENTRE_AXIS(2u), FVM_ST(R_GAMMA), FVM_END
};
/* centre_y = T centre (T still in res.w; each row summed from 0 as mag_fit_dot() does, all
 * three on the stack before the centre is overwritten), t = 1 / det^2 T (C scales A_y by it),
 * then det A' = det A_y / gamma^3 into d */
#define FRAME_ROW(i)                                                                       \
    FVM_K_0, M3(R_W, i, 0u), R_C, FVM_MUL, FVM_ADD, M3(R_W, i, 1u), R_C + 1u, FVM_MUL,      \
    FVM_ADD, M3(R_W, i, 2u), R_C + 2u, FVM_MUL, FVM_ADD
static const uint8_t P_FRAME[] PROGMEM = {
    FRAME_ROW(0u), FRAME_ROW(1u), FRAME_ROW(2u), FVM_ST(R_C + 2u), FVM_ST(R_C + 1u),
    FVM_ST(R_C), FVM_K_1, R_DZ, R_DZ, FVM_MUL, FVM_DIV, FVM_DUP, FVM_ST(R_T), R_D, FVM_MUL,
    R_GAMMA, R_GAMMA, FVM_MUL, R_GAMMA, FVM_MUL, FVM_DIV, FVM_ST(R_D), FVM_END
};
/* t = k = det(A')^(-1/3) from C: k / gamma into dy (C scales A_y by it), field = s sqrt(k),
 * residual = 50 sqrt(|e2|) / gamma (e2 >= 0 up to rounding; 50 = 2 25) */
static const uint8_t P_SCALE[] PROGMEM = {
    R_T, R_GAMMA, FVM_DIV, FVM_ST(R_DY), R_S, R_T, FVM_SQRT, FVM_MUL, FVM_ST(R_FIELD),
    K_25, FVM_K_2, FVM_MUL, R_E2, FVM_ABS, FVM_SQRT, FVM_MUL, R_GAMMA, FVM_DIV, FVM_ST(R_RES),
    FVM_END
};
/* C = moments of x_i x_j - mu_i mu_j into h; the symmetric entries once. lam = 0. Bank a is
 * the work arrays from mom (mu = mom[0..2], the moments of xx xy xz yy yz zz mom[3..8]). */
#define RW(m) ((uint8_t)(offsetof(mag_fit_solver_t, m) / 4u))
#define W_MU(i) ((uint8_t)(i))
#define W_M2(i, j) ((uint8_t)(3u + 3u * (i) - ((i) * ((i) - 1u)) / 2u + (j) - (i))) /* i <= j */
#define W_H(i, j) ((uint8_t)(RW(u.e.h[0][0]) + 3u * (i) + (j)))
typedef char mag_fit_cov_check[(W_M2(2u, 2u) == 8u && W_M2(1u, 1u) == 6u &&
                                W_H(2u, 2u) < FVM_SPLIT && RW(u.e.lam) < FVM_SPLIT) ? 1 : -1];
#define COV_DIAG(i) W_M2(i, i), W_MU(i), FVM_DUP, FVM_MUL, FVM_SUB, FVM_ST(W_H(i, i))
#define COV_OFF(i, j)                                                                      \
    W_M2(i, j), W_MU(i), W_MU(j), FVM_MUL, FVM_SUB, FVM_DUP, FVM_ST(W_H(i, j)),             \
    FVM_ST(W_H(j, i))
static const uint8_t P_COV[] PROGMEM = {
    COV_DIAG(0u), COV_OFF(0u, 1u), COV_OFF(0u, 2u), COV_DIAG(1u), COV_OFF(1u, 2u), COV_DIAG(2u),
    FVM_K_0, FVM_ST(RW(u.e.lam)), FVM_END
};
/* Newton: lam += f / tr adj (f = t from C), then z = M - lam I for the next adjugate (z's
 * other entries are M's already) */
#define LMIN_DIAG(i) M3(R_G, i, i), R_LAM, FVM_SUB, FVM_ST(M3(R_Z, i, i))
static const uint8_t P_LMIN[] PROGMEM = {
    R_LAM, R_T, M3(R_H, 0u, 0u), M3(R_H, 1u, 1u), FVM_ADD, M3(R_H, 2u, 2u), FVM_ADD, FVM_DIV,
    FVM_ADD, FVM_ST(R_LAM), LMIN_DIAG(0u), LMIN_DIAG(1u), LMIN_DIAG(2u), FVM_END
};
/* spread = 300 lam / gamma + 1/2; flag: spread > 1; t = min(spread, 100) (NaN: no flag) */
static const uint8_t P_SPREAD[] PROGMEM = {
    K_10, FVM_DUP, FVM_MUL, FVM_DUP, FVM_ST(R_DY), FVM_K_2, FVM_K_1, FVM_ADD, FVM_MUL, R_LAM,
    FVM_MUL, R_GAMMA, FVM_DIV, FVM_K_HALF, FVM_ADD, FVM_DUP, FVM_K_1, FVM_GT, R_DY, FVM_MIN,
    FVM_ST(R_T), FVM_END
};
/* The gates (bank a the config's four floats): flags residual > max, min_field > f,
 * f > max_field with f = field field_scale. */
#define RC(m) ((uint8_t)((offsetof(mag_fit_config_t, m) - \
                          offsetof(mag_fit_config_t, max_residual_pct)) / 4u))
typedef char mag_fit_cfg_check[(RC(field_scale) == 1u && RC(min_field) == 2u &&
                                RC(max_field) == 3u) ? 1 : -1];
static const uint8_t P_GATES[] PROGMEM = {
    R_RES, RC(max_residual_pct), FVM_GT, R_FIELD, RC(field_scale), FVM_MUL, FVM_DUP,
    RC(min_field), FVM_SWAP, FVM_GT, RC(max_field), FVM_GT, FVM_END
};
#define GATE_RESIDUAL 4u
#define GATE_FIELD 3u

void mag_fit_solve_begin(mag_fit_solver_t *sv, mag_fit_t *fit, const mag_fit_config_t *cfg)
{
    /* phase PH_SHIFT, axis 0 (status is read only when done); the work arrays may overlay the
     * sums: they are written later */
    memset(&sv->res, 0, sizeof *sv - offsetof(mag_fit_solver_t, res));
    sv->fit = fit;
    /* the figures the begin checks, and the frame: the defaults' as constants (known here when
     * the caller passes NULL) */
    uint32_t min_n = MAG_FIT_MIN_SAMPLES;
    uint8_t min_cov = CFG_MIN_COVERAGE_PCT;
    const float(*frame)[3] = NULL;
    if (cfg != NULL) {
        sv->cfg = *cfg;
        min_n = cfg->min_samples;
        min_cov = cfg->min_coverage_pct;
        frame = cfg->frame;
    } else {
        mag_fit_config_default(&sv->cfg);
    }
    fit->solving = 1u;
    const uint32_t n = fit->n;
    sv->res.n = n;
    const uint8_t cov = mag_fit_coverage_pct(fit);
    sv->res.coverage_pct = cov;
    uint16_t range = 0u;
    for (uint8_t i = 0u; i < 3u; i++) {
        /* k = floor((min + max) / 2) - ref. Every sample is within 2047 of ref, so max - min <=
         * 4094 and max - mid, mid - min <= 2047: the shifted sums keep the same bound. */
        const uint16_t r = (uint16_t)(fit->max[i] - fit->min[i]);
        sv->h.sh.k[i] = (int16_t)((fit->min[i] - fit->ref[i]) + (int16_t)(r >> 1));
        range = (r > range) ? r : range;
    }
    mag_fit_status_t st = MAG_FIT_BUSY;
    if (n < min_n || n < 9u) {
        st = MAG_FIT_ERR_SAMPLES;
    } else if (cov < min_cov) {
        st = MAG_FIT_ERR_COVERAGE;
    } else if (range < 2u) {
        st = MAG_FIT_ERR_ILL;
    }
    if (st != MAG_FIT_BUSY) {
        (void)finish(sv, st);
        return;
    }
    sv->h.sh.range = range;
    sv->h.sh.m = MAG_FIT_NSUM - 1u; /* pass j 0 (the begin's memset) */
    /* the frame waits in res.w (unused until the frame change) */
    if (frame != NULL) {
        memcpy(sv->res.w, frame, sizeof sv->res.w);
    } else {
        mag_fit_identity(sv->res.w);
    }
}

/* Shift step: up to SHIFT_OPS multiply-subtracts. Pass j + 1 of axis ax (j = 0..3 in h.sh)
 * updates, for every monomial with exponent e > j on ax, S_e -= k S_(e-1), visiting the slots
 * from 33 down to 0 so that the lower neighbour is still of the previous pass. After the 4
 * passes of an axis its sums are sum_i C(e,i) (-k)^(e-i) S_i: those of d - k, exactly
 * (intermediate products k S may exceed int64, uint64 wraps, the final values are below
 * 2047^4 n). An axis with k = 0 is skipped at once. @return true when done. */
static bool shift_step(mag_fit_solver_t *sv)
{
    mag_fit_t *fit = sv->fit;
    const uint64_t n = fit->n;
    for (uint8_t ops = 0u; ops < SHIFT_OPS;) {
        const uint8_t ax = sv->h.sh.ax;
        if (ax == 3u) {
            return true;
        }
        const int16_t k = sv->h.sh.k[ax];
        const uint8_t m = sv->h.sh.m;
        if (k != 0) {
            const uint8_t lo = PGM_READ_U8(&LOWER[ax][m]);
            if (lo != LOW_NONE && (lo >> 6) >= sv->h.sh.j) {
                const uint8_t sl = (uint8_t)(lo & 63u);
                const void *src = (sl == LOW_COUNT) ? (const void *)&n :
                                                      (const void *)&fit->s[sl];
                mul_sub((uint8_t *)&fit->s[m], (const uint8_t *)src, k);
                ops++;
            }
            if (m != 0u) {
                sv->h.sh.m = (uint8_t)(m - 1u);
                continue;
            }
        }
        /* the pass ends (an axis without shift at once) */
        sv->h.sh.m = MAG_FIT_NSUM - 1u;
        if (k == 0 || ++sv->h.sh.j == 4u) {
            sv->h.sh.j = 0u;
            fit->ref[ax] = (int16_t)(fit->ref[ax] + k);
            sv->h.sh.ax = (uint8_t)(ax + 1u);
        }
    }
    return false;
}

/* The conversion's end (bank a the work arrays, bank b h.nm.s): s = h.nm.s over sum 6, and the
 * constant's moment 1 into mom[9] (MOM_ONE) over sum 4; both sums are read by then. */
typedef char mag_fit_load_end_check[(RW(s) < FVM_SPLIT && RW(mom[MOM_ONE]) == MOM_ONE) ? 1 : -1];
static const uint8_t P_LOAD_END[] PROGMEM = {
    FVM_SPLIT, FVM_ST(RW(s)), FVM_K_1, FVM_ST(MOM_ONE), FVM_END
};

/* Conversion step: the moments sum / (n s^deg) of LOAD_OPS sums into the work arrays (POS),
 * slots 33 .. 9, then 0 .. 8: a float never lands on an unread sum where the solver overlays
 * them, and those are spent then (samples stay refused). First the normalisation, over the
 * shift's state. Out of line: the solve step's frame stays as it was. */
static NOINLINE void load_step(mag_fit_solver_t *sv, uint8_t idx)
{
    mag_fit_t *fit = sv->fit;
    float *inv = sv->h.nm.inv;
    OPAQUE(inv); /* short stores through one pointer instead of absolute ones */
    if (idx == 0u) {
        if ((uintptr_t)sv - (uintptr_t)fit < sizeof *fit) {
            fit->solving = 2u;
        }
        const uint16_t range = sv->h.sh.range;
        inv[I_INV] = (float)fit->n;
        inv[I_S] = (float)range;
        (void)fvm_run(P_INV, inv, inv);
    }
    float *w0 = work(sv);
    uint8_t i = (uint8_t)(idx * LOAD_OPS);
    for (uint8_t c = LOAD_OPS; c != 0u && i < MAG_FIT_NSUM; c--, i++) {
        const uint8_t k = (i < POS_HIGH) ? (uint8_t)(MAG_FIT_NSUM - 1u - i) :
                                           (uint8_t)(i - POS_HIGH);
        const float *ik = inv + 1u + (k >= 3u) + (k >= 9u) + (k >= 19u); /* 1 / (n s^deg) */
        *(w0 + PGM_READ_U8(&POS[k])) = i64_to_float(fit->s + k) * *ik;
    }
    if (i == MAG_FIT_NSUM) {
        (void)fvm_run(P_LOAD_END, w0, inv + I_S);
    }
}

KEEP_PTR mag_fit_status_t mag_fit_solve_step(mag_fit_solver_t *sv)
{
    if (sv == NULL || sv->fit == NULL) {
        return MAG_FIT_ERR_STATE;
    }
    const uint8_t ph = sv->phase;
    if (ph == PH_DONE) {
        return sv->status;
    }
    mag_fit_result_t *res = &sv->res;
    float *l = sv->u.l;
    float(*a)[3] = sv->u.e.a;
    float(*g)[3] = sv->u.e.g;
    float(*h)[3] = sv->u.e.h;
    float(*z)[3] = sv->u.e.z;
    float(*w)[3] = res->w;
    float *p = &l[L_P];
    const uint8_t idx = sv->idx;
    bool adv = true;
    uint8_t count = 1u;
    switch (ph) {
    case PH_SHIFT:
        adv = shift_step(sv);
        break;
    case PH_LOAD:
        load_step(sv, idx);
        count = (uint8_t)((MAG_FIT_NSUM + LOAD_OPS - 1u) / LOAD_OPS);
        break;
    case PH_CHOL: {
        /* Left-looking column j; the diagonal slot keeps 1 / L_jj for the substitutions. The
         * pivot over the original diagonal is the share of M_jj that the earlier columns do not
         * explain: tiny (or NaN) means collinear regressors (degenerate data). Column 9 is the
         * forward substitution, and its pivot the residual. Each moment is read before its place
         * (POS) is written: entries of the factor computed later, or mom. */
        const uint8_t j = idx;
        const float *w0 = work(sv);
        uint8_t t = TRI(j);
        const float *lj = &l[t];
        float *li = &l[t + j];
        float sc[CH_N];
        sc[CH_INV] = 1.0f;
        for (uint8_t i = j; i < 10u; i++) {
            const uint8_t e = PGM_READ_U8(&MOMENT[t + j]);
            const float mij = *(w0 + e);
            sc[CH_M] = mij;
            sc[CH_X] = mij - mag_fit_dot(li - j, lj, j, 1u, 1u);
            if (i == j && j < 9u && fvm_run(P_PIVOT, sc, sc) == 0u) {
                return finish(sv, MAG_FIT_ERR_ILL);
            }
            *li = sc[CH_X] * sc[CH_INV];
            li += i + 1u;
            t = (uint8_t)(t + i + 1u);
        }
        count = 10u;
        break;
    }
    case PH_BACK: {
        /* Row i = 8 - idx of L^T p = w, p over w (row 9), column by column. */
        const uint8_t i = (uint8_t)(8u - idx);
        const float *li = &l[TRI(i)];
        const float x = p[i] * li[i];
        p[i] = x;
        float *pk = p;
        for (uint8_t k = i; k != 0u; k--) {
            *pk++ -= *li++ * x;
        }
        if (i == 0u) {
            /* A and b (rows 0..2 of l are free now) */
            (void)fvm_run(P_AB, &a[0][0], p);
            /* A > 0? Its adjugate here, so that the centre's step stays short. */
            adj_det((const float(*)[3])a, g, &sv->u.e.d);
            if (run(sv, P_POSDEF) != 7u) {
                return finish(sv, MAG_FIT_ERR_NOT_ELLIPSOID);
            }
        }
        count = 9u;
        break;
    }
    case PH_CENTRE: {
        /* c' = -y, y = A^-1 b = adj b / det (adj and det from the last back substitution
         * step), gamma = 1 + b^T y (>= 1); the centre in counts, ref - s y, from ref converted
         * here. */
        const int16_t *ref = sv->fit->ref;
        float *c = res->centre;
        for (uint8_t i = 0u; i < 3u; i++) {
            *c++ = (float)*ref++;
        }
        (void)run(sv, P_CENTRE);
        break;
    }
    case PH_FRAME: {
        /* Into the output frame y = T m (T in res.w; I without a frame, exactly the same bits
         * then): centre_y = T centre, A_y = T^-T A T^-1 into res.w, det A_y = det A / det^2 T.
         * A stays for the spread: C A has the eigenvalues of C_y A_y = T C A T^-1. */
        if (idx == 0u) {
            adj_det((const float(*)[3])w, g, &sv->u.e.dz); /* g = det T T^-1 */
            (void)run(sv, P_FRAME); /* centre_y, t and det A' (T still in res.w) */
        } else if (idx == 1u) {
            mat3_mul((const float(*)[3])a, (const float(*)[3])g, h, 0u);
        } else {
            mat3_mul((const float(*)[3])g, (const float(*)[3])h, w, 1u);
            mag_fit_scale(&w[0][0], 9u, sv->u.e.t);
        }
        count = 3u;
        break;
    }
    case PH_SCALE: {
        /* A' = A_y / gamma; k = det(A')^(-1/3) = R'^2. The square root starts from Y = k A'
         * (det 1, in res.w) and Z = I; then W' = R' A'^(1/2) = Y^(1/2). det A' must be a
         * positive normal float for the cube root (else A' is numerically singular): its bits
         * 0x00800000 .. 0x7F7FFFFF, the same test as FLT_MIN <= det <= FLT_MAX, NaN refused. */
        uint32_t bits;
        memcpy(&bits, &sv->u.e.d, sizeof bits);
        if (bits - 0x00800000uL >= 0x7F000000uL) {
            return finish(sv, MAG_FIT_ERR_ILL);
        }
        sv->u.e.t = inv_cbrt(sv->u.e.d);
        (void)run(sv, P_SCALE);
        mag_fit_scale(&w[0][0], 9u, sv->u.e.dy);
        mag_fit_identity(z);
        break;
    }
    case PH_SQRT:
        /* Denman-Beavers: Y <- (Y + Z^-1) / 2, Z <- (Z + Y^-1) / 2; Y -> A^(1/2), Z -> A^(-1/2)
         * (all matrices symmetric). One adjugate and one average per step: even steps finish
         * the last iteration's Y, then invert it; odd steps invert Z, then average it. The extra
         * last step finishes Y (its adjugate then is scratch). */
        if ((idx & 1u) == 0u) {
            if (idx != 0u) {
                mix(w, (const float(*)[3])h, &sv->u.e.dz);
            }
            adj_det((const float(*)[3])w, g, &sv->u.e.dy);
        } else {
            adj_det((const float(*)[3])z, h, &sv->u.e.dz);
            mix(z, (const float(*)[3])g, &sv->u.e.dy);
        }
        count = 2u * SQRT_ITER + 1u;
        break;
    case PH_COV: {
        /* Covariance C of the normalised coordinates into h, from the moments of x_i and of
         * x_i x_j kept in mom. */
        (void)fvm_run(P_COV, work(sv), &sv->u.l[L_P]);
        break;
    }
    case PH_COV_MUL:
        /* The calibrated covariance Cov(u) = S C S, S = A'^(1/2), has the eigenvalues of
         * C S^2 = C A / gamma: M = C A into g, and into z the M - 0 I of the first Newton
         * step. */
        mat3_mul((const float(*)[3])h, (const float(*)[3])a, g, 0u);
        memcpy(z, g, sizeof sv->u.e.z);
        break;
    case PH_LMIN:
        /* Newton on f(lambda) = det(M - lambda I), f' = -tr adj(M - lambda I), M's eigenvalues
         * real and positive: convex and decreasing below the smallest, so monotone from 0. */
        adj_det((const float(*)[3])z, h, &sv->u.e.t);
        (void)run(sv, P_LMIN);
        count = LMIN_ITER;
        break;
    default: { /* PH_GATES. The figures are finite here: A > 0 and det A' normal were checked. */
        /* NaN (a line of data: tr adj = 0) gives 0 */
        res->spread_pct = (run(sv, P_SPREAD) != 0u) ? (uint8_t)sv->u.e.t : 0u;
        mag_fit_config_t *cfg = &sv->cfg;
        mag_fit_status_t st = MAG_FIT_OK;
        if (res->spread_pct < cfg->min_spread_pct) {
            st = MAG_FIT_ERR_COVERAGE;
        } else {
            /* GT flags: for finite figures and limits the same as !(residual <= max) and
             * !(min <= field <= max) */
            const uint8_t fl = fvm_run(P_GATES, &cfg->max_residual_pct, &sv->u.l[L_P]);
            if ((fl & GATE_RESIDUAL) != 0u) {
                st = MAG_FIT_ERR_RESIDUAL;
            } else if (cfg->field_gate && (fl & GATE_FIELD) != 0u) {
                st = MAG_FIT_ERR_FIELD;
            }
        }
        return finish(sv, st);
    }
    }
    if (adv && ++sv->idx >= count) {
        sv->idx = 0u;
        sv->phase = (uint8_t)(ph + 1u);
    }
    return MAG_FIT_BUSY;
}

const mag_fit_result_t *mag_fit_solve_result(const mag_fit_solver_t *sv)
{
    return (sv->phase == PH_DONE && sv->status == MAG_FIT_OK) ? &sv->res : NULL;
}

const mag_fit_result_t *mag_fit_solve_figures(const mag_fit_solver_t *sv)
{
    return &sv->res;
}

/* ------------------------------------------------------------------------------ host only */

#ifndef __AVR__
bool mag_fit_transform(const mag_fit_result_t *in, const float t[3][3], mag_fit_result_t *out)
{
    /* A_y = T^-T A_x T^-1 = G^T G with G = W T^-1 / field. Its polar decomposition G = U P has
     * P = A_y^(1/2), so W_y = field_y P = U^T X0 with X0 = field_y G = W T^-1 |det T|^(1/3)
     * (det X0 = +-1, singular values about 1). U comes from the Newton polar iteration
     * X <- (X + X^-T) / 2. */
    float x[3][3];
    float y[3][3];
    if (!(in->field > 0.0f) || !(mag_fit_adj3(in->w, x) > 0.0f)) {
        return false;
    }
    const float det = mag_fit_adj3(t, x);
    const float ad = (float)fabsf(det);
    if (!(ad > FLT_MIN && ad <= FLT_MAX)) {
        return false;
    }
    const float cb = inv_cbrt(ad); /* |det T|^(-1/3) */
    mat3_mul(in->w, (const float(*)[3])x, y, 0u);
    mag_fit_scale(&y[0][0], 9u, 1.0f / (det * cb));
    memcpy(out->w, y, sizeof y); /* X0, kept for the end */
    for (uint8_t it = 0u; it < SQRT_ITER; it++) {
        const float dt = mag_fit_adj3((const float(*)[3])y, x);
        mix(y, (const float(*)[3])x, &dt);
    }
    mat3_mul((const float(*)[3])y, (const float(*)[3])out->w, x, 1u);
    memcpy(out->w, x, sizeof x);
    const float one = 1.0f;
    mix(out->w, (const float(*)[3])x, &one); /* (P + P^T) / 2: symmetric to the last bit */
    for (uint8_t i = 0u; i < 3u; i++) {
        out->centre[i] = mag_fit_dot(t[i], in->centre, 3u, 1u, 1u);
    }
    out->field = in->field / cb;
    memcpy(&out->residual_pct, &in->residual_pct,
           sizeof *in - offsetof(mag_fit_result_t, residual_pct));
    return true;
}

mag_fit_status_t mag_fit_solve(mag_fit_t *fit, const mag_fit_config_t *cfg,
                               mag_fit_result_t *out)
{
    mag_fit_solver_t sv;
    mag_fit_solve_begin(&sv, fit, cfg);
    mag_fit_status_t st;
    do {
        st = mag_fit_solve_step(&sv);
    } while (st == MAG_FIT_BUSY);
    if (st == MAG_FIT_OK) {
        *out = sv.res;
    }
    return st;
}

void mag_fit_apply(const mag_fit_result_t *r, const float m[3], float out[3])
{
    float d[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        d[i] = m[i] - r->centre[i];
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        out[i] = mag_fit_dot(r->w[i], d, 3u, 1u, 1u);
    }
}
#endif
