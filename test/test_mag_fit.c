/**
 * @file test_mag_fit.c
 * @brief Ellipsoid magnetometer calibration from running sums: synthetic ellipsoids with known
 * truth, the exactness and bounds of the integer sums, the refusals, the frame transform, and real
 * recordings (../shared/datasets) against their published reference fits.
 *
 * Agreement measures used with the real data (reference model m_cal = A m + B, |m_cal| = 1):
 *  - centre error = |c - c_ref| / R_ref, c_ref = -A^-1 B, R_ref = det(A^T A)^(-1/6) (the reference
 *    model's geometric-mean radius: the field norm in raw counts);
 *  - shape error = max_ij |S_ij - (A^T A)_ij| / max_ij |(A^T A)_ij|, S = (W / field)^2 in raw
 *    units (both are the matrix of the ellipsoid (m - c)^T S (m - c) = 1; A itself is defined only
 *    up to a rotation, A^T A is not);
 *  - spread = std / mean of the calibrated magnitude over the same samples; the ratio ours /
 *    reference must not exceed 1.1.
 */
#include <stdint.h>
#include <stdlib.h>

#include "mag_fit.h"
#include "unit.h"

#define DATA_DIR "../shared/datasets/"

/* ------------------------------------------------------------------------------ helpers */

static uint32_t rng_state;

static double rng_uniform(void)
{
    /* xorshift32: fixed seed, same sequence on every host */
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return ((double)rng_state + 0.5) / 4294967296.0;
}

static double rng_gauss(void)
{
    const double u1 = rng_uniform();
    const double u2 = rng_uniform();
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

static void rng_unit_vector(double u[3])
{
    double r2;
    do {
        for (int i = 0; i < 3; i++) {
            u[i] = 2.0 * rng_uniform() - 1.0;
        }
        r2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    } while (r2 > 1.0 || r2 < 1e-6);
    const double r = sqrt(r2);
    for (int i = 0; i < 3; i++) {
        u[i] /= r;
    }
}

/* The synthetic sensor: m = c + R W^-1 u + noise, W = V diag(w) V^T, det W = 1. */
typedef struct {
    double c[3];
    double r;
    double w[3][3];
    double winv[3][3];
    double noise;
} truth_t;

static void truth_make(truth_t *t, double noise)
{
    const double c[3] = { 120.0, -340.0, 510.0 };
    /* rotation: 30 deg about z then 20 deg about x */
    const double a = 30.0 * M_PI / 180.0;
    const double b = 20.0 * M_PI / 180.0;
    const double rz[3][3] = { { cos(a), -sin(a), 0.0 }, { sin(a), cos(a), 0.0 }, { 0, 0, 1.0 } };
    const double rx[3][3] = { { 1.0, 0, 0 }, { 0, cos(b), -sin(b) }, { 0, sin(b), cos(b) } };
    double v[3][3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            v[i][j] = 0.0;
            for (int k = 0; k < 3; k++) {
                v[i][j] += rz[i][k] * rx[k][j];
            }
        }
    }
    const double w[3] = { 1.15, 0.92, 1.0 / (1.15 * 0.92) };
    for (int i = 0; i < 3; i++) {
        t->c[i] = c[i];
        for (int j = 0; j < 3; j++) {
            t->w[i][j] = 0.0;
            t->winv[i][j] = 0.0;
            for (int k = 0; k < 3; k++) {
                t->w[i][j] += v[i][k] * w[k] * v[j][k];
                t->winv[i][j] += v[i][k] / w[k] * v[j][k];
            }
        }
    }
    t->r = 400.0;
    t->noise = noise;
}

static void truth_sample(const truth_t *t, const double u[3], int16_t m[3])
{
    for (int i = 0; i < 3; i++) {
        double x = t->c[i] + t->noise * rng_gauss();
        for (int k = 0; k < 3; k++) {
            x += t->r * t->winv[i][k] * u[k];
        }
        m[i] = (int16_t)lround(x);
    }
}

/* Calibrated direction u (unit) kept by a filter: 0 = sphere, 1 = hemisphere u_z > 0,
 * 2 = band |u_z| < 0.3, 3 = circle u_z = 0, 4 = cap u_z > -0.5 (3/4 of the sphere),
 * 5 = circle in the plane u_x + u_y + u_z = 0. */
static int make_samples(const truth_t *t, int kind, int n, int16_t (*out)[3])
{
    for (int i = 0; i < n; i++) {
        double u[3];
        for (;;) {
            rng_unit_vector(u);
            if (kind == 1 && u[2] <= 0.0) {
                continue;
            }
            if (kind == 2 && fabs(u[2]) >= 0.3) {
                continue;
            }
            if (kind == 4 && u[2] <= -0.5) {
                continue;
            }
            break;
        }
        if (kind == 5) {
            const double dn = (u[0] + u[1] + u[2]) / 3.0;
            for (int k = 0; k < 3; k++) {
                u[k] -= dn;
            }
            const double h = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (int k = 0; k < 3; k++) {
                u[k] /= h;
            }
        }
        if (kind == 3) {
            const double h = hypot(u[0], u[1]);
            u[0] /= h;
            u[1] /= h;
            u[2] = 0.0;
        }
        truth_sample(t, u, out[i]);
    }
    return n;
}

static mag_fit_config_t counts_config(void)
{
    mag_fit_config_t cfg;
    mag_fit_config_default(&cfg);
    cfg.field_gate = false;
    return cfg;
}

static mag_fit_status_t fit_samples(mag_fit_t *fit, const int16_t (*m)[3], int n, int first,
                                    const mag_fit_config_t *cfg, mag_fit_result_t *res)
{
    mag_fit_init(fit);
    for (int i = 0; i < n; i++) {
        if (!mag_fit_add(fit, m[(first + i) % n])) {
            return MAG_FIT_ERR_STATE;
        }
    }
    return mag_fit_solve(fit, cfg, res);
}

/* |W (m - c)| / field with double arithmetic on the float result. */
static double rho_of(const mag_fit_result_t *r, const double m[3])
{
    double q = 0.0;
    for (int i = 0; i < 3; i++) {
        double x = 0.0;
        for (int k = 0; k < 3; k++) {
            x += (double)r->w[i][k] * (m[k] - (double)r->centre[k]);
        }
        q += x * x;
    }
    return sqrt(q) / (double)r->field;
}

static double det3(const double a[3][3])
{
    return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
           a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
           a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
}

/* ------------------------------------------------------------------------------ sums */

