/**
 * @file test_fusion.c
 * @brief Attitude filter: synthetic scenarios with exact truth, robustness, and BROAD replay.
 *
 * Truth is simulated in double: q(body -> NED), specific force f = R^T (a - g) with
 * g = (0, 0, +9.80665) in NED, field m = R^T (20, 0, 45) uT (dip 66 deg, north along +x).
 */
#include <stdint.h>
#include <stdlib.h>

#include "fusion.h"
#include "sensor_angles.h"
#include "unit.h"

#define G 9.80665
#define RATE_HZ 100.0
#define RECOVERY_S ((double)FUSION_RECOVERY_S)
#define D2R (M_PI / 180.0)

static const double k_field[3] = { 20.0, 0.0, 45.0 };

typedef struct {
    double w, x, y, z;
} quat_t;

static quat_t qmul(quat_t a, quat_t b)
{
    quat_t r = {
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
    };
    return r;
}

static quat_t qconj(quat_t a)
{
    quat_t r = { a.w, -a.x, -a.y, -a.z };
    return r;
}

/* aerospace ZYX */
static quat_t q_euler(double roll_deg, double pitch_deg, double yaw_deg)
{
    double cr = cos(roll_deg * D2R / 2), sr = sin(roll_deg * D2R / 2);
    double cp = cos(pitch_deg * D2R / 2), sp = sin(pitch_deg * D2R / 2);
    double cy = cos(yaw_deg * D2R / 2), sy = sin(yaw_deg * D2R / 2);
    quat_t r = {
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    };
    return r;
}

/* body-fixed rotation by angle about a unit axis */
static quat_t q_axis(const double ax[3], double angle_rad)
{
    double s = sin(angle_rad / 2);
    quat_t r = { cos(angle_rad / 2), ax[0] * s, ax[1] * s, ax[2] * s };
    return r;
}

/* v_body = R^T v_earth */
static void to_body(quat_t q, const double ve[3], double vb[3])
{
    quat_t v = { 0.0, ve[0], ve[1], ve[2] };
    quat_t r = qmul(qmul(qconj(q), v), q);
    vb[0] = r.x;
    vb[1] = r.y;
    vb[2] = r.z;
}

/* the estimate as a unit quaternion (between corrections the filter's own q drifts slightly) */
static quat_t est_q(const fusion_t *f)
{
    const double w = f->q[0], x = f->q[1], y = f->q[2], z = f->q[3];
    const double n = sqrt(w * w + x * x + y * y + z * z);
    quat_t r = { w / n, x / n, y / n, z / n };
    return r;
}

/* total angle of q_est (x) q_true^-1, degrees */
static double q_err_deg(quat_t est, quat_t truth)
{
    quat_t e = qmul(est, qconj(truth));
    double v = sqrt(e.x * e.x + e.y * e.y + e.z * e.z);
    return 2.0 * atan2(v, fabs(e.w)) / D2R;
}

/* tilt error: angle between estimated and true down axes in the body, degrees */
static double tilt_err_deg(quat_t est, quat_t truth)
{
    static const double down[3] = { 0.0, 0.0, 1.0 };
    double a[3], b[3];
    to_body(est, down, a);
    to_body(truth, down, b);
    double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    double cx = a[1] * b[2] - a[2] * b[1], cy = a[2] * b[0] - a[0] * b[2],
           cz = a[0] * b[1] - a[1] * b[0];
    return atan2(sqrt(cx * cx + cy * cy + cz * cz), c) / D2R;
}

/* heading error (about earth down) of q_est (x) q_true^-1, degrees */
static double head_err_deg(quat_t est, quat_t truth)
{
    quat_t e = qmul(est, qconj(truth));
    return 2.0 * atan(fabs(e.z / (fabs(e.w) > 1e-12 ? e.w : 1e-12))) / D2R;
}

