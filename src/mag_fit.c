/**
 * @file mag_fit.c
 * @brief Ellipsoid fit of magnetometer samples from exact running sums (PAPER.txt 2.2.3).
 *
 * Accumulation. With d = m - ref, |d| <= 2047 per axis, every monomial of degree <= 4 is below
 * 2047^4 < 2^44 in magnitude, and n <= 2^19 - 1 samples keep each sum below 2^63: exact int64.
 * Degree-2 monomials are 16x16->32 products (< 2^22); degree 3 is a square times d and degree 4
 * a product of two squares, both 32x32->64 (libgcc's __mulsidi3 on the AVR), never the general
 * 64x64 multiply.
 *
 * Solve, as a state machine of bounded steps:
 *  1. shift the sums exactly (uint64 modular arithmetic, binomial expansion one axis at a time)
 *     to the integer min/max midpoint, which becomes the new ref;
 *  2. normalise: moments = sum / (n s^deg) with s = the largest half-range, so the data lie in
 *     [-1, 1] about an origin well inside the ellipsoid and the normal matrix is well scaled;
 *  3. least squares of q(x) = x^T A x + 2 b^T x = 1 over the 9 monomials x^2 ... z: the normal
 *     matrix holds only moments of degree 2..4; Cholesky with a relative pivot test;
 *  4. Jacobi eigen-decomposition of A: c = -A^-1 b, gamma = 1 + c^T A c, A' = A / gamma, and
 *     W' = R' A'^(1/2) with R' = det(A')^(-1/6) (det W' = 1);
 *  5. residual and direction spread, then the gates.
 *
 * Residual: q(x) - 1 = gamma (rho^2 - 1) with rho = |A'^(1/2)(x - c)|, so from the moments
 * mean (rho^2 - 1)^2 = (p^T M p - 2 p^T v + 1) / gamma^2 exactly; the reported figure is half its
 * square root, which equals RMS(rho - 1) to first order.
 */
#include "mag_fit.h"

#include <math.h>
#include <string.h>

#include "pgm.h"

/* The accumulator's SRAM budget (C99 has no static assert: a negative array size fails). */
typedef char mag_fit_size_check[(sizeof(mag_fit_t) <= 340u) ? 1 : -1];

/* Solve phases. */
enum {
    PH_SHIFT = 0,  /* idx: axis 0..2 */
    PH_SCALE,
    PH_BUILD,      /* idx: row 0..8 */
    PH_CHOL,       /* idx: column 0..8 */
    PH_FWD,
    PH_BACK,
    PH_RESID,      /* idx: row 0..8 */
    PH_EIG_A,      /* idx: rotation pair 0..2 */
    PH_CENTRE,
    PH_ROOTS,
    PH_SOFT,
    PH_COV,
    PH_COV_MUL1,
    PH_COV_MUL2,
    PH_EIG_B,
    PH_GATES,
    PH_DONE
};

/* Relative Cholesky pivot (pivot / original diagonal) below which the fit is ill-conditioned:
 * float rounding (2^-24) is amplified by at most about its inverse, 1e3. Measured: the real
 * recordings of the tests have >= 0.24, a flat turn in a tilted plane 3e-6. */
#define CHOL_MIN_PIVOT 1e-3f
/* Jacobi: off-diagonal element treated as zero below this fraction of its diagonal pair. */
#define JACOBI_EPS 1e-7f
#define JACOBI_MAX_SWEEPS 8u
/* Shift multiply-subtracts per solve step: about 600 AVR cycles each with the 64-bit loads and
 * stores, so a step stays near 11,000 cycles. */
#define SHIFT_OPS 16u

/* Exponents of the regressors x^2 y^2 z^2 xy xz yz x y z and the constant 1 (index 9), packed
 * a | b << 2 | c << 4. The unknowns of the plain monomials are a b c 2d 2e 2f 2g 2h 2i: scaling
 * the columns changes neither the solution nor the pivot ratios. */
#define PHI_ONE 9u
static const uint8_t PHI_EXP[10] PROGMEM = {
    0x02u, 0x08u, 0x20u, 0x05u, 0x11u, 0x14u, 0x01u, 0x04u, 0x10u, 0x00u
};

/* Degree-3 sums as (square index, d index) and degree-4 sums as (square, square), squares in the
 * order xx xy xz yy yz zz, listed in the monomial order of mono_idx(). */