static void test_mag_fit_sums_match_monomials_in_documented_order(void)
{
    mag_fit_t fit;
    mag_fit_init(&fit);
    const int16_t m0[3] = { 100, 200, 300 };
    const int16_t m1[3] = { 102, 203, 305 };  /* d = (2, 3, 5) */
    CHECK(mag_fit_add(&fit, m0));
    CHECK(mag_fit_add(&fit, m1));
    CHECK_EQ_INT(mag_fit_count(&fit), 2);
    /* degree, then x exponent descending, then y exponent descending */
    unsigned slot = 0u;
    for (int deg = 1; deg <= 4; deg++) {
        for (int a = deg; a >= 0; a--) {
            for (int b = deg - a; b >= 0; b--) {
                const int c = deg - a - b;
                const long long want = (long long)(pow(2, a) * pow(3, b) * pow(5, c));
                CHECK_EQ_INT(fit.s[slot], want);
                slot++;
            }
        }
    }
    CHECK_EQ_INT(slot, MAG_FIT_NSUM);
}

static void test_mag_fit_add_refuses_samples_beyond_the_bound(void)
{
    mag_fit_t fit;
    mag_fit_init(&fit);
    const int16_t m0[3] = { -30000, 0, 30000 };
    CHECK(mag_fit_add(&fit, m0));
    const int16_t ok[3] = { -30000 + MAG_FIT_D_MAX, -MAG_FIT_D_MAX, 30000 };
    const int16_t bad_x[3] = { -30000 + MAG_FIT_D_MAX + 1, 0, 30000 };
    const int16_t bad_z[3] = { -30000, 0, 30000 - MAG_FIT_D_MAX - 1 };
    CHECK(mag_fit_add(&fit, ok));
    CHECK(!mag_fit_add(&fit, bad_x));
    CHECK(!mag_fit_add(&fit, bad_z));
    CHECK_EQ_INT(mag_fit_count(&fit), 2);
    CHECK_EQ_INT(fit.max[0], -30000 + MAG_FIT_D_MAX);  /* refused samples leave no trace */
    CHECK_EQ_INT(fit.min[2], 30000);
}

static void test_mag_fit_sums_stay_exact_at_n_max_and_d_max(void)
{
    /* One sample at -1000 and n_max - 1 at -1000 + 2047 on every axis: the largest sums the
     * bounds allow. UBSan would flag any signed overflow in the sums or the shift. */
    static mag_fit_t fit;
    mag_fit_init(&fit);
    const int16_t lo[3] = { -1000, -1000, -1000 };
    const int16_t hi[3] = { 1047, 1047, 1047 };
    CHECK(mag_fit_add(&fit, lo));
    for (uint32_t i = 1u; i < MAG_FIT_N_MAX; i++) {
        if (!mag_fit_add(&fit, hi)) {
            CHECK(false);
            break;
        }
    }
    CHECK_EQ_INT(mag_fit_count(&fit), MAG_FIT_N_MAX);
    CHECK(!mag_fit_add(&fit, hi));
    const int64_t nm = (int64_t)MAG_FIT_N_MAX - 1;
    CHECK_EQ_INT(fit.s[19], nm * 2047 * 2047 * 2047 * 2047);  /* x^4 */
    CHECK_EQ_INT(fit.s[33], nm * 2047 * 2047 * 2047 * 2047);  /* z^4 */

    /* the solve re-references the sums to floor((-1000 + 1047) / 2) = 23: d = -1023 or 1024 */
    mag_fit_config_t cfg = counts_config();
    cfg.min_coverage_pct = 0u;
    mag_fit_result_t res;
    CHECK_EQ_INT(mag_fit_solve(&fit, &cfg, &res), MAG_FIT_ERR_ILL);  /* two points */
    CHECK_EQ_INT(fit.ref[0], 23);
    CHECK_EQ_INT(fit.s[0], -1023 + nm * 1024);
    CHECK_EQ_INT(fit.s[9], -1023LL * 1023 * 1023 + nm * 1024 * 1024 * 1024);
    CHECK_EQ_INT(fit.s[19], 1023LL * 1023 * 1023 * 1023 + nm * 1024 * 1024 * 1024 * 1024);
    CHECK_EQ_INT(fit.s[26], 1023LL * 1023 * 1023 * 1023 + nm * 1024 * 1024 * 1024 * 1024);
}

/* ------------------------------------------------------------------------------ synthetic */

#define SYN_N 4000
static int16_t syn[SYN_N][3];

static void check_against_truth(const truth_t *t, const mag_fit_result_t *r, double tol_c,
                                double tol_w, double tol_r)
{
    double ec = 0.0;
    double ew = 0.0;
    for (int i = 0; i < 3; i++) {
        ec = fmax(ec, fabs((double)r->centre[i] - t->c[i]));
        for (int j = 0; j < 3; j++) {
            ew = fmax(ew, fabs((double)r->w[i][j] - t->w[i][j]));
        }
    }
    printf("  info: centre err %.4f counts, W err %.2e, field err %.4f counts, residual %.3f %%\n",
           ec, ew, fabs((double)r->field - t->r), (double)r->residual_pct);
    for (int i = 0; i < 3; i++) {
        CHECK_NEAR(r->centre[i], t->c[i], tol_c);
        for (int j = 0; j < 3; j++) {
            CHECK_NEAR(r->w[i][j], t->w[i][j], tol_w);
        }
    }
    CHECK_NEAR(r->field, t->r, tol_r);
}

static void test_mag_fit_recovers_exact_ellipsoid_to_rounding(void)
{
    truth_t t;
    truth_make(&t, 0.0);  /* only the int16 rounding (0.29 counts rms) */
    rng_state = 12345u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_t fit;
    mag_fit_result_t r;
    const mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);
    check_against_truth(&t, &r, 0.05, 2e-4, 0.05);
    CHECK(r.residual_pct < 0.1f);
    CHECK(r.coverage_pct == 100u);
    CHECK(r.spread_pct >= 95u);
    CHECK_EQ_INT(r.n, SYN_N);
}

static void test_mag_fit_recovers_noisy_ellipsoid(void)
{
    truth_t t;
    truth_make(&t, 4.0);  /* 1 % of the radius per axis */
    rng_state = 777u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_t fit;
    mag_fit_result_t r;
    const mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);
    check_against_truth(&t, &r, 0.6, 3e-3, 0.6);
    /* radial noise 4 / 400 = 1 %: the residual reports it */
    CHECK_NEAR(r.residual_pct, 1.0, 0.1);
}