/* perfect sensors for attitude q, body rate w_body (rad/s), earth linear acceleration a */
static void sensors(quat_t q, const double w_rad[3], const double a_earth[3],
                    const double mag_offset[3], float gyr[3], float acc[3], float mag[3])
{
    double fe[3] = { a_earth[0], a_earth[1], a_earth[2] - G };
    double fb[3], mb[3];
    to_body(q, fe, fb);
    to_body(q, k_field, mb);
    for (int i = 0; i < 3; i++) {
        gyr[i] = (float)(w_rad[i] / D2R);
        acc[i] = (float)fb[i];
        mag[i] = (float)(mb[i] + mag_offset[i]);
    }
}

static const double k_zero[3] = { 0.0, 0.0, 0.0 };

/* run a still scenario for t seconds; return the final error */
static double run_still(fusion_t *f, quat_t q, double t_s, const double gyro_bias_dps[3])
{
    double w[3] = { gyro_bias_dps[0] * D2R, gyro_bias_dps[1] * D2R, gyro_bias_dps[2] * D2R };
    float g[3], a[3], m[3];
    sensors(q, w, k_zero, k_zero, g, a, m);
    long n = (long)(t_s * RATE_HZ);
    for (long i = 0; i < n; i++) {
        fusion_update(f, g, a, m, (float)(1.0 / RATE_HZ));
    }
    return q_err_deg(est_q(f), q);
}

/* The thresholds fusion_init() copies from flash equal the settings they are made of (one,
 * sin(FUSION_ACC_REJECT_DEG), is written out in fusion.c). */
static void test_init_thresholds_follow_the_settings(void)
{
    fusion_t f;
    fusion_init(&f);
    const double lo = (double)FUSION_GRAVITY_MPS2 - (double)FUSION_ACC_REJECT_MPS2;
    const double hi = (double)FUSION_GRAVITY_MPS2 + (double)FUSION_ACC_REJECT_MPS2;
    const double s = sin((double)FUSION_ACC_REJECT_DEG * M_PI / 180.0);
    const double w = (double)FUSION_STILL_DPS * M_PI / 180.0;
    CHECK_NEAR(f.g_lo2, lo * lo, 1e-5);
    CHECK_NEAR(f.g_hi2, hi * hi, 1e-5);
    CHECK_NEAR(f.tilt_sin2, 0.25 * s * s, 1e-9);
    CHECK_NEAR(f.still2, w * w, 1e-9);
    CHECK_NEAR(f.mag_reject_ut, (double)FUSION_MAG_REJECT_UT, 0.0);
}

static void test_static_orientations(void)
{
    static const double att[][3] = {
        { 0, 0, 0 }, { 35, 0, 10 }, { 0, -35, 359.5 }, { -30, 30, 0.5 }, { 20, 35, 180 },
        { -35, -20, 270 }, { 170, 10, 45 }, { 0, 0, 359.9 },
    };
    double worst = 0.0;
    for (unsigned k = 0; k < sizeof att / sizeof att[0]; k++) {
        fusion_t f;
        fusion_init(&f);
        quat_t q = q_euler(att[k][0], att[k][1], att[k][2]);
        double e = run_still(&f, q, 3.0, k_zero);
        worst = e > worst ? e : worst;
        CHECK_NEAR(e, 0.0, 0.1);
        float r, p, y;
        fusion_euler(&f, &r, &p, &y);
        double dy = fmod((double)y - att[k][2] + 540.0, 360.0) - 180.0;
        CHECK_NEAR(r, att[k][0], 0.1);
        CHECK_NEAR(p, att[k][1], 0.1);
        CHECK_NEAR(dy, 0.0, 0.1);
        CHECK(y >= 0.0f && y < 360.0f);
    }
    printf("# static: worst error after 3 s %.4f deg (8 attitudes, tilt <= 35, yaw across 0)\n",
           worst);
}