static const uint8_t PROD3[10][2] PROGMEM = {
    { 0u, 0u }, { 0u, 1u }, { 0u, 2u }, { 3u, 0u }, { 1u, 2u },
    { 5u, 0u }, { 3u, 1u }, { 3u, 2u }, { 5u, 1u }, { 5u, 2u }
};
static const uint8_t PROD4[15][2] PROGMEM = {
    { 0u, 0u }, { 0u, 1u }, { 0u, 2u }, { 0u, 3u }, { 0u, 4u }, { 0u, 5u }, { 1u, 3u },
    { 1u, 4u }, { 1u, 5u }, { 2u, 5u }, { 3u, 3u }, { 3u, 4u }, { 3u, 5u }, { 4u, 5u },
    { 5u, 5u }
};

/* Monomial x^a y^b z^c, 1 <= a+b+c <= 4, to its slot: by degree, then a descending, then b
 * descending (x y z | xx xy xz yy yz zz | xxx xxy ...). */
static const uint8_t MONO_OFFSET[5] PROGMEM = { 0u, 0u, 3u, 9u, 19u };

static uint8_t mono_idx(uint8_t a, uint8_t b, uint8_t c)
{
    const uint8_t deg = (uint8_t)(a + b + c);
    const uint8_t e = (uint8_t)(deg - a);
    return (uint8_t)(PGM_READ_U8(&MONO_OFFSET[deg]) + ((e * (e + 1u)) >> 1) + (e - b));
}

static bool is_finite(float x)
{
    return (x - x) == 0.0f;
}

static float absf(float x)
{
    return (x < 0.0f) ? -x : x;
}

/* s * k mod 2^64 (k sign-extended). libgcc's __muldi3 (about 360 AVR cycles) measured faster than
 * composing 32-bit partial products, which needs avr-gcc's slow 64-bit shifts. */
static uint64_t mul_u64_s16(uint64_t s, int16_t k)
{
    return s * (uint64_t)(int64_t)k;
}

/* uint64 back to int64 without relying on implementation-defined conversion. */
static int64_t to_s64(uint64_t u)
{
    if (u <= (uint64_t)INT64_MAX) {
        return (int64_t)u;
    }
    return -(int64_t)(~u) - 1;
}

void mag_fit_config_default(mag_fit_config_t *cfg)
{
    cfg->min_samples = 500u;
    cfg->min_coverage_pct = 60u;
    cfg->min_spread_pct = 40u;
    cfg->field_gate = true;
    cfg->max_residual_pct = 10.0f;
    cfg->field_scale = 1.0f;
    cfg->min_field = 15.0f;
    cfg->max_field = 100.0f;
}

void mag_fit_init(mag_fit_t *fit)
{
    memset(fit, 0, sizeof *fit);
}

uint32_t mag_fit_count(const mag_fit_t *fit)
{
    return fit->n;
}

static void mark_bin(mag_fit_t *fit, const int16_t m[3])
{
    /* v = 2 (m - midpoint): integer, no rounding. */
    int32_t v[3];
    uint8_t ax = 0u;
    int32_t vmax = 0;
    for (uint8_t i = 0u; i < 3u; i++) {
        v[i] = 2 * (int32_t)m[i] - (int32_t)fit->min[i] - (int32_t)fit->max[i];
        const int32_t av = (v[i] < 0) ? -v[i] : v[i];
        if (av > vmax) {
            vmax = av;
            ax = i;
        }
    }
    if (vmax == 0) {
        return;
    }
    /* Face = dominant axis and sign; within it 3 x 3 cells split at +-vmax / 4: the tangent-plane
     * cut that makes the nine solid angles equal to 2.5 % (centre +1.2, edge -2.5, corner
     * +2.2 %). */
    uint8_t cell = 0u;
    for (uint8_t j = 1u; j <= 2u; j++) {
        const uint8_t o = (uint8_t)((ax + j >= 3u) ? ax + j - 3u : ax + j);
        const int32_t w = 4 * v[o];
        const uint8_t c = (w > vmax) ? 2u : ((w < -vmax) ? 0u : 1u);
        cell = (uint8_t)(cell * 3u + c);
    }
    const uint8_t bin = (uint8_t)((2u * ax + ((v[ax] < 0) ? 1u : 0u)) * 9u + cell);
    fit->bins[bin >> 3] |= (uint8_t)(1u << (bin & 7u));
}