static void test_mag_fit_result_does_not_depend_on_first_sample(void)
{
    truth_t t;
    truth_make(&t, 2.0);
    rng_state = 4242u;
    make_samples(&t, 0, SYN_N, syn);
    static mag_fit_t fa;
    static mag_fit_t fb;
    mag_fit_result_t ra;
    mag_fit_result_t rb;
    const mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fa, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &ra), MAG_FIT_OK);
    CHECK_EQ_INT(fit_samples(&fb, (const int16_t(*)[3])syn, SYN_N, 1777, &cfg, &rb), MAG_FIT_OK);
    /* the exact shift makes the sums, and so every float, identical */
    CHECK(memcmp(fa.ref, fb.ref, sizeof fa.ref) == 0);
    CHECK(memcmp(fa.s, fb.s, sizeof fa.s) == 0);
    CHECK(memcmp(ra.centre, rb.centre, sizeof ra.centre) == 0);
    CHECK(memcmp(ra.w, rb.w, sizeof ra.w) == 0);
    CHECK(ra.field == rb.field);
    CHECK(ra.residual_pct == rb.residual_pct);
    CHECK(ra.spread_pct == rb.spread_pct);
}

static void test_mag_fit_refit_after_more_samples_uses_all_of_them(void)
{
    /* A solve re-references the sums in place; adding afterwards and solving again must equal
     * one fit over everything. */
    truth_t t;
    truth_make(&t, 2.0);
    rng_state = 99u;
    make_samples(&t, 0, SYN_N, syn);
    static mag_fit_t fa;
    static mag_fit_t fb;
    mag_fit_result_t ra;
    mag_fit_result_t rb;
    const mag_fit_config_t cfg = counts_config();
    mag_fit_init(&fa);
    for (int i = 0; i < SYN_N / 2; i++) {
        CHECK(mag_fit_add(&fa, syn[i]));
    }
    CHECK_EQ_INT(mag_fit_solve(&fa, &cfg, &ra), MAG_FIT_OK);
    for (int i = SYN_N / 2; i < SYN_N; i++) {
        CHECK(mag_fit_add(&fa, syn[i]));
    }
    CHECK_EQ_INT(mag_fit_solve(&fa, &cfg, &ra), MAG_FIT_OK);
    CHECK_EQ_INT(fit_samples(&fb, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &rb), MAG_FIT_OK);
    CHECK(memcmp(ra.centre, rb.centre, sizeof ra.centre) == 0);
    CHECK(memcmp(ra.w, rb.w, sizeof ra.w) == 0);
    CHECK_EQ_INT(ra.n, SYN_N);
}

static void test_mag_fit_refuses_hemisphere_and_band_for_coverage(void)
{
    truth_t t;
    truth_make(&t, 2.0);
    const mag_fit_config_t cfg = counts_config();
    mag_fit_t fit;
    mag_fit_result_t r;
    rng_state = 5u;
    make_samples(&t, 1, SYN_N, syn);
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_COVERAGE);
    rng_state = 6u;
    make_samples(&t, 2, SYN_N, syn);
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_COVERAGE);
    /* the hemisphere still refused when only the bins gate is off: the spread gate sees it */
    mag_fit_config_t nobins = cfg;
    nobins.min_coverage_pct = 0u;
    rng_state = 5u;
    make_samples(&t, 1, SYN_N, syn);
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &nobins, &r),
                 MAG_FIT_ERR_COVERAGE);
}

static void test_mag_fit_refuses_degenerate_data_without_nan(void)
{
    mag_fit_config_t cfg = counts_config();
    mag_fit_t fit;
    mag_fit_result_t r;
    memset(&r, 0x55, sizeof r);
    const mag_fit_result_t sentinel = r;
    for (int i = 0; i < SYN_N; i++) {
        syn[i][0] = 321;
        syn[i][1] = -42;
        syn[i][2] = 7;
    }
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_COVERAGE);
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), 0);
    cfg.min_coverage_pct = 0u;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_ERR_ILL);

    truth_t t;
    truth_make(&t, 0.0);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            t.winv[i][j] = (i == j) ? 1.0 : 0.0;  /* a circle in the plane z = 510 */
        }
    }
    rng_state = 8u;
    make_samples(&t, 3, SYN_N, syn);
    cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_COVERAGE);
    cfg.min_coverage_pct = 0u;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_ERR_ILL);
    CHECK(memcmp(&r, &sentinel, sizeof r) == 0);  /* a refused fit writes no result */

    mag_fit_init(&fit);
    CHECK_EQ_INT(mag_fit_solve(&fit, &cfg, &r), MAG_FIT_ERR_SAMPLES);
}

static void test_mag_fit_recovers_ellipsoid_from_three_quarters_of_the_sphere(void)
{
    /* The min/max midpoint is then a quarter radius off the centre: the fit must not care
     * (this exercises gamma = 1 + c^T A c of the shifted origin). */
    truth_t t;
    truth_make(&t, 1.0);
    rng_state = 4321u;
    make_samples(&t, 4, SYN_N, syn);
    mag_fit_t fit;
    mag_fit_result_t r;
    const mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);
    check_against_truth(&t, &r, 0.5, 2e-3, 0.5);
    CHECK(r.spread_pct >= 50u && r.spread_pct <= 62u);  /* 3 var(u_z) = 1.5^2 / 4 = 56 % */
}

static void test_mag_fit_refuses_tilted_circle_as_ill_conditioned(void)
{
    /* A flat turn in a plane that is not an axis plane: z' = -(x' + y') up to rounding, so the
     * regressors are collinear without any column being small. */
    truth_t t;
    truth_make(&t, 0.0);
    rng_state = 9u;
    make_samples(&t, 5, SYN_N, syn);
    mag_fit_config_t cfg = counts_config();
    cfg.min_coverage_pct = 0u;
    mag_fit_t fit;
    mag_fit_result_t r;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_ERR_ILL);
}

static void test_mag_fit_coverage_bins_split_faces_at_a_quarter(void)
{
    /* min/max +-400 on every axis first, so the midpoint is the origin */
    mag_fit_t fit;
    mag_fit_init(&fit);
    const int16_t axes[6][3] = { { 400, 0, 0 }, { -400, 0, 0 }, { 0, 400, 0 },
                                 { 0, -400, 0 }, { 0, 0, 400 }, { 0, 0, -400 } };
    for (int i = 0; i < 6; i++) {
        CHECK(mag_fit_add(&fit, axes[i]));
    }
    /* The first sample saw a zero vector (no bin); the other five are face centres. */
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), (5 * 100 + 27) / 54);
    CHECK(mag_fit_add(&fit, axes[0]));
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), (6 * 100 + 27) / 54);
    const int16_t in_centre[3] = { 400, 99, -99 };   /* 99 / 400 < 1/4: the same cell */
    CHECK(mag_fit_add(&fit, in_centre));
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), (6 * 100 + 27) / 54);
    const int16_t off_centre[3] = { 400, 120, 0 };   /* 120 / 400 > 1/4: the next cell */
    CHECK(mag_fit_add(&fit, off_centre));
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), (7 * 100 + 27) / 54);
    const int16_t corner[3] = { -400, -399, 399 };   /* face -x, corner cell */
    CHECK(mag_fit_add(&fit, corner));
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), (8 * 100 + 27) / 54);

    /* every one of the 54 cells is reachable */
    truth_t t;
    truth_make(&t, 0.0);
    rng_state = 3u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_init(&fit);
    for (int i = 0; i < SYN_N; i++) {
        CHECK(mag_fit_add(&fit, syn[i]));
    }
    CHECK_EQ_INT(mag_fit_coverage_pct(&fit), 100);
}