/* rotate at a constant body rate, optionally with the filter tracking; returns max error */
static double run_rotation(fusion_t *f, quat_t *q, const double axis[3], double rate_dps,
                           double t_s, double *max_tilt, float *prev_yaw, double *max_yaw_step)
{
    double w[3] = { axis[0] * rate_dps * D2R, axis[1] * rate_dps * D2R, axis[2] * rate_dps * D2R };
    quat_t step = q_axis(axis, rate_dps * D2R / RATE_HZ);
    long n = (long)(t_s * RATE_HZ);
    double worst = 0.0;
    for (long i = 0; i < n; i++) {
        float g[3], a[3], m[3];
        /* accel/mag at the end of the interval, gyro = exact constant rate */
        quat_t qe = qmul(*q, step);
        sensors(qe, w, k_zero, k_zero, g, a, m);
        fusion_update(f, g, a, m, (float)(1.0 / RATE_HZ));
        *q = qe;
        double e = q_err_deg(est_q(f), *q);
        worst = e > worst ? e : worst;
        if (max_tilt != NULL) {
            double t = tilt_err_deg(est_q(f), *q);
            *max_tilt = t > *max_tilt ? t : *max_tilt;
        }
        CHECK(f->q[0] == f->q[0]);
        if (prev_yaw != NULL) {
            float r, p, y;
            fusion_euler(f, &r, &p, &y);
            double d = fabs(fmod((double)y - (double)*prev_yaw + 540.0, 360.0) - 180.0);
            *max_yaw_step = d > *max_yaw_step ? d : *max_yaw_step;
            *prev_yaw = y;
        }
    }
    return worst;
}

static void test_constant_rotation(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(20, -10, 300);
    (void)run_still(&f, q, 3.0, k_zero);
    double axis[3] = { 0.48, 0.6, 0.64 };
    double worst = run_rotation(&f, &q, axis, 90.0, 10.0, NULL, NULL, NULL);
    printf("# constant rotation 90 deg/s about (0.48,0.6,0.64) for 10 s: max error %.4f deg\n",
           worst);
    CHECK(worst < 1.0);
}

static void test_pitch_through_pole(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(0, 0, 30);
    (void)run_still(&f, q, 3.0, k_zero);
    double axis[3] = { 0.0, 1.0, 0.0 };
    double worst = run_rotation(&f, &q, axis, 45.0, 16.0, NULL, NULL, NULL);  /* two loops */
    printf("# pitch 45 deg/s through +-90 (two full loops): max quaternion error %.4f deg\n",
           worst);
    CHECK(worst < 0.5);
    float r, p, y;
    fusion_euler(&f, &r, &p, &y);
    CHECK(r == r && p == p && y == y);
}

static void test_yaw_wrap(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(5, -5, 350);
    (void)run_still(&f, q, 3.0, k_zero);
    double axis[3] = { 0.0, 0.0, 1.0 };
    float r, p, y;
    fusion_euler(&f, &r, &p, &y);
    double max_step = 0.0;
    double worst = run_rotation(&f, &q, axis, 20.0, 1.5, NULL, &y, &max_step);   /* 350 -> 20 */
    double worst2 = run_rotation(&f, &q, axis, -20.0, 3.0, NULL, &y, &max_step);  /* -> 320 */
    printf("# yaw across 0/360 both ways: max error %.4f deg, max yaw step %.3f deg\n",
           worst > worst2 ? worst : worst2, max_step);
    CHECK(worst < 0.1 && worst2 < 0.1);
    CHECK(max_step < 0.5);
}

static void test_gyro_bias(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(10, -15, 123);
    static const double bias[3] = { 2.0, 2.0, 2.0 };
    (void)run_still(&f, q, 120.0, bias);
    float b[3];
    fusion_gyro_bias(&f, b);
    double e0 = q_err_deg(est_q(&f), q);
    double e1 = run_still(&f, q, 20.0, bias);
    printf("# bias 2 deg/s each axis, 120 s still: learned (%.3f %.3f %.3f) deg/s, error %.4f "
           "then %.4f deg 20 s later\n", (double)b[0], (double)b[1], (double)b[2], e0, e1);
    for (int i = 0; i < 3; i++) {
        CHECK_NEAR(b[i], 2.0, 0.1);
    }
    CHECK(e1 < 0.3);
    /* the mag-less case: bias learned on the tilt axes only; no NaN, tilt still right */
}

/* A gyro bias about the vertical is learned through the compass alone; the loop (gain and
 * integral) must be damped: from 20 s after power-on the heading stays within 0.2 deg of the
 * truth instead of swinging about it (an underdamped loop turns compass noise into slow
 * swings of a degree). */