bool mag_fit_add(mag_fit_t *fit, const int16_t m[3])
{
    if (fit->solving != 0u || fit->n >= MAG_FIT_N_MAX) {
        return false;
    }
    if (fit->n == 0u) {
        for (uint8_t i = 0u; i < 3u; i++) {
            fit->ref[i] = m[i];
            fit->min[i] = m[i];
            fit->max[i] = m[i];
        }
    }
    int16_t d[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        const int32_t t = (int32_t)m[i] - (int32_t)fit->ref[i];
        if (t > MAG_FIT_D_MAX || t < -MAG_FIT_D_MAX) {
            return false;
        }
        d[i] = (int16_t)t;
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        if (m[i] < fit->min[i]) {
            fit->min[i] = m[i];
        }
        if (m[i] > fit->max[i]) {
            fit->max[i] = m[i];
        }
    }
    fit->n++;

    /* Squares and cross products: 16x16->32, below 2^22. The sums are walked in slot order
     * (a pointer walk: avr-gcc addresses each 8-byte sum once, not byte by byte through X). */
    int32_t q[6];
    q[0] = (int32_t)d[0] * d[0];
    q[1] = (int32_t)d[0] * d[1];
    q[2] = (int32_t)d[0] * d[2];
    q[3] = (int32_t)d[1] * d[1];
    q[4] = (int32_t)d[1] * d[2];
    q[5] = (int32_t)d[2] * d[2];
    int64_t *s = fit->s;
    for (uint8_t i = 0u; i < 3u; i++) {
        *s++ += d[i];
    }
    for (uint8_t i = 0u; i < 6u; i++) {
        *s++ += q[i];
    }
    const uint8_t *t = &PROD3[0][0];
    for (uint8_t i = 0u; i < 10u; i++) {
        const int64_t v = (int64_t)q[PGM_READ_U8(t)] * d[PGM_READ_U8(t + 1)];
        t += 2;
        *s++ += v;
    }
    t = &PROD4[0][0];
    for (uint8_t i = 0u; i < 15u; i++) {
        const int64_t v = (int64_t)q[PGM_READ_U8(t)] * q[PGM_READ_U8(t + 1)];
        t += 2;
        *s++ += v;
    }
    mark_bin(fit, m);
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
    float half[3];
    float mean = 0.0f;
    bool ok = fit->n > 0u;
    for (uint8_t i = 0u; i < 3u; i++) {
        offset[i] = 0.5f * ((float)fit->min[i] + (float)fit->max[i]);
        half[i] = 0.5f * ((float)fit->max[i] - (float)fit->min[i]);
        mean += half[i] * (1.0f / 3.0f);
        if (!(half[i] > 0.0f)) {
            ok = false;
        }
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        if (!ok) {
            offset[i] = 0.0f;
            scale[i] = 0.0f;
        } else {
            scale[i] = mean / half[i];
        }
    }
    return ok;
}

/* ------------------------------------------------------------------------------------ solve */

/* Normalised moment mean(phi_r phi_c) = sum / (n s^deg) of the product of two regressors. */
static float moment(const mag_fit_solver_t *sv, uint8_t r, uint8_t c)
{
    const uint8_t er = PGM_READ_U8(&PHI_EXP[r]);
    const uint8_t ec = PGM_READ_U8(&PHI_EXP[c]);
    const uint8_t a = (uint8_t)((er & 3u) + (ec & 3u));
    const uint8_t b = (uint8_t)(((er >> 2) & 3u) + ((ec >> 2) & 3u));
    const uint8_t z = (uint8_t)((er >> 4) + (ec >> 4));
    const uint8_t deg = (uint8_t)(a + b + z);
    if (deg == 0u) {
        return 1.0f;
    }
    return (float)sv->fit->s[mono_idx(a, b, z)] * sv->inv[deg];
}

/* Shift one line of sums along axis ax by k, exactly. A line holds the monomials that differ only
 * in the exponent e of this axis (others o1, o2); S_e <- sum_i C(e,i) (-k)^(e-i) S_i is computed
 * in place as the Pascal recurrence S_e -= k S_(e-1), len (len - 1) / 2 multiplies. Intermediate
 * values are sums of (d-k)^j d^(e-j), all below 2047^4 n, but a product k S may not be: uint64
 * wraps, and the final values are exact. */