static void test_mag_fit_refuses_noise_ball_by_residual(void)
{
    /* A static sensor: a noise blob has every direction but no shell. */
    mag_fit_config_t cfg = counts_config();
    mag_fit_t fit;
    mag_fit_result_t r;
    rng_state = 31u;
    for (int i = 0; i < SYN_N; i++) {
        for (int k = 0; k < 3; k++) {
            syn[i][k] = (int16_t)lround(200.0 + 30.0 * rng_gauss());
        }
    }
    const mag_fit_status_t st = fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r);
    CHECK(st == MAG_FIT_ERR_RESIDUAL || st == MAG_FIT_ERR_NOT_ELLIPSOID);
}

static void test_mag_fit_field_gate_uses_output_units(void)
{
    truth_t t;
    truth_make(&t, 1.0);
    rng_state = 17u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_config_t cfg;
    mag_fit_config_default(&cfg);
    mag_fit_t fit;
    mag_fit_result_t r;
    cfg.field_scale = 0.15f;  /* 400 counts = 60 uT */
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);
    cfg.max_field = 55.0f;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_FIELD);
    cfg.field_scale = 1.0f;  /* 400 "uT" */
    cfg.max_field = 100.0f;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_FIELD);
    cfg.max_residual_pct = 0.05f;  /* residual gate before the field gate */
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r),
                 MAG_FIT_ERR_RESIDUAL);
}

static void test_mag_fit_solve_runs_in_bounded_steps_and_refuses_samples_meanwhile(void)
{
    truth_t t;
    truth_make(&t, 1.0);
    rng_state = 23u;
    make_samples(&t, 0, SYN_N, syn);
    static mag_fit_t fit;
    mag_fit_init(&fit);
    for (int i = 0; i < SYN_N - 1; i++) {
        CHECK(mag_fit_add(&fit, syn[i]));
    }
    const mag_fit_config_t cfg = counts_config();
    static mag_fit_solver_t sv;
    mag_fit_solve_begin(&sv, &fit, &cfg);
    int steps = 0;
    mag_fit_status_t st;
    do {
        st = mag_fit_solve_step(&sv);
        steps++;
        CHECK(mag_fit_solve_result(&sv) == NULL || st == MAG_FIT_OK);
        if (st == MAG_FIT_BUSY) {
            CHECK(!mag_fit_add(&fit, syn[SYN_N - 1]));
        }
    } while (st == MAG_FIT_BUSY && steps < 1000);
    CHECK_EQ_INT(st, MAG_FIT_OK);
    CHECK(steps >= 20 && steps <= 80);
    printf("  info: solve took %d steps\n", steps);
    CHECK_EQ_INT(mag_fit_solve_step(&sv), MAG_FIT_OK);  /* the final status repeats */
    CHECK(mag_fit_solve_result(&sv) != NULL);
    CHECK_EQ_INT(mag_fit_solve_result(&sv)->n, SYN_N - 1);
    CHECK(mag_fit_add(&fit, syn[SYN_N - 1]));  /* accepted again once done */
    CHECK_EQ_INT(mag_fit_solve_step(NULL), MAG_FIT_ERR_STATE);
}

/* Solve the samples twice, with a solver apart and with one over the sums (mag_fit_area_t, the
 * firmware's layout): the same status and figures to the bit, and the area's sums spent. */
static void check_area_solve(const int16_t (*m)[3], int n, const mag_fit_config_t *cfg,
                             mag_fit_status_t want)
{
    static mag_fit_t fit;
    static mag_fit_solver_t sv;
    static mag_fit_area_t area;
    memset(&sv, 0x55, sizeof sv);    /* stale bytes must not matter */
    memset(&area, 0xAA, sizeof area);
    mag_fit_init(&fit);
    mag_fit_init(&area.fit);
    for (int i = 0; i < n; i++) {
        CHECK(mag_fit_add(&fit, m[i]));
        CHECK(mag_fit_add(&area.fit, m[i]));
    }
    const uint8_t cov = mag_fit_coverage_pct(&area.fit);
    const mag_fit_t head = area.fit;
    mag_fit_solve_begin(&sv, &fit, cfg);
    mag_fit_solve_begin(&area.solve.sv, &area.fit, cfg);
    mag_fit_status_t sa;
    mag_fit_status_t sb;
    int steps = 0;
    do {
        sa = mag_fit_solve_step(&sv);
        sb = mag_fit_solve_step(&area.solve.sv);
        CHECK_EQ_INT(sa, sb);  /* in step */
        steps++;
    } while (sa == MAG_FIT_BUSY && sb == MAG_FIT_BUSY && steps < 1000);
    CHECK_EQ_INT(sa, want);
    CHECK_EQ_INT(sb, want);
    const mag_fit_result_t *ra = mag_fit_solve_figures(&sv);
    const mag_fit_result_t *rb = mag_fit_solve_figures(&area.solve.sv);
    CHECK(memcmp(ra, rb, offsetof(mag_fit_result_t, n) + sizeof ra->n) == 0);
    CHECK((mag_fit_solve_result(&sv) == NULL) == (mag_fit_solve_result(&area.solve.sv) == NULL));
    /* the head of the area's fit is kept (ref moved to the centre as apart); the sums are
     * spent once read: refused until the next init, unless the begin refused */
    CHECK_EQ_INT(mag_fit_count(&area.fit), n);
    CHECK_EQ_INT(mag_fit_coverage_pct(&area.fit), cov);
    CHECK(memcmp(area.fit.ref, fit.ref, sizeof fit.ref) == 0);
    CHECK(memcmp(area.fit.min, head.min, sizeof head.min) == 0);
    CHECK(memcmp(area.fit.max, head.max, sizeof head.max) == 0);
    const bool read = steps > 1;
    CHECK(mag_fit_add(&fit, m[0]));    /* apart: the sums stay valid */
    CHECK(mag_fit_add(&area.fit, m[0]) == !read);
    mag_fit_init(&area.fit);
    CHECK(mag_fit_add(&area.fit, m[0]));
}