static void test_yaw_bias_settles(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(3, -2, 120);
    static const double bias[3] = { 0.0, 0.0, 1.5 };
    (void)run_still(&f, q, 20.0, bias);
    double worst = 0.0;
    for (int i = 0; i < 30; i++) {
        (void)run_still(&f, q, 1.0, bias);
        const double e = head_err_deg(est_q(&f), q);
        worst = e > worst ? e : worst;
    }
    printf("# yaw bias 1.5 deg/s, still: heading error at most %.3f deg from 20 s to 50 s\n",
           worst);
    CHECK(worst < 0.2);
}

/* Shake the still board q at 5 Hz with 0.5 g along u (earth frame, unit) for three times the
 * recovery time (shaking is no evidence against the estimate, so the filter must not start
 * trusting the accelerometer again however long it lasts). Returns the worst fused tilt error;
 * *worst_acc (if not NULL) gets the worst of the accelerometer alone. */
static double shake(fusion_t *f, quat_t q, const double u[3], double *worst_acc)
{
    double worst = 0.0;
    for (long i = 0; i < (long)(3.0 * RECOVERY_S * RATE_HZ); i++) {
        double amp = 0.5 * G * sin(2.0 * M_PI * 5.0 * (double)i / RATE_HZ);
        double a[3] = { amp * u[0], amp * u[1], amp * u[2] };
        float g[3], acc[3], m[3];
        sensors(q, k_zero, a, k_zero, g, acc, m);
        fusion_update(f, g, acc, m, (float)(1.0 / RATE_HZ));
        double e = tilt_err_deg(est_q(f), q);
        worst = e > worst ? e : worst;
        if (worst_acc != NULL) {
            float r, p;
            angles_accel_roll_pitch(acc, &r, &p);
            double ea = tilt_err_deg(q_euler(r, p, 40), q);
            *worst_acc = ea > *worst_acc ? ea : *worst_acc;
        }
    }
    return worst;
}

static void test_shaking(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(15, -20, 40);
    (void)run_still(&f, q, 3.0, k_zero);
    static const double u[3] = { 0.6, 0.48, 0.64 };   /* shaking direction, earth frame */
    double worst_acc = 0.0;
    const double worst = shake(&f, q, u, &worst_acc);
    printf("# shaking 5 Hz, 0.5 g, %.0f s: max tilt error %.3f deg (accel-only %.1f deg)\n",
           3.0 * RECOVERY_S, worst, worst_acc);
    CHECK(worst <= 2.0);
    CHECK(worst_acc > 10.0);
}

/* Shaking along the body x axis of a board pitched 15 deg: |f| stays within 0.1 g of g for
 * half of every cycle (the vibration and gravity's share along x nearly cancel in the norm)
 * while its direction swings by up to 30 deg, so the magnitude alone cannot tell this from a
 * board at rest. With exact sensors any tilt error is the filter's own doing: it must stay
 * far below the 2 deg bound. */
static void test_shaking_near_g(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(20, -15, 60);
    (void)run_still(&f, q, 3.0, k_zero);
    static const double x_body[3] = { 1.0, 0.0, 0.0 };
    double u[3];   /* body x in the earth frame: R x = (q* (x) x (x) q)^-1, to_body of q* */
    to_body(qconj(q), x_body, u);
    const double worst = shake(&f, q, u, NULL);
    printf("# shaking along body x, 5 Hz, 0.5 g, pitch -15, %.0f s: max tilt error %.3f deg\n",
           3.0 * RECOVERY_S, worst);
    CHECK(worst <= 0.3);
}

/* The estimate is wrong (the board tipped by 25 deg with no gyro signal, as after a gyro
 * glitch) and the accelerometer steadily says so: rejected at first, trusted again after the
 * recovery time (x-io Fusion's recovery), then corrected. */