static void shift_line(mag_fit_t *fit, uint8_t ax, uint8_t o1, uint8_t o2, int16_t k)
{
    const uint8_t len = (uint8_t)(5u - o1 - o2);
    uint8_t slot[5];
    uint8_t ex[3];
    ex[(ax + 1u) % 3u] = o1;
    ex[(ax + 2u) % 3u] = o2;
    for (uint8_t e = 0u; e < len; e++) {
        ex[ax] = e;
        slot[e] = (e == 0u && o1 == 0u && o2 == 0u) ? 0xFFu : mono_idx(ex[0], ex[1], ex[2]);
    }
    for (uint8_t j = 1u; j < len; j++) {
        for (uint8_t e = (uint8_t)(len - 1u); e >= j; e--) {
            const uint8_t lo = slot[e - 1u];
            const uint64_t lower = (lo == 0xFFu) ? (uint64_t)fit->n : (uint64_t)fit->s[lo];
            fit->s[slot[e]] = to_s64((uint64_t)fit->s[slot[e]] - mul_u64_s16(lower, k));
        }
    }
}

/* The 15 lines of an axis, l = 0..14, as (o1, o2) with o1 + o2 <= 4. */
static void line_of(uint8_t l, uint8_t *o1, uint8_t *o2)
{
    uint8_t a = 0u;
    while (l > (uint8_t)(4u - a)) {
        l = (uint8_t)(l - (5u - a));
        a++;
    }
    *o1 = a;
    *o2 = l;
}

/* out = (at ? a^T : a) b */
static void mat3_mul(const float a[3][3], const float b[3][3], float out[3][3], bool at)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            float acc = 0.0f;
            for (uint8_t k = 0u; k < 3u; k++) {
                acc += (at ? a[k][i] : a[i][k]) * b[k][j];
            }
            out[i][j] = acc;
        }
    }
}

static void mat3_vec(const float m[3][3], const float x[3], float out[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        out[i] = m[i][0] * x[0] + m[i][1] * x[1] + m[i][2] * x[2];
    }
}

/* out = V diag(sq) V^T */
static void sym_from_eig(const float v[3][3], const float sq[3], float out[3][3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = i; j < 3u; j++) {
            float w = 0.0f;
            for (uint8_t k = 0u; k < 3u; k++) {
                w += v[i][k] * sq[k] * v[j][k];
            }
            out[i][j] = w;
            out[j][i] = w;
        }
    }
}

/* One Jacobi rotation zeroing a[p][q]; v (eigenvectors as columns) is updated if not NULL.
 * @return true if a rotation was applied. */
static bool jacobi_rotate(float a[3][3], float v[3][3], uint8_t p, uint8_t q)
{
    const float apq = a[p][q];
    if (absf(apq) <= JACOBI_EPS * (absf(a[p][p]) + absf(a[q][q]))) {
        a[p][q] = 0.0f;
        a[q][p] = 0.0f;
        return false;
    }
    const float tau = (a[q][q] - a[p][p]) / (2.0f * apq);
    float t;
    if (absf(tau) > 1e6f) {
        t = 0.5f / tau;
    } else {
        t = 1.0f / (absf(tau) + (float)sqrtf(1.0f + tau * tau));
        if (tau < 0.0f) {
            t = -t;
        }
    }
    const float c = 1.0f / (float)sqrtf(1.0f + t * t);
    const float s = t * c;
    a[p][p] -= t * apq;
    a[q][q] += t * apq;
    a[p][q] = 0.0f;
    a[q][p] = 0.0f;
    const uint8_t r = (uint8_t)(3u - p - q);
    const float arp = a[r][p];
    const float arq = a[r][q];
    a[r][p] = c * arp - s * arq;
    a[p][r] = a[r][p];
    a[r][q] = s * arp + c * arq;
    a[q][r] = a[r][q];
    if (v != NULL) {
        for (uint8_t i = 0u; i < 3u; i++) {
            const float vip = v[i][p];
            const float viq = v[i][q];
            v[i][p] = c * vip - s * viq;
            v[i][q] = s * vip + c * viq;
        }
    }
    return true;
}

/* Cyclic Jacobi order: pairs (0,1) (0,2) (1,2). */
static uint8_t jacobi_p(uint8_t i)
{
    return (i == 2u) ? 1u : 0u;
}

static uint8_t jacobi_q(uint8_t i)
{
    return (i == 0u) ? 1u : 2u;
}