static void test_mag_fit_solve_over_the_sums_gives_the_same_bits(void)
{
    truth_t t;
    mag_fit_config_t cfg = counts_config();
    truth_make(&t, 2.0);
    rng_state = 4242u;
    make_samples(&t, 0, SYN_N, syn);
    check_area_solve((const int16_t(*)[3])syn, SYN_N, &cfg, MAG_FIT_OK);
    /* with a frame change (the firmware's solve) */
    const float sc[3] = { 0.15f * 1.17f, 0.15f * 1.18f, 0.15f * 1.13f };
    const float t1[3][3] = { { 0.0f, sc[1], 0.0f }, { -sc[0], 0.0f, 0.0f }, { 0.0f, 0.0f, sc[2] } };
    mag_fit_config_t framed;
    mag_fit_config_default(&framed);
    framed.frame = t1;
    framed.max_field = 1000.0f;
    check_area_solve((const int16_t(*)[3])syn, SYN_N, &framed, MAG_FIT_OK);
    /* three quarters of a sphere: the shift moves the sums far */
    truth_make(&t, 1.0);
    rng_state = 4321u;
    make_samples(&t, 4, SYN_N, syn);
    check_area_solve((const int16_t(*)[3])syn, SYN_N, &cfg, MAG_FIT_OK);
    /* refusals: by the spread, in the Cholesky, at the begin */
    truth_make(&t, 2.0);
    rng_state = 5u;
    make_samples(&t, 1, SYN_N, syn);
    mag_fit_config_t nobins = cfg;
    nobins.min_coverage_pct = 0u;
    check_area_solve((const int16_t(*)[3])syn, SYN_N, &nobins, MAG_FIT_ERR_COVERAGE);
    truth_make(&t, 0.0);
    rng_state = 9u;
    make_samples(&t, 5, SYN_N, syn);
    check_area_solve((const int16_t(*)[3])syn, SYN_N, &nobins, MAG_FIT_ERR_ILL);
    check_area_solve((const int16_t(*)[3])syn, 100, &cfg, MAG_FIT_ERR_SAMPLES);
}

static void test_mag_fit_transform_to_body_frame_keeps_calibrated_magnitudes(void)
{
    truth_t t;
    truth_make(&t, 2.0);
    rng_state = 71u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_t fit;
    mag_fit_result_t r;
    const mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);

    /* AK8963 to body (y, -x, z) with per-axis uT per count (ASA-adjusted) */
    const float sc[3] = { 0.15f * 1.17f, 0.15f * 1.18f, 0.15f * 1.13f };
    const float t1[3][3] = { { 0.0f, sc[1], 0.0f }, { -sc[0], 0.0f, 0.0f }, { 0.0f, 0.0f, sc[2] } };
    mag_fit_result_t b;
    CHECK(mag_fit_transform(&r, t1, &b));
    const double detw = det3((const double[3][3]){
        { b.w[0][0], b.w[0][1], b.w[0][2] },
        { b.w[1][0], b.w[1][1], b.w[1][2] },
        { b.w[2][0], b.w[2][1], b.w[2][2] } });
    CHECK_NEAR(detw, 1.0, 1e-5);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            CHECK_NEAR(b.w[i][j], b.w[j][i], 1e-6);
        }
    }
    CHECK_NEAR(b.field / r.field, cbrt((double)sc[0] * (double)sc[1] * (double)sc[2]), 1e-5);
    CHECK_EQ_INT(b.coverage_pct, r.coverage_pct);
    CHECK(b.residual_pct == r.residual_pct);
    double worst = 0.0;
    for (int i = 0; i < SYN_N; i += 7) {
        const double m[3] = { syn[i][0], syn[i][1], syn[i][2] };
        double y[3];
        for (int a = 0; a < 3; a++) {
            y[a] = 0.0;
            for (int k = 0; k < 3; k++) {
                y[a] += (double)t1[a][k] * m[k];
            }
        }
        const double d = fabs(rho_of(&b, y) - rho_of(&r, m));
        worst = (d > worst) ? d : worst;
    }
    CHECK(worst < 2e-5);

    /* a uniform scale: the calibrated vectors themselves turn with the frame */
    const float t2[3][3] = { { 0.0f, 0.2f, 0.0f }, { -0.2f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.2f } };
    CHECK(mag_fit_transform(&r, t2, &b));
    worst = 0.0;
    for (int i = 0; i < SYN_N; i += 7) {
        const float m[3] = { syn[i][0], syn[i][1], syn[i][2] };
        float y[3];
        for (int a = 0; a < 3; a++) {
            y[a] = t2[a][0] * m[0] + t2[a][1] * m[1] + t2[a][2] * m[2];
        }
        float cx[3];
        float cy[3];
        mag_fit_apply(&r, m, cx);
        mag_fit_apply(&b, y, cy);
        for (int a = 0; a < 3; a++) {
            /* W_y = P W P^T for T = 0.2 P, so W_y (T m - T c) = T W (m - c) */
            const double want = t2[a][0] * cx[0] + t2[a][1] * cx[1] + t2[a][2] * cx[2];
            const double d = fabs((double)cy[a] - want) / (double)b.field;
            worst = (d > worst) ? d : worst;
        }
    }
    CHECK(worst < 1e-5);

    const float sing[3][3] = { { 1.0f, 0.0f, 0.0f }, { 2.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 1.0f } };
    const mag_fit_result_t kept = b;
    CHECK(!mag_fit_transform(&r, sing, &b));
    mag_fit_result_t bad = r;
    memset(bad.w, 0, sizeof bad.w);  /* det W = 0: not a fit */
    CHECK(!mag_fit_transform(&bad, t1, &b));
    bad = r;
    bad.field = 0.0f;
    CHECK(!mag_fit_transform(&bad, t1, &b));
    CHECK(memcmp(&b, &kept, sizeof b) == 0);  /* refusals leave out untouched */
}

static void check_frame_solve(const mag_fit_result_t *want, const mag_fit_result_t *got)
{
    const double f = (double)want->field;
    CHECK_NEAR((double)got->field / f, 1.0, 1e-5);
    for (int i = 0; i < 3; i++) {
        CHECK_NEAR((double)got->centre[i] / f, (double)want->centre[i] / f, 1e-5);
        for (int j = 0; j < 3; j++) {
            CHECK_NEAR(got->w[i][j], want->w[i][j], 2e-5);
        }
    }
    CHECK(got->residual_pct == want->residual_pct);
    CHECK_EQ_INT(got->spread_pct, want->spread_pct);
    CHECK_EQ_INT(got->coverage_pct, want->coverage_pct);
    CHECK_EQ_INT(got->n, want->n);
}