static void test_acc_recovery(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(5, 10, 60);
    (void)run_still(&f, q, 3.0, k_zero);
    static const double x_axis[3] = { 1.0, 0.0, 0.0 };
    q = qmul(q, q_axis(x_axis, 25.0 * D2R));
    (void)run_still(&f, q, 0.5 * RECOVERY_S, k_zero);
    const double during = tilt_err_deg(est_q(&f), q);
    (void)run_still(&f, q, RECOVERY_S + 5.0, k_zero);
    const double after = tilt_err_deg(est_q(&f), q);
    printf("# tipped 25 deg unseen: tilt error %.2f deg after %.0f s, %.4f deg after %.0f s\n",
           during, 0.5 * RECOVERY_S, after, 1.5 * RECOVERY_S + 5.0);
    CHECK(during > 20.0);
    CHECK(after < 0.1);
}

/* A gyro that reads 3 % high (the MPU9250's sensitivity tolerance, never calibrated) turns the
 * estimate 2.7 deg too far in a 90 deg turn; once the board is still again the error must be
 * gone (below 1 deg) within 1 s. */
static void test_turn_scale_error(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(10, -5, 30);
    (void)run_still(&f, q, 5.0, k_zero);
    /* a turn about the vertical: its body axis R^T down stays put while turning about it */
    static const double down[3] = { 0.0, 0.0, 1.0 };
    double axis[3];
    to_body(q, down, axis);
    quat_t step = q_axis(axis, 90.0 * D2R / RATE_HZ);
    for (long i = 0; i < (long)RATE_HZ; i++) {
        double w[3] = { axis[0] * 90.0 * D2R * 1.03, axis[1] * 90.0 * D2R * 1.03,
                        axis[2] * 90.0 * D2R * 1.03 };
        float g[3], a[3], m[3];
        q = qmul(q, step);
        sensors(q, w, k_zero, k_zero, g, a, m);
        fusion_update(&f, g, a, m, (float)(1.0 / RATE_HZ));
    }
    const double turned = head_err_deg(est_q(&f), q);
    (void)run_still(&f, q, 1.0, k_zero);
    const double after = head_err_deg(est_q(&f), q);
    /* the error the turn left is not a bias: what the filter learns from it would turn the
     * estimate while the accelerometer is rejected next (shaking after a turn) */
    (void)run_still(&f, q, 5.0, k_zero);
    float bias[3];
    fusion_gyro_bias(&f, bias);
    const double worst_bias = fmax(fabs((double)bias[0]), fmax(fabs((double)bias[1]),
                                                                 fabs((double)bias[2])));
    printf("# 90 deg turn, gyro 3 %% high: heading error %.2f deg at its end, %.3f deg 1 s later;"
           " bias learned from it %.4f deg/s\n", turned, after, worst_bias);
    CHECK(turned > 2.0);
    CHECK(after < 1.0);
    CHECK(worst_bias < 0.01);
}

static void test_magnet(void)
{
    fusion_t f;
    fusion_init(&f);
    quat_t q = q_euler(-10, 5, 2);
    (void)run_still(&f, q, 5.0, k_zero);
    double worst = 0.0;
    const double off[3] = { 30.0, 0.0, 0.0 };
    for (long i = 0; i < (long)(20.0 * RATE_HZ); i++) {
        double t = (double)i / RATE_HZ;
        float g[3], a[3], m[3];
        sensors(q, k_zero, k_zero, (t >= 2.0 && t < 5.0) ? off : k_zero, g, a, m);
        fusion_update(&f, g, a, m, (float)(1.0 / RATE_HZ));
        double e = head_err_deg(est_q(&f), q);
        worst = e > worst ? e : worst;
    }
    double e_end = q_err_deg(est_q(&f), q);
    printf("# magnet +30 uT for 3 s: max heading error %.3f deg, error 15 s later %.4f deg\n",
           worst, e_end);
    CHECK(worst < 3.0);
    CHECK(e_end < 0.1);
}