/* One Jacobi step of the solver on sv->u.e.a; @return true when converged or out of sweeps. */
static bool jacobi_step(mag_fit_solver_t *sv, float v[3][3])
{
    if (jacobi_rotate(sv->u.e.a, v, jacobi_p(sv->idx), jacobi_q(sv->idx))) {
        sv->sweep |= 0x80u; /* this sweep rotated */
    }
    sv->idx++;
    if (sv->idx < 3u) {
        return false;
    }
    sv->idx = 0u;
    const bool rotated = (sv->sweep & 0x80u) != 0u;
    sv->sweep = (uint8_t)((sv->sweep & 0x7Fu) + 1u);
    return !rotated || sv->sweep >= JACOBI_MAX_SWEEPS;
}

static void set_identity(float v[3][3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            v[i][j] = (i == j) ? 1.0f : 0.0f;
        }
    }
}

static void finish(mag_fit_solver_t *sv, mag_fit_status_t st)
{
    sv->status = st;
    sv->phase = PH_DONE;
    sv->fit->solving = 0u;
}

void mag_fit_solve_begin(mag_fit_solver_t *sv, mag_fit_t *fit, const mag_fit_config_t *cfg)
{
    memset(sv, 0, sizeof *sv);
    sv->fit = fit;
    sv->cfg = *cfg;
    sv->status = MAG_FIT_BUSY;
    sv->phase = PH_SHIFT;
    fit->solving = 1u;
    sv->res.n = fit->n;
    sv->res.coverage_pct = mag_fit_coverage_pct(fit);
    if (fit->n < cfg->min_samples || fit->n < 9u) {
        finish(sv, MAG_FIT_ERR_SAMPLES);
        return;
    }
    if (sv->res.coverage_pct < cfg->min_coverage_pct) {
        finish(sv, MAG_FIT_ERR_COVERAGE);
        return;
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        /* k = floor((min + max) / 2) - ref. Every sample is within 2047 of ref, so max - min <=
         * 4094 and max - mid, mid - min <= 2047: the shifted sums keep the same bound. */
        const int32_t sum = (int32_t)fit->min[i] + (int32_t)fit->max[i];
        const int32_t mid = (sum >= 0) ? (sum / 2) : -((1 - sum) / 2);
        sv->k[i] = (int16_t)(mid - (int32_t)fit->ref[i]);
    }
}