static void test_mag_fit_solve_in_frame_equals_solve_then_transform(void)
{
    truth_t t;
    truth_make(&t, 2.0);
    rng_state = 73u;
    make_samples(&t, 0, SYN_N, syn);
    mag_fit_t fit;
    mag_fit_result_t r;
    mag_fit_result_t b;
    mag_fit_result_t y;
    mag_fit_config_t cfg = counts_config();
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &r), MAG_FIT_OK);

    /* the identity frame is the no-frame path, to the bit */
    const float id[3][3] = { { 1.0f, 0.0f, 0.0f }, { 0.0f, 1.0f, 0.0f }, { 0.0f, 0.0f, 1.0f } };
    cfg.frame = id;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &y), MAG_FIT_OK);
    CHECK(memcmp(&y, &r, sizeof y) == 0);

    /* the board's: AK8963 to body (y, -x, z), d_i = (ASA_i + 128) 4912 / 32760 / 256 uT */
    const uint8_t asa[3] = { 176u, 178u, 165u };
    float d[3];
    for (int i = 0; i < 3; i++) {
        d[i] = ((float)asa[i] + 128.0f) * (4912.0f / 32760.0f / 256.0f);
    }
    const float t1[3][3] = { { 0.0f, d[1], 0.0f }, { -d[0], 0.0f, 0.0f }, { 0.0f, 0.0f, d[2] } };
    CHECK(mag_fit_transform(&r, t1, &b));
    cfg.frame = t1;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &y), MAG_FIT_OK);
    check_frame_solve(&b, &y);

    /* a general frame: shear, mixed scales, negative determinant */
    const float t2[3][3] = { { 0.3f, 0.05f, -0.02f }, { 0.01f, -0.2f, 0.04f },
                             { -0.03f, 0.02f, 0.25f } };
    CHECK(mag_fit_transform(&r, t2, &b));
    cfg.frame = t2;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &y), MAG_FIT_OK);
    check_frame_solve(&b, &y);

    /* a singular frame is refused */
    const float sing[3][3] = { { 1.0f, 0.0f, 0.0f }, { 2.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 1.0f } };
    cfg.frame = sing;
    CHECK_EQ_INT(fit_samples(&fit, (const int16_t(*)[3])syn, SYN_N, 0, &cfg, &y), MAG_FIT_ERR_ILL);
}

static void test_mag_fit_minmax_reports_axis_midpoints_and_scales(void)
{
    mag_fit_t fit;
    mag_fit_init(&fit);
    const int16_t pts[6][3] = { { 110, 0, 0 }, { -90, 0, 0 }, { 10, 60, 0 },
                                { 10, -40, 0 }, { 10, 10, 330 }, { 10, 10, 30 } };
    for (int i = 0; i < 6; i++) {
        CHECK(mag_fit_add(&fit, pts[i]));
    }
    float off[3];
    float sc[3];
    CHECK(mag_fit_minmax(&fit, off, sc));
    CHECK_NEAR(off[0], 10.0, 1e-6);
    CHECK_NEAR(off[1], 10.0, 1e-6);
    CHECK_NEAR(off[2], 165.0, 1e-6);
    /* half-ranges 100, 50, 165: mean 105 */
    CHECK_NEAR(sc[0], 1.05, 1e-6);
    CHECK_NEAR(sc[1], 2.1, 1e-6);
    CHECK_NEAR(sc[2], 105.0 / 165.0, 1e-6);
    mag_fit_init(&fit);
    CHECK(!mag_fit_minmax(&fit, off, sc));
}

/* ------------------------------------------------------------------------------ real data */

typedef struct {
    double (*v)[3];
    int n;
} rows_t;

/* Read columns c0..c0+2 of a CSV after @p skip lines; rows [first, last) of the data. */
static bool read_csv(const char *path, int skip, int c0, int first, int last, rows_t *out)
{
    FILE *fp = fopen(path, "r");
    out->v = NULL;
    out->n = 0;
    if (fp == NULL) {
        printf("  cannot open %s (the datasets must be at %s)\n", path, DATA_DIR);
        return false;
    }
    int cap = 0;
    int line = 0;
    int row = 0;
    char buf[512];
    bool ok = true;
    while (fgets(buf, sizeof buf, fp) != NULL) {
        if (line++ < skip) {
            continue;
        }
        double f[8];
        int nf = 0;
        char *p = buf;
        while (nf < 8) {
            char *e;
            f[nf] = strtod(p, &e);
            if (e == p) {
                break;
            }
            nf++;
            p = e;
            while (*p == ' ' || *p == ',') {
                p++;
            }
        }
        if (nf < c0 + 3) {
            ok = false;
            break;
        }
        if (row >= first && (last < 0 || row < last)) {
            if (out->n == cap) {
                cap = cap ? 2 * cap : 4096;
                out->v = realloc(out->v, (size_t)cap * sizeof *out->v);
            }
            for (int k = 0; k < 3; k++) {
                out->v[out->n][k] = f[c0 + k];
            }
            out->n++;
        }
        row++;
    }
    fclose(fp);
    return ok && out->n > 0;
}

/* The host tool's conversion: per axis, counts = round((v - mid) / unit) with unit = the largest
 * range / 2000, so the radius is about 1000 counts and |m - ref| <= 2047. */
typedef struct {
    double mid[3];
    double unit;
} scaling_t;

static scaling_t scaling_of(const rows_t *d)
{
    scaling_t s;
    double lo[3];
    double hi[3];
    for (int k = 0; k < 3; k++) {
        lo[k] = hi[k] = d->v[0][k];
    }
    for (int i = 0; i < d->n; i++) {
        for (int k = 0; k < 3; k++) {
            lo[k] = fmin(lo[k], d->v[i][k]);
            hi[k] = fmax(hi[k], d->v[i][k]);
        }
    }
    double range = 0.0;
    for (int k = 0; k < 3; k++) {
        s.mid[k] = 0.5 * (lo[k] + hi[k]);
        range = fmax(range, hi[k] - lo[k]);
    }
    s.unit = range / 2000.0;
    return s;
}

static void to_counts(const scaling_t *s, const double v[3], int16_t m[3])
{
    for (int k = 0; k < 3; k++) {
        m[k] = (int16_t)lround((v[k] - s->mid[k]) / s->unit);
    }
}