static void test_bad_inputs(void)
{
    fusion_t f;
    fusion_init(&f);
    const float nan_f = (float)NAN;
    const float inf_f = (float)INFINITY;
    const float vals[] = { 0.0f, nan_f, inf_f, -inf_f, 1.0e30f, -1.0e-30f, 3.0e38f };
    const float good_g[3] = { 1.0f, -2.0f, 3.0f };
    const float good_a[3] = { 0.1f, 0.2f, -9.8f };
    const float good_m[3] = { 20.0f, 1.0f, 45.0f };
    const float dts[] = { 0.01f, 0.0f, -1.0f, nan_f, inf_f, 1.0f, 1.0e-30f };
    int bad = 0;
    for (int pass = 0; pass < 2; pass++) {
        for (unsigned i = 0; i < sizeof vals / sizeof vals[0]; i++) {
            for (unsigned j = 0; j < 9; j++) {
                for (unsigned k = 0; k < sizeof dts / sizeof dts[0]; k++) {
                    float g[3], a[3], m[3];
                    memcpy(g, good_g, sizeof g);
                    memcpy(a, good_a, sizeof a);
                    memcpy(m, good_m, sizeof m);
                    float *v = (j < 3) ? g : (j < 6) ? a : m;
                    v[j % 3] = vals[i];
                    if (pass == 1) {
                        g[0] = g[1] = g[2] = vals[i];
                        a[0] = a[1] = a[2] = vals[i];
                    }
                    fusion_update(&f, g, a, (k & 1u) ? NULL : m, dts[k]);
                    float r, p, y, b[3];
                    fusion_euler(&f, &r, &p, &y);
                    fusion_gyro_bias(&f, b);
                    for (int c = 0; c < 4; c++) {
                        bad += !(f.q[c] == f.q[c]) || !(fabsf(f.q[c]) <= 1.001f);
                    }
                    bad += !(r == r) || !(p == p) || !(y == y) || !(y >= 0.0f && y < 360.0f)
                           || !(r > -180.0f && r <= 180.0f) || !(p >= -90.0f && p <= 90.0f);
                    bad += !(b[0] == b[0]) || !(b[1] == b[1]) || !(b[2] == b[2]);
                }
            }
        }
    }
    /* NULL accel and mag, before and after initialisation */
    fusion_t f2;
    fusion_init(&f2);
    fusion_update(&f2, good_g, NULL, NULL, 0.01f);
    fusion_update(&f2, good_g, good_a, NULL, 0.01f);
    fusion_update(&f2, good_g, NULL, NULL, 0.01f);
    fusion_update(&f2, NULL, NULL, NULL, 0.01f);
    float r, p, y;
    fusion_euler(&f2, &r, &p, &y);
    bad += !(r == r) || !(p == p) || !(y == y);
    printf("# bad inputs: %d non-finite or out-of-range outputs\n", bad);
    CHECK_EQ_INT(bad, 0);
}

/* ---------------------------------------------------------------- BROAD trial 02 */

#define BROAD_CSV "../shared/datasets/broad-trial02/02_undisturbed_slow_rotation_B.csv"

/* Replay BROAD trial 02; every > 1 runs the firmware's two rates: a prediction per sample and a
 * correction every `every` samples from their mean accelerometer and gyro and the last field. */