mag_fit_status_t mag_fit_solve_step(mag_fit_solver_t *sv)
{
    if (sv == NULL || sv->fit == NULL) {
        return MAG_FIT_ERR_STATE;
    }
    if (sv->phase == PH_DONE) {
        return sv->status;
    }
    mag_fit_t *fit = sv->fit;
    float(*a)[3] = sv->u.e.a;
    switch (sv->phase) {
    case PH_SHIFT: {
        /* Whole lines of one axis until the step holds SHIFT_OPS multiplies (idx = axis). */
        uint8_t ops = 0u;
        while (sv->idx < 3u) {
            const uint8_t ax = sv->idx;
            uint8_t o1;
            uint8_t o2;
            line_of(sv->line, &o1, &o2);
            const uint8_t len = (uint8_t)(5u - o1 - o2);
            const uint8_t cost = (uint8_t)((len * (len - 1u)) >> 1);
            if (ops != 0u && (uint8_t)(ops + cost) > SHIFT_OPS) {
                break;
            }
            if (sv->k[ax] != 0) {
                shift_line(fit, ax, o1, o2, sv->k[ax]);
                ops = (uint8_t)(ops + cost);
            }
            if (++sv->line == 15u) {
                sv->line = 0u;
                fit->ref[ax] = (int16_t)(fit->ref[ax] + sv->k[ax]);
                sv->idx++;
            }
        }
        if (sv->idx == 3u) {
            sv->idx = 0u;
            sv->phase = PH_SCALE;
        }
        break;
    }
    case PH_SCALE: {
        int16_t range = 0;
        for (uint8_t i = 0u; i < 3u; i++) {
            const int16_t r = (int16_t)(fit->max[i] - fit->min[i]);
            if (r > range) {
                range = r;
            }
        }
        if (range < 2) {
            finish(sv, MAG_FIT_ERR_ILL);
            break;
        }
        sv->s = 0.5f * (float)range;
        const float inv_s = 1.0f / sv->s;
        sv->inv[0] = 1.0f / (float)fit->n;
        for (uint8_t d = 1u; d < 5u; d++) {
            sv->inv[d] = sv->inv[d - 1u] * inv_s;
        }
        sv->phase = PH_BUILD;
        break;
    }
    case PH_BUILD: {
        /* Row r of M = mean(phi phi^T) and v_r = mean(phi_r) (into p). */
        const uint8_t r = sv->idx;
        float *row = &sv->u.l[(r * (r + 1u)) >> 1];
        for (uint8_t c = 0u; c <= r; c++) {
            row[c] = moment(sv, r, c);
        }
        sv->p[r] = moment(sv, r, PHI_ONE);
        if (++sv->idx == 9u) {
            sv->idx = 0u;
            sv->phase = PH_CHOL;
        }
        break;
    }
    case PH_CHOL: {
        /* Left-looking column j; the diagonal slot keeps 1 / L_jj for the substitutions. The
         * pivot over the original diagonal is the share of M_jj that the earlier columns do not
         * explain: tiny means collinear regressors (degenerate data). */
        const uint8_t j = sv->idx;
        float *l = sv->u.l;
        const float *lj = &l[(j * (j + 1u)) >> 1];
        float dsum = lj[j];
        for (uint8_t k = 0u; k < j; k++) {
            dsum -= lj[k] * lj[k];
        }
        if (!(dsum > CHOL_MIN_PIVOT * lj[j]) || !is_finite(dsum)) {
            finish(sv, MAG_FIT_ERR_ILL);
            break;
        }
        const float inv = 1.0f / (float)sqrtf(dsum);
        l[((j * (j + 1u)) >> 1) + j] = inv;
        for (uint8_t i = (uint8_t)(j + 1u); i < 9u; i++) {
            float *li = &l[(i * (i + 1u)) >> 1];
            float t = li[j];
            for (uint8_t k = 0u; k < j; k++) {
                t -= li[k] * lj[k];
            }
            li[j] = t * inv;
        }
        if (++sv->idx == 9u) {
            sv->idx = 0u;
            sv->phase = PH_FWD;
        }
        break;
    }
    case PH_FWD: {
        const float *l = sv->u.l;
        for (uint8_t i = 0u; i < 9u; i++) {
            const float *li = &l[(i * (i + 1u)) >> 1];
            float t = sv->p[i];
            for (uint8_t k = 0u; k < i; k++) {
                t -= li[k] * sv->p[k];
            }
            sv->p[i] = t * li[i];
        }
        sv->phase = PH_BACK;
        break;
    }
    case PH_BACK: {
        const float *l = sv->u.l;
        for (uint8_t i = 9u; i-- > 0u;) {
            float t = sv->p[i];
            for (uint8_t k = (uint8_t)(i + 1u); k < 9u; k++) {
                t -= l[((k * (k + 1u)) >> 1) + i] * sv->p[k];
            }
            sv->p[i] = t * l[((i * (i + 1u)) >> 1) + i];
        }
        sv->e2 = 1.0f;
        sv->phase = PH_RESID;
        break;
    }
    case PH_RESID: {
        /* e2 = p^T M p - 2 p^T v + 1, M and v rebuilt from the sums: row r adds
         * p_r (p_r M_rr + 2 sum_{c<r} p_c M_rc - 2 v_r). */
        const uint8_t r = sv->idx;
        float t = sv->p[r] * moment(sv, r, r);
        for (uint8_t c = 0u; c < r; c++) {
            t += 2.0f * sv->p[c] * moment(sv, r, c);
        }
        t -= 2.0f * moment(sv, r, PHI_ONE);
        sv->e2 += sv->p[r] * t;
        if (++sv->idx == 9u) {
            /* A from the unknowns a b c 2d 2e 2f (the union's l is free now). */
            static const uint8_t AIDX[3][3] PROGMEM = { { 0u, 3u, 4u }, { 3u, 1u, 5u },
                                                        { 4u, 5u, 2u } };
            for (uint8_t i = 0u; i < 3u; i++) {
                for (uint8_t k = 0u; k < 3u; k++) {
                    const uint8_t q = PGM_READ_U8(&AIDX[i][k]);
                    a[i][k] = (q < 3u) ? sv->p[q] : 0.5f * sv->p[q];
                }
            }
            set_identity(sv->u.e.v);
            sv->idx = 0u;
            sv->sweep = 0u;
            sv->phase = PH_EIG_A;
        }
        break;
    }
    case PH_EIG_A:
        if (jacobi_step(sv, sv->u.e.v)) {
            sv->phase = PH_CENTRE;
        }
        break;
    case PH_CENTRE: {
        /* A = V diag(lambda) V^T; c' = -A^-1 b; gamma = 1 + b^T A^-1 b (>= 1 when A > 0). */
        float(*v)[3] = sv->u.e.v;
        float y[3];
        float gamma = 1.0f;
        for (uint8_t i = 0u; i < 3u; i++) {
            const float lam = a[i][i];
            if (!(lam > 0.0f) || !is_finite(lam)) {
                finish(sv, MAG_FIT_ERR_NOT_ELLIPSOID);
                return sv->status;
            }
            float bt = 0.0f;
            for (uint8_t k = 0u; k < 3u; k++) {
                bt += v[k][i] * sv->p[6u + k];
            }
            bt *= 0.5f;
            y[i] = bt / lam;
            gamma += bt * y[i];
        }
        float c[3];
        mat3_vec((const float(*)[3])v, y, c);
        for (uint8_t i = 0u; i < 3u; i++) {
            sv->res.centre[i] = (float)fit->ref[i] - sv->s * c[i];
        }
        sv->u.e.gamma = gamma;
        sv->phase = PH_ROOTS;
        break;
    }
    case PH_ROOTS: {
        const float gamma = sv->u.e.gamma;
        float prod = 1.0f;
        for (uint8_t i = 0u; i < 3u; i++) {
            sv->u.e.sq[i] = (float)sqrtf(a[i][i] / gamma);
            prod *= sv->u.e.sq[i];
        }
        /* R' = det(A')^(-1/6) = (prod sqrt(lambda'))^(-1/3). */
        const float rn = 1.0f / (float)cbrtf(prod);
        sv->res.field = sv->s * rn;
        sv->res.residual_pct = 50.0f * (float)sqrtf((sv->e2 > 0.0f) ? sv->e2 : 0.0f) / gamma;
        for (uint8_t i = 0u; i < 3u; i++) {
            sv->u.e.sq[i] *= rn;
        }
        sv->phase = PH_SOFT;
        break;
    }
    case PH_SOFT:
        sym_from_eig((const float(*)[3])sv->u.e.v, sv->u.e.sq, sv->res.w);
        sv->phase = PH_COV;
        break;
    case PH_COV: {
        /* Covariance of the normalised coordinates into a (lambda is consumed). */
        float mu[3];
        for (uint8_t i = 0u; i < 3u; i++) {
            mu[i] = moment(sv, (uint8_t)(6u + i), PHI_ONE);
        }
        for (uint8_t i = 0u; i < 3u; i++) {
            for (uint8_t j = i; j < 3u; j++) {
                const float c = moment(sv, (uint8_t)(6u + i), (uint8_t)(6u + j)) - mu[i] * mu[j];
                a[i][j] = c;
                a[j][i] = c;
            }
        }
        sv->phase = PH_COV_MUL1;
        break;
    }
    case PH_COV_MUL1:
        /* Cov(u) = S Cov(x') S with S = A'^(1/2) = W' / R'; R' is restored in PH_GATES. */
        mat3_mul((const float(*)[3])sv->res.w, (const float(*)[3])a, sv->u.e.g, false);
        sv->phase = PH_COV_MUL2;
        break;
    case PH_COV_MUL2:
        mat3_mul((const float(*)[3])sv->u.e.g, (const float(*)[3])sv->res.w, a, false);
        sv->idx = 0u;
        sv->sweep = 0u;
        sv->phase = PH_EIG_B;
        break;
    case PH_EIG_B:
        if (jacobi_step(sv, NULL)) {
            sv->phase = PH_GATES;
        }
        break;
    case PH_GATES: {
        float lmin = a[0][0];
        for (uint8_t i = 1u; i < 3u; i++) {
            if (a[i][i] < lmin) {
                lmin = a[i][i];
            }
        }
        const float rn = sv->res.field / sv->s;
        float spread = 300.0f * lmin / (rn * rn);
        spread = (spread > 100.0f) ? 100.0f : ((spread > 0.0f) ? spread : 0.0f);
        sv->res.spread_pct = (uint8_t)(spread + 0.5f);
        bool finite = is_finite(sv->res.field) && is_finite(sv->res.residual_pct) &&
                      is_finite(spread);
        for (uint8_t i = 0u; i < 3u; i++) {
            finite = finite && is_finite(sv->res.centre[i]);
            for (uint8_t j = 0u; j < 3u; j++) {
                finite = finite && is_finite(sv->res.w[i][j]);
            }
        }
        const float field = sv->res.field * sv->cfg.field_scale;
        if (!finite) {
            finish(sv, MAG_FIT_ERR_ILL);
        } else if (sv->res.spread_pct < sv->cfg.min_spread_pct) {
            finish(sv, MAG_FIT_ERR_COVERAGE);
        } else if (!(sv->res.residual_pct <= sv->cfg.max_residual_pct)) {
            finish(sv, MAG_FIT_ERR_RESIDUAL);
        } else if (sv->cfg.field_gate &&
                   !(field >= sv->cfg.min_field && field <= sv->cfg.max_field)) {
            finish(sv, MAG_FIT_ERR_FIELD);
        } else {
            finish(sv, MAG_FIT_OK);
        }
        break;
    }
    default:
        finish(sv, MAG_FIT_ERR_STATE);
        break;
    }
    return sv->status;
}