/* Fit rows, filtered by keep (NULL = all); the result is converted back to input units. */
static mag_fit_status_t fit_rows(const rows_t *d, const scaling_t *s, const mag_fit_config_t *cfg,
                                 bool (*keep)(const double v[3]), mag_fit_result_t *r)
{
    static mag_fit_t fit;
    mag_fit_init(&fit);
    for (int i = 0; i < d->n; i++) {
        if (keep != NULL && !keep(d->v[i])) {
            continue;
        }
        int16_t m[3];
        to_counts(s, d->v[i], m);
        if (!mag_fit_add(&fit, m)) {
            return MAG_FIT_ERR_STATE;
        }
    }
    const mag_fit_status_t st = mag_fit_solve(&fit, cfg, r);
    if (st == MAG_FIT_OK) {
        for (int k = 0; k < 3; k++) {
            r->centre[k] = (float)(s->mid[k] + s->unit * (double)r->centre[k]);
        }
        r->field = (float)(s->unit * (double)r->field);
    }
    return st;
}

typedef struct {
    double a[3][3];
    double b[3];
} affine_t;

/* Spread (std / mean) of |A m + B|, or of |W (m - c)| for a fit. */
static double spread_affine(const rows_t *d, const affine_t *m)
{
    double s1 = 0.0;
    double s2 = 0.0;
    for (int i = 0; i < d->n; i++) {
        double q = 0.0;
        for (int a = 0; a < 3; a++) {
            double x = m->b[a];
            for (int k = 0; k < 3; k++) {
                x += m->a[a][k] * d->v[i][k];
            }
            q += x * x;
        }
        s1 += sqrt(q);
        s2 += q;
    }
    const double mean = s1 / d->n;
    return sqrt(s2 / d->n - mean * mean) / mean;
}

static affine_t affine_of_fit(const mag_fit_result_t *r)
{
    affine_t m;
    for (int a = 0; a < 3; a++) {
        m.b[a] = 0.0;
        for (int k = 0; k < 3; k++) {
            m.a[a][k] = (double)r->w[a][k] / (double)r->field;
            m.b[a] -= m.a[a][k] * (double)r->centre[k];
        }
    }
    return m;
}

typedef struct {
    double centre_pct;
    double shape_pct;
    double spread_ratio;
    double spread_ours;
    double spread_ref;
} agreement_t;

static agreement_t compare_with_reference(const rows_t *d, const mag_fit_result_t *r,
                                          const affine_t *ref)
{
    agreement_t g;
    double ata[3][3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            ata[i][j] = 0.0;
            for (int k = 0; k < 3; k++) {
                ata[i][j] += ref->a[k][i] * ref->a[k][j];
            }
        }
    }
    /* c_ref = -A^-1 B by Cramer's rule */
    const double det = det3(ref->a);
    double cref[3];
    for (int col = 0; col < 3; col++) {
        double m[3][3];
        memcpy(m, ref->a, sizeof m);
        for (int i = 0; i < 3; i++) {
            m[i][col] = -ref->b[i];
        }
        cref[col] = det3(m) / det;
    }
    const double rref = pow(det3(ata), -1.0 / 6.0);
    double dc = 0.0;
    for (int k = 0; k < 3; k++) {
        dc += pow((double)r->centre[k] - cref[k], 2);
    }
    g.centre_pct = 100.0 * sqrt(dc) / rref;
    const affine_t ours = affine_of_fit(r);
    double big = 0.0;
    double diff = 0.0;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            double s = 0.0;
            for (int k = 0; k < 3; k++) {
                s += ours.a[k][i] * ours.a[k][j];
            }
            big = fmax(big, fabs(ata[i][j]));
            diff = fmax(diff, fabs(s - ata[i][j]));
        }
    }
    g.shape_pct = 100.0 * diff / big;
    g.spread_ours = spread_affine(d, &ours);
    g.spread_ref = spread_affine(d, ref);
    g.spread_ratio = g.spread_ours / g.spread_ref;
    return g;
}

/* README "Published reference results" (2): the upstream README's example output, which the
 * dataset README attributes to filtered_raw_data.csv (rms 0.029026 there against 0.039725). */
static const affine_t DORVEAUX_FILTERED = {
    { { 9.23963302e-04, -2.28276038e-05, -1.26491570e-05 },
      { -3.26463689e-05, 1.39419601e-03, -8.31640876e-05 },
      { 9.24662679e-07, 5.04342440e-05, 6.25530654e-04 } },
    { -5.6742573, 0.1399525, -2.19375634 }
};

/* README (1): paramters_mag.csv, produced from noisy_raw_data.csv; read from the file. */
static bool read_dorveaux_noisy(affine_t *m)
{
    FILE *fp = fopen(DATA_DIR "qmc5883l-dorveaux/paramters_mag.csv", "r");
    if (fp == NULL) {
        return false;
    }
    double p[12];
    int got = 0;
    while (got < 12 && fscanf(fp, "%lf", &p[got]) == 1) {
        got++;
    }
    fclose(fp);
    for (int i = 0; i < 9; i++) {
        m->a[i / 3][i % 3] = p[i];
    }
    for (int i = 0; i < 3; i++) {
        m->b[i] = p[9 + i];
    }
    return got == 12;
}

static void check_dorveaux(const char *file, const affine_t *ref, double tol_centre_pct,
                           double tol_shape_pct)
{
    rows_t d;
    char path[256];
    snprintf(path, sizeof path, DATA_DIR "qmc5883l-dorveaux/%s", file);
    CHECK(read_csv(path, 3, 0, 3000, -1, &d));  /* rows 3000 onwards, as upstream fitted */
    if (d.n == 0) {
        return;
    }
    CHECK(d.n > 19000);
    const scaling_t s = scaling_of(&d);
    mag_fit_config_t cfg = counts_config();  /* raw QMC5883L counts: no field gate */
    mag_fit_result_t r;
    CHECK_EQ_INT(fit_rows(&d, &s, &cfg, NULL, &r), MAG_FIT_OK);
    const agreement_t g = compare_with_reference(&d, &r, ref);
    printf("  info: %s n=%d centre (%.2f %.2f %.2f) field %.2f: centre err %.3f %% of R, "
           "A^T A err %.3f %%, spread %.3f %% vs published %.3f %% (ratio %.4f), residual %.2f %%, "
           "coverage %u %%, spread %u %%\n", file, d.n, (double)r.centre[0], (double)r.centre[1],
           (double)r.centre[2], (double)r.field, g.centre_pct, g.shape_pct,
           100.0 * g.spread_ours, 100.0 * g.spread_ref, g.spread_ratio, (double)r.residual_pct,
           r.coverage_pct, r.spread_pct);
    CHECK(g.centre_pct < tol_centre_pct);
    CHECK(g.shape_pct < tol_shape_pct);
    CHECK(g.spread_ratio <= 1.1);
    free(d.v);
}