static double broad_rms(unsigned every)
{
    FILE *fp = fopen(BROAD_CSV, "r");
    if (fp == NULL) {
        fp = fopen("../" BROAD_CSV, "r");   /* also from build/host */
    }
    CHECK(fp != NULL);
    if (fp == NULL) {
        return 99.0;
    }
    char line[1024];
    fusion_t f;
    fusion_init(&f);
    /* NED -> ENU: q(IMU -> ENU) = (0, sqrt 1/2, sqrt 1/2, 0) (x) q(IMU -> NED) */
    const quat_t ned2enu = { 0.0, sqrt(0.5), sqrt(0.5), 0.0 };
    double s_tot = 0.0, s_head = 0.0, s_inc = 0.0;
    long n = 0, rows = 0;
    bool header = true;
    while (fgets(line, sizeof line, fp) != NULL) {
        if (header) {
            header = false;
            continue;
        }
        double v[15];
        char *p = line;
        int k;
        for (k = 0; k < 15; k++) {
            char *end;
            v[k] = strtod(p, &end);
            if (end == p) {
                break;
            }
            p = (*end == ',') ? end + 1 : end;
        }
        CHECK(k == 15);
        if (k != 15) {
            break;
        }
        rows++;
        float acc[3] = { (float)v[1], (float)v[2], (float)v[3] };
        float gyr[3] = { (float)(v[4] / D2R), (float)(v[5] / D2R), (float)(v[6] / D2R) };
        float mag[3] = { (float)v[7], (float)v[8], (float)v[9] };
        if (every <= 1u) {
            fusion_update(&f, gyr, acc, mag, 0.0035f);
        } else {
            static float sum[6];
            static unsigned nk;
            for (int i = 0; i < 3; i++) {
                sum[i] += acc[i];
                sum[3 + i] += gyr[i];
            }
            if (++nk == every) {
                float ma[3], mg[3];
                for (int i = 0; i < 3; i++) {
                    ma[i] = sum[i] / (float)every;
                    mg[i] = sum[3 + i] / (float)every;
                    sum[i] = sum[3 + i] = 0.0f;
                }
                nk = 0u;
                fusion_correct(&f, mg, ma, mag, 0.0035f * (float)every, 0.0035f);
            }
            float h[3];
            for (int i = 0; i < 3; i++) {
                h[i] = gyr[i] * (float)(0.5 * D2R) * 0.0035f;
            }
            fusion_predict(&f, h);
        }
        if (v[14] > 0.5 && v[10] == v[10]) {
            quat_t est = qmul(ned2enu, est_q(&f));
            quat_t opt = { v[10], v[11], v[12], v[13] };
            quat_t e = qmul(est, qconj(opt));
            double w = fabs(e.w) > 1.0 ? 1.0 : fabs(e.w);
            double tot = 2.0 * acos(w);
            double head = 2.0 * atan(fabs(e.z / e.w));
            double wz = sqrt(e.w * e.w + e.z * e.z);
            double inc = 2.0 * acos(wz > 1.0 ? 1.0 : wz);
            s_tot += tot * tot;
            s_head += head * head;
            s_inc += inc * inc;
            n++;
        }
    }
    fclose(fp);
    CHECK_EQ_INT(rows, 53240);
    CHECK_EQ_INT(n, 32280);
    if (n == 0) {
        return 99.0;
    }
    double tot = sqrt(s_tot / (double)n) / D2R;
    double head = sqrt(s_head / (double)n) / D2R;
    double inc = sqrt(s_inc / (double)n) / D2R;
    float b[3];
    fusion_gyro_bias(&f, b);
    printf("# BROAD trial 02 RMSE (deg) total / heading / inclination:\n"
           "#   this filter (correction every %u samples) %.4f / %.4f / %.4f  (bias %.3f %.3f %.3f deg/s)\n"
           "#   Madgwick TAGP     1.4968 / 1.2637 / 0.8022 (beta 0.12; best 1.4835)\n"
           "#   Mahony TAGP       2.9662 / 2.8909 / 0.6642 (Kp 0.74 Ki 0.0012; best 1.8251)\n",
           every, tot, head, inc, (double)b[0], (double)b[1], (double)b[2]);
    return tot;
}

/* Issue bar: at most the published Madgwick figure for this trial (1.4968 deg), aim 1.0. */
static void test_broad(void)
{
    CHECK(broad_rms(1u) <= 1.5);
}

/* The firmware's two rates: a correction every 3 samples is about its 100 Hz at BROAD's 286 Hz */
static void test_broad_two_rates(void)
{
    CHECK(broad_rms(3u) <= 1.5);
}


int main(void)
{
    RUN(test_init_thresholds_follow_the_settings);
    RUN(test_static_orientations);
    RUN(test_constant_rotation);
    RUN(test_pitch_through_pole);
    RUN(test_yaw_wrap);
    RUN(test_gyro_bias);
    RUN(test_yaw_bias_settles);
    RUN(test_shaking);
    RUN(test_shaking_near_g);
    RUN(test_acc_recovery);
    RUN(test_turn_scale_error);
    RUN(test_magnet);
    RUN(test_bad_inputs);
    RUN(test_broad);
    RUN(test_broad_two_rates);
    return unit_summary();
}