const mag_fit_result_t *mag_fit_solve_result(const mag_fit_solver_t *sv)
{
    return (sv->phase == PH_DONE && sv->status == MAG_FIT_OK) ? &sv->res : NULL;
}

const mag_fit_result_t *mag_fit_solve_figures(const mag_fit_solver_t *sv)
{
    return &sv->res;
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

/* -------------------------------------------------------------------------------- transform */

bool mag_fit_transform(const mag_fit_result_t *in, const float t[3][3], mag_fit_result_t *out)
{
    if (!(in->field > 0.0f) || !is_finite(in->field)) {
        return false;
    }
    /* adj(T) (T^-1 = adj / det) from the cofactors; the cyclic indices carry the signs. */
    float ti[3][3];
    float tmax = 0.0f;
    for (uint8_t i = 0u; i < 3u; i++) {
        const uint8_t i1 = (uint8_t)((i + 1u) % 3u);
        const uint8_t i2 = (uint8_t)((i + 2u) % 3u);
        for (uint8_t j = 0u; j < 3u; j++) {
            const uint8_t j1 = (uint8_t)((j + 1u) % 3u);
            const uint8_t j2 = (uint8_t)((j + 2u) % 3u);
            ti[j][i] = t[i1][j1] * t[i2][j2] - t[i1][j2] * t[i2][j1];
            tmax = (absf(t[i][j]) > tmax) ? absf(t[i][j]) : tmax;
        }
    }
    const float det = t[0][0] * ti[0][0] + t[0][1] * ti[1][0] + t[0][2] * ti[2][0];
    if (!is_finite(det) || !(absf(det) > 1e-6f * tmax * tmax * tmax)) {
        return false;
    }
    /* A_y = T^-T A_x T^-1 with A_x = (W/R)^T (W/R): A_y = G^T G, G = (W/R) T^-1, symmetric
     * positive definite by construction. */
    float g[3][3];
    float ay[3][3];
    float v[3][3];
    mat3_mul(in->w, (const float(*)[3])ti, g, false);
    const float f = 1.0f / (in->field * det);
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            g[i][j] *= f;
        }
    }
    mat3_mul((const float(*)[3])g, (const float(*)[3])g, ay, true);
    set_identity(v);
    for (uint8_t sweep = 0u; sweep < JACOBI_MAX_SWEEPS; sweep++) {
        bool rotated = false;
        for (uint8_t r = 0u; r < 3u; r++) {
            rotated = jacobi_rotate(ay, v, jacobi_p(r), jacobi_q(r)) || rotated;
        }
        if (!rotated) {
            break;
        }
    }
    float sq[3];
    float prod = 1.0f;
    for (uint8_t i = 0u; i < 3u; i++) {
        if (!(ay[i][i] > 0.0f) || !is_finite(ay[i][i])) {
            return false;
        }
        sq[i] = (float)sqrtf(ay[i][i]);
        prod *= sq[i];
    }
    const float ry = 1.0f / (float)cbrtf(prod);
    for (uint8_t i = 0u; i < 3u; i++) {
        sq[i] *= ry;
    }
    mag_fit_result_t r = *in;
    mat3_vec(t, in->centre, r.centre);
    sym_from_eig((const float(*)[3])v, sq, r.w);
    r.field = ry;
    *out = r;
    return true;
}

void mag_fit_apply(const mag_fit_result_t *r, const float m[3], float out[3])
{
    float d[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        d[i] = m[i] - r->centre[i];
    }
    mat3_vec(r->w, d, out);
}