static void test_mag_fit_dorveaux_filtered_log_matches_published_fit(void)
{
    check_dorveaux("filtered_raw_data.csv", &DORVEAUX_FILTERED, 0.5, 1.0);
}

static void test_mag_fit_dorveaux_noisy_log_matches_published_fit(void)
{
    affine_t ref;
    CHECK(read_dorveaux_noisy(&ref));
    check_dorveaux("noisy_raw_data.csv", &ref, 1.0, 2.0);
}

static void test_mag_fit_dorveaux_static_lead_in_is_refused(void)
{
    rows_t d;
    CHECK(read_csv(DATA_DIR "qmc5883l-dorveaux/filtered_raw_data.csv", 3, 0, 0, 3000, &d));
    if (d.n == 0) {
        return;
    }
    CHECK_EQ_INT(d.n, 3000);
    const scaling_t s = scaling_of(&d);
    const mag_fit_config_t cfg = counts_config();
    mag_fit_result_t r;
    const mag_fit_status_t st = fit_rows(&d, &s, &cfg, NULL, &r);
    printf("  info: static 60 s refused with %d\n", (int)st);
    CHECK(st == MAG_FIT_ERR_COVERAGE || st == MAG_FIT_ERR_RESIDUAL ||
          st == MAG_FIT_ERR_NOT_ELLIPSOID);
    free(d.v);
}

/* Samples whose direction (under the published calibration) has a positive z. */
static bool upper_hemisphere(const double v[3])
{
    double z = DORVEAUX_FILTERED.b[2];
    for (int k = 0; k < 3; k++) {
        z += DORVEAUX_FILTERED.a[2][k] * v[k];
    }
    return z > 0.0;
}

static void test_mag_fit_dorveaux_one_hemisphere_is_refused_for_coverage(void)
{
    rows_t d;
    CHECK(read_csv(DATA_DIR "qmc5883l-dorveaux/filtered_raw_data.csv", 3, 0, 3000, -1, &d));
    if (d.n == 0) {
        return;
    }
    const scaling_t s = scaling_of(&d);
    const mag_fit_config_t cfg = counts_config();
    mag_fit_result_t r;
    CHECK_EQ_INT(fit_rows(&d, &s, &cfg, upper_hemisphere, &r), MAG_FIT_ERR_COVERAGE);
    free(d.v);
}

static void test_mag_fit_ck_explorer_magnetometer_is_calibrated(void)
{
    /* No published result: check acceptance, a small residual, and that the calibrated magnitude
     * spreads far less than the raw one about its mean (15.5 % per the README). */
    rows_t d;
    CHECK(read_csv(DATA_DIR "ck-explorer-accmag/acc_mag_log.csv", 1, 3, 0, -1, &d));
    if (d.n == 0) {
        return;
    }
    CHECK_EQ_INT(d.n, 12000);
    const scaling_t s = scaling_of(&d);
    mag_fit_config_t cfg;
    mag_fit_config_default(&cfg);
    cfg.field_scale = 1.0f;  /* the result is converted to gauss: gate 0.2 .. 0.7 G */
    cfg.min_field = 0.2f / (float)s.unit;
    cfg.max_field = 0.7f / (float)s.unit;
    mag_fit_result_t r;
    CHECK_EQ_INT(fit_rows(&d, &s, &cfg, NULL, &r), MAG_FIT_OK);
    double mean[3] = { 0.0, 0.0, 0.0 };
    for (int i = 0; i < d.n; i++) {
        for (int k = 0; k < 3; k++) {
            mean[k] += d.v[i][k] / d.n;
        }
    }
    affine_t raw = { { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } }, { -mean[0], -mean[1], -mean[2] } };
    const double sr = spread_affine(&d, &raw);
    const affine_t ours = affine_of_fit(&r);
    const double sc = spread_affine(&d, &ours);
    printf("  info: ck-explorer n=%d centre (%.4f %.4f %.4f) G, field %.4f G, residual %.2f %%, "
           "spread raw %.2f %% -> %.2f %%, coverage %u %%, spread %u %%\n", d.n,
           (double)r.centre[0], (double)r.centre[1], (double)r.centre[2], (double)r.field,
           (double)r.residual_pct, 100.0 * sr, 100.0 * sc, r.coverage_pct, r.spread_pct);
    CHECK(r.residual_pct < 3.0f);
    CHECK(sc < 0.2 * sr);
    free(d.v);
}

int main(void)
{
    RUN(test_mag_fit_sums_match_monomials_in_documented_order);
    RUN(test_mag_fit_add_refuses_samples_beyond_the_bound);
    RUN(test_mag_fit_sums_stay_exact_at_n_max_and_d_max);
    RUN(test_mag_fit_recovers_exact_ellipsoid_to_rounding);
    RUN(test_mag_fit_recovers_noisy_ellipsoid);
    RUN(test_mag_fit_result_does_not_depend_on_first_sample);
    RUN(test_mag_fit_refit_after_more_samples_uses_all_of_them);
    RUN(test_mag_fit_refuses_hemisphere_and_band_for_coverage);
    RUN(test_mag_fit_refuses_degenerate_data_without_nan);
    RUN(test_mag_fit_recovers_ellipsoid_from_three_quarters_of_the_sphere);
    RUN(test_mag_fit_refuses_tilted_circle_as_ill_conditioned);
    RUN(test_mag_fit_coverage_bins_split_faces_at_a_quarter);
    RUN(test_mag_fit_refuses_noise_ball_by_residual);
    RUN(test_mag_fit_field_gate_uses_output_units);
    RUN(test_mag_fit_solve_runs_in_bounded_steps_and_refuses_samples_meanwhile);
    RUN(test_mag_fit_solve_over_the_sums_gives_the_same_bits);
    RUN(test_mag_fit_transform_to_body_frame_keeps_calibrated_magnitudes);
    RUN(test_mag_fit_solve_in_frame_equals_solve_then_transform);
    RUN(test_mag_fit_minmax_reports_axis_midpoints_and_scales);
    RUN(test_mag_fit_dorveaux_filtered_log_matches_published_fit);
    RUN(test_mag_fit_dorveaux_noisy_log_matches_published_fit);
    RUN(test_mag_fit_dorveaux_static_lead_in_is_refused);
    RUN(test_mag_fit_dorveaux_one_hemisphere_is_refused_for_coverage);
    RUN(test_mag_fit_ck_explorer_magnetometer_is_calibrated);
    return unit_summary();
}
