/**
 * @file test_props.c
 * @brief Property tests: no NaN or infinity ever reaches an output, and every output stays in
 * its documented range, for every estimator and the calibration code, over seeded random and
 * extreme inputs (int16 extremes, zeros, all-equal vectors, random values; for the float APIs
 * also huge, tiny and subnormal values where the firmware's own data path can hand them over).
 *
 * Each property runs many thousands of cases from fixed seeds (a small PRNG of its own, so the
 * runs repeat exactly). A failing property prints its first failing inputs.
 */
#include <float.h>
#include <stdint.h>
#include <stdlib.h>

#include "app.h"
#include "cal_proc.h"
#include "cal_store.h"
#include "calib.h"
#include "fusion.h"
#include "imu_units.h"
#include "mag_fit.h"
#include "sensor_angles.h"
#include "term.h"
#include "fake_nvm.h"
#include "unit.h"

/* ------------------------------------------------------------------ PRNG and generators */

/* xorshift64*: small, fast, and the same sequence on every host */
static uint64_t rng_s;

static void rng_seed(uint64_t seed)
{
    rng_s = seed * 0x9E3779B97F4A7C15ull + 0x2545F4914F6CDD1Dull;
}

static uint32_t rng_u32(void)
{
    rng_s ^= rng_s >> 12;
    rng_s ^= rng_s << 25;
    rng_s ^= rng_s >> 27;
    return (uint32_t)((rng_s * 0x2545F4914F6CDD1Dull) >> 32);
}

static uint32_t rng_below(uint32_t n)
{
    return (uint32_t)(((uint64_t)rng_u32() * n) >> 32);
}

/* [0, 1) */
static float rng_unit(void)
{
    return (float)(rng_u32() >> 8) * (1.0f / 16777216.0f);
}

static float rng_range(float lo, float hi)
{
    return lo + (hi - lo) * rng_unit();
}

static float from_bits(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

/* int16 counts: the extremes, zero, +-1, small and full-range random values */
static int16_t rng_i16(void)
{
    switch (rng_below(8u)) {
    case 0u:
        return INT16_MIN;
    case 1u:
        return INT16_MAX;
    case 2u:
        return 0;
    case 3u:
        return (rng_u32() & 1u) ? 1 : -1;
    case 4u:
        return (int16_t)((int32_t)rng_below(201u) - 100);
    default:
        return (int16_t)(uint16_t)rng_u32();
    }
}

/* three counts: all equal, all extreme, or each drawn alone */
static void rng_i16x3(int16_t v[3])
{
    const uint32_t mode = rng_below(6u);
    for (int k = 0; k < 3; k++) {
        v[k] = rng_i16();
    }
    if (mode == 0u) {
        v[1] = v[2] = v[0];
    } else if (mode == 1u) {
        for (int k = 0; k < 3; k++) {
            v[k] = (rng_u32() & 1u) ? INT16_MAX : INT16_MIN;
        }
    }
}

/* Any finite float, weighted towards the edges: +-0, subnormals, FLT_MIN, tiny, ordinary,
 * huge, FLT_MAX, and random bit patterns with a finite exponent. */
static float rng_float_any(void)
{
    static const float k[] = { 0.0f, -0.0f, 1.4e-45f, -1.4e-45f, 1.0e-40f, -3.0e-39f, FLT_MIN,
                               -FLT_MIN, 1.0e-30f, -1.0e-20f, 1.0e-7f, 1.0f, -1.0f, 9.80665f,
                               1.0e10f, -1.0e20f, 1.0e30f, -1.0e30f, FLT_MAX, -FLT_MAX };
    const uint32_t pick = rng_below(4u);
    if (pick == 0u) {
        return k[rng_below((uint32_t)(sizeof k / sizeof k[0]))];
    }
    if (pick == 1u) {
        return rng_range(-1000.0f, 1000.0f);
    }
    uint32_t b = rng_u32();
    if ((b & 0x7F800000u) == 0x7F800000u) {
        b &= 0xFF7FFFFFu;   /* exponent 254: finite */
    }
    return from_bits(b);
}

/* The floats the firmware's own data can reach the estimators with: ordinary values up to a
 * few thousand (the body-frame units of the counts, calibrated), and tiny and subnormal ones
 * (differences of close values), +-0 and all-equal vectors. */
static float rng_float_data(float max)
{
    static const float k[] = { 0.0f, -0.0f, 1.4e-45f, -1.4e-45f, 1.0e-40f, FLT_MIN, 1.0e-30f,
                               -1.0e-12f, 1.0e-6f, 1.0f, -1.0f, 9.80665f, -9.80665f };
    const uint32_t pick = rng_below(4u);
    if (pick == 0u) {
        return k[rng_below((uint32_t)(sizeof k / sizeof k[0]))];
    }
    if (pick == 1u) {
        return (rng_u32() & 1u) ? max : -max;
    }
    return rng_range(-max, max);
}

static bool finite_n(const float *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return false;
        }
    }
    return true;
}

static double norm4(const float q[4])
{
    double n2 = 0.0;
    for (int i = 0; i < 4; i++) {
        n2 += (double)q[i] * (double)q[i];
    }
    return sqrt(n2);
}

/* Property bookkeeping: count the failures of a test and print the first few with their
 * inputs; each test ends with CHECK_EQ_INT(prop_failures, 0). */
static long prop_failures;
static long prop_cases;

#define PROP(cond, ...)                                                             \
    do {                                                                            \
        prop_cases++;                                                               \
        if (!(cond)) {                                                              \
            if (prop_failures++ < 4) {                                              \
                printf("  property failed at %s:%d: %s\n    input: ", __FILE__,     \
                       __LINE__, #cond);                                            \
                printf(__VA_ARGS__);                                                \
                printf("\n");                                                       \
            }                                                                       \
        }                                                                           \
    } while (0)

static void prop_begin(void)
{
    prop_failures = 0;
    prop_cases = 0;
}

static void prop_end(const char *what)
{
    printf("# %s: %ld checks\n", what, prop_cases);
    CHECK_EQ_INT(prop_failures, 0);
}

/* The documented ranges (PROTOCOL.md "Body frame and angles"). */
static bool roll_ok(float r)
{
    return isfinite(r) && r > -180.0f && r <= 180.0f;
}

static bool pitch_ok(float p)
{
    return isfinite(p) && p >= -90.0f && p <= 90.0f;
}

static bool heading_ok(float h)
{
    return isfinite(h) && h >= 0.0f && h < 360.0f;
}

/* ------------------------------------------------------------------ calibrations */

/* The plausible range of each of calib_t's 29 floats, in their order (calib.h). */
static void float_limits(int slot, float *lo, float *hi)
{
    static const struct { int n; float lo, hi; } r[] = {
        { 3, -5.0f, 5.0f }, { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f },
        { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f }, { 3, -50.0f, 50.0f }, { 3, -1000.0f, 1000.0f },
        { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f },
        { 1, 0.5f, 2.0f }, { 1, 0.0f, 200.0f }, { 1, -180.0f, 180.0f },
    };
    int s = slot;
    for (size_t k = 0; k < sizeof r / sizeof r[0]; k++) {
        if (s < r[k].n) {
            *lo = r[k].lo;
            *hi = r[k].hi;
            return;
        }
        s -= r[k].n;
    }
    *lo = *hi = 0.0f;
}

/* A candidate calibration: every float at a limit, next to one, +-0, subnormal, or random
 * within its range; random flags of the three sensors. Not every candidate is one that
 * cal_store accepts (a matrix may be singular): rng_accepted_calib() keeps those it does. */
static void rng_calib_candidate(calib_t *c)
{
    calib_identity(c);
    float *v = (float *)(void *)c;
    const uint32_t style = rng_below(4u);   /* 0: identity-like, else anything in range */
    for (int i = 0; i < 29; i++) {
        float lo;
        float hi;
        float_limits(i, &lo, &hi);
        if (style == 0u && rng_below(3u) != 0u) {
            continue;
        }
        switch (rng_below(7u)) {
        case 0u:
            v[i] = lo;
            break;
        case 1u:
            v[i] = hi;
            break;
        case 2u:
            v[i] = (lo <= 0.0f && hi >= 0.0f) ? ((rng_u32() & 1u) ? 0.0f : -0.0f) : lo;
            break;
        case 3u:
            v[i] = (lo < 0.0f) ? 1.4e-45f : nextafterf(lo, hi);
            break;
        case 4u:
            v[i] = nextafterf(hi, lo);
            break;
        default:
            v[i] = rng_range(lo, hi);
            break;
        }
    }
    c->flags = (uint8_t)rng_below(8u);
}

/* A calibration that cal_store accepts (calib_is_plausible, which save and load apply) */
static void rng_accepted_calib(calib_t *c)
{
    do {
        rng_calib_candidate(c);
    } while (!calib_is_plausible(c));
}

/* |M|_inf (largest row sum of |m_ij|) */
static double mat_norm(const float m[3][3])
{
    double best = 0.0;
    for (int i = 0; i < 3; i++) {
        const double s = fabs((double)m[i][0]) + fabs((double)m[i][1]) + fabs((double)m[i][2]);
        best = (s > best) ? s : best;
    }
    return best;
}

static double vec_max(const float v[3])
{
    double m = 0.0;
    for (int i = 0; i < 3; i++) {
        m = (fabs((double)v[i]) > m) ? fabs((double)v[i]) : m;
    }
    return m;
}

/* The body-frame sensor values the firmware's data path produces: raw counts of any value at
 * a random full scale (and the magnetometer's ASA), converted, then calibrated by @p c. */
static void data_accel(const calib_t *c, float f[3])
{
    int16_t raw[3];
    rng_i16x3(raw);
    imu_accel_body_mps2(raw, (uint8_t)rng_below(4u), f);
    calib_apply_accel(c, f);
}

static void data_mag(const calib_t *c, float m[3])
{
    int16_t raw[3];
    uint8_t asa[3];
    rng_i16x3(raw);
    for (int k = 0; k < 3; k++) {
        asa[k] = (uint8_t)rng_u32();
    }
    imu_mag_body_ut(raw, asa, m);
    calib_apply_mag(c, m);
}

static void data_gyro(const calib_t *c, float w[3])
{
    int16_t raw[3];
    rng_i16x3(raw);
    imu_gyro_body_dps(raw, (uint8_t)rng_below(4u), w);
    calib_apply_gyro(c, w);
}

/* ------------------------------------------------------------------ imu_units.c */

/* The largest magnitude a count can convert to: 32768 counts at each full scale. */
static double accel_max(uint8_t fs)
{
    return 32768.0 * 9.80665 / (16384.0 / (double)(1u << fs));
}

static double gyro_max(uint8_t fs)
{
    static const double lsb[4] = { 131.0, 65.5, 32.8, 16.4 };
    return 32768.0 / lsb[fs];
}

#define MAG_MAX_UT (32768.0 * (255.0 + 128.0) / 256.0 * 4912.0 / 32760.0)
#define REL_TOL 1e-5

static void test_props_units_finite_and_within_full_scale(void)
{
    prop_begin();
    rng_seed(101u);
    for (int t = 0; t < 60000; t++) {
        int16_t raw[3];
        uint8_t asa[3];
        float a[3];
        float g[3];
        float m[3];
        rng_i16x3(raw);
        const uint8_t fs = (uint8_t)(t & 3);
        for (int k = 0; k < 3; k++) {
            asa[k] = (t % 5 == 0) ? (uint8_t)(k == 0 ? 0u : 255u) : (uint8_t)rng_u32();
        }
        imu_accel_body_mps2(raw, fs, a);
        imu_gyro_body_dps(raw, fs, g);
        imu_mag_body_ut(raw, asa, m);
        PROP(finite_n(a, 3) && vec_max(a) <= accel_max(fs) * (1.0 + REL_TOL),
             "accel raw %d %d %d fs %u", raw[0], raw[1], raw[2], fs);
        PROP(finite_n(g, 3) && vec_max(g) <= gyro_max(fs) * (1.0 + REL_TOL),
             "gyro raw %d %d %d fs %u", raw[0], raw[1], raw[2], fs);
        PROP(finite_n(m, 3) && vec_max(m) <= MAG_MAX_UT * (1.0 + REL_TOL),
             "mag raw %d %d %d asa %u %u %u", raw[0], raw[1], raw[2], asa[0], asa[1], asa[2]);
        /* the means of a window (n samples summed in int32; the firmware's n is at most
         * APP_WINDOW_MAX, the type allows 65535) */
        const uint16_t n = (t % 7 == 0) ? 65535u : (uint16_t)(1u + rng_below(APP_WINDOW_MAX));
        int32_t sum[3];
        for (int k = 0; k < 3; k++) {
            const int16_t one = raw[k];
            sum[k] = (t % 3 == 0) ? (int32_t)one * n : (int32_t)rng_below(n + 1u) * one;
        }
        imu_accel_mean_mps2(sum, n, fs, a);
        imu_gyro_mean_dps(sum, n, fs, g);
        PROP(finite_n(a, 3) && vec_max(a) <= accel_max(fs) * (1.0 + REL_TOL),
             "accel sum %d %d %d n %u fs %u", (int)sum[0], (int)sum[1], (int)sum[2], n, fs);
        PROP(finite_n(g, 3) && vec_max(g) <= gyro_max(fs) * (1.0 + REL_TOL),
             "gyro sum %d %d %d n %u fs %u", (int)sum[0], (int)sum[1], (int)sum[2], n, fs);
    }
    for (int32_t r = INT16_MIN; r <= INT16_MAX; r++) {
        const float c = imu_temp_c((int16_t)r);
        PROP(isfinite(c) && c > -80.0f && c < 120.0f, "temp raw %d", (int)r);
    }
    prop_end("units");
}

/* ------------------------------------------------------------------ calib.c */

static void test_props_calib_apply_finite_for_every_accepted_calibration(void)
{
    prop_begin();
    rng_seed(202u);
    long accepted = 0;
    for (int t = 0; t < 20000; t++) {
        calib_t c;
        rng_calib_candidate(&c);
        if (!calib_is_plausible(&c)) {
            continue;
        }
        accepted++;
        /* what cal_store accepts comes back bit for bit */
        uint8_t rec[CAL_STORE_RECORD_LEN];
        calib_t back;
        uint8_t seq;
        cal_store_encode(&c, (uint8_t)t, rec);
        PROP(cal_store_decode(rec, &back, &seq) && memcmp(&back, &c, offsetof(calib_t, flags))
             == 0, "calibration %d", t);
        PROP(finite_n((const float *)(const void *)&c, 29), "accepted calibration %d", t);
        for (int k = 0; k < 8; k++) {
            int16_t raw[3];
            uint8_t asa[3];
            float a[3];
            float g[3];
            float m[3];
            float in[3];
            rng_i16x3(raw);
            const uint8_t fs = (uint8_t)rng_below(4u);
            for (int i = 0; i < 3; i++) {
                asa[i] = (uint8_t)rng_u32();
            }
            imu_accel_body_mps2(raw, fs, a);
            memcpy(in, a, sizeof in);
            calib_apply_accel(&c, a);
            PROP(finite_n(a, 3) && vec_max(a) <= mat_norm(c.accel_m) *
                 (vec_max(in) + vec_max(c.accel_offset_mps2)) * (1.0 + REL_TOL) + 1e-30,
                 "accel %d %d %d fs %u, calibration %d", raw[0], raw[1], raw[2], fs, t);
            imu_gyro_body_dps(raw, fs, g);
            memcpy(in, g, sizeof in);
            calib_apply_gyro(&c, g);
            PROP(finite_n(g, 3) && vec_max(g) <= vec_max(in) + vec_max(c.gyro_bias_dps) + 1e-3,
                 "gyro %d %d %d fs %u, calibration %d", raw[0], raw[1], raw[2], fs, t);
            imu_mag_body_ut(raw, asa, m);
            memcpy(in, m, sizeof in);
            calib_apply_mag(&c, m);
            PROP(finite_n(m, 3) && vec_max(m) <= mat_norm(c.mag_m) *
                 (vec_max(in) + vec_max(c.mag_offset_ut)) * (1.0 + REL_TOL) + 1e-30,
                 "mag %d %d %d asa %u %u %u, calibration %d", raw[0], raw[1], raw[2], asa[0],
                 asa[1], asa[2], t);
        }
    }
    printf("# %ld accepted calibrations\n", accepted);
    CHECK(accepted > 5000);
    prop_end("calib");
}

/* ------------------------------------------------------------------ sensor_angles.c */

static void test_props_accel_roll_pitch_in_range(void)
{
    prop_begin();
    rng_seed(303u);
    for (int t = 0; t < 200000; t++) {
        float f[3];
        calib_t c;
        if (t % 3 == 0) {
            rng_accepted_calib(&c);
            data_accel(&c, f);
        } else if (t % 3 == 1) {
            for (int k = 0; k < 3; k++) {
                f[k] = rng_float_any();
            }
            if (t % 13 == 1) {
                f[1] = f[2] = f[0];   /* all equal */
            }
        } else {
            for (int k = 0; k < 3; k++) {
                f[k] = rng_float_data(500.0f);
            }
        }
        float roll = NAN;
        float pitch = NAN;
        angles_accel_roll_pitch(f, &roll, &pitch);
        PROP(roll_ok(roll) && pitch_ok(pitch), "f = %a %a %a: roll %a pitch %a", (double)f[0],
             (double)f[1], (double)f[2], (double)roll, (double)pitch);
    }
    prop_end("accel roll and pitch");
}

static void test_props_mag_heading_in_range(void)
{
    prop_begin();
    rng_seed(404u);
    for (int t = 0; t < 200000; t++) {
        float m[3];
        float f[3];
        float roll;
        float pitch;
        calib_t c;
        rng_accepted_calib(&c);
        if (t % 2 == 0) {
            data_mag(&c, m);
        } else {
            for (int k = 0; k < 3; k++) {
                m[k] = (t % 4 == 1) ? rng_float_any() : rng_float_data(8000.0f);
            }
        }
        /* the angles it is levelled with: the accelerometer's (as the records and the
         * filter's start do), their range limits, or any in range */
        switch (t % 3) {
        case 0:
            data_accel(&c, f);
            angles_accel_roll_pitch(f, &roll, &pitch);
            break;
        case 1: {
            static const float lim[][2] = { { 180.0f, 90.0f }, { 180.0f, -90.0f },
                                            { -179.99998f, 0.0f }, { 0.0f, 0.0f },
                                            { -0.0f, -0.0f }, { 1.4e-45f, 89.99999f } };
            const uint32_t i = rng_below((uint32_t)(sizeof lim / sizeof lim[0]));
            roll = lim[i][0];
            pitch = lim[i][1];
            break;
        }
        default:
            roll = rng_range(-179.99998f, 180.0f);
            pitch = rng_range(-90.0f, 90.0f);
            break;
        }
        const float h = angles_mag_heading(m, roll, pitch);
        PROP(heading_ok(h), "m = %a %a %a roll %a pitch %a: heading %a", (double)m[0],
             (double)m[1], (double)m[2], (double)roll, (double)pitch, (double)h);
    }
    prop_end("tilt-compensated heading");
}

static void test_props_wrap360_any_float(void)
{
    prop_begin();
    rng_seed(505u);
    static const float k[] = { 0.0f, -0.0f, 360.0f, -360.0f, 359.99997f, -1.0e-8f, -1.4e-45f,
                               720.0f, -720.0f, 1.0e6f, -1.0e6f, 1.0000001e6f, FLT_MAX, INFINITY,
                               -INFINITY, NAN, -NAN };
    for (int t = 0; t < 300000; t++) {
        float x;
        if (t < (int)(sizeof k / sizeof k[0])) {
            x = k[t];
        } else if (t % 3 == 0) {
            x = from_bits(rng_u32());   /* NaNs and infinities too */
        } else if (t % 3 == 1) {
            x = rng_range(-3600.0f, 3600.0f);
        } else {
            x = rng_float_any();
        }
        const float w = angles_wrap360(x);
        PROP(heading_ok(w), "wrap360(%a) = %a", (double)x, (double)w);
        if (fabs((double)x) <= 3600.0) {
            /* the same angle: x - w is a multiple of 360, to the rounding of a few steps and
             * the 0.005 deg below 360 that give 0 */
            const double d = fmod((double)x - (double)w + 360.0 * 11.0 + 0.01, 360.0);
            PROP(d < 0.0151, "wrap360(%a) = %a", (double)x, (double)w);
        }
    }
    prop_end("wrap360");
}

/* ------------------------------------------------------------------ quaternions, gyro angles */

static void rng_unit_quat(float q[4])
{
    double v[4];
    double n = 0.0;
    do {
        n = 0.0;
        for (int i = 0; i < 4; i++) {
            v[i] = (double)rng_range(-1.0f, 1.0f);
            n += v[i] * v[i];
        }
    } while (n < 1e-6 || n > 1.0);
    for (int i = 0; i < 4; i++) {
        q[i] = (float)(v[i] / sqrt(n));
    }
}

static void test_props_quat_euler_in_range_for_any_quaternion(void)
{
    prop_begin();
    rng_seed(606u);
    for (int t = 0; t < 200000; t++) {
        float q[4];
        switch (t % 5) {
        case 0:
            for (int i = 0; i < 4; i++) {
                q[i] = from_bits(rng_u32());   /* anything, NaN and infinities too */
            }
            break;
        case 1:
            for (int i = 0; i < 4; i++) {
                q[i] = rng_float_any();
            }
            break;
        case 2: {
            /* a unit q scaled as the predictions between two corrections leave it */
            rng_unit_quat(q);
            const float s = rng_range(0.9f, 1.1f);
            for (int i = 0; i < 4; i++) {
                q[i] *= s;
            }
            break;
        }
        case 3: {
            /* the special attitudes: pitch +-90, roll 180, components 0 or equal */
            static const float c[] = { 0.0f, -0.0f, 0.5f, -0.5f, 0.70710678f, -0.70710678f,
                                       1.0f, -1.0f };
            for (int i = 0; i < 4; i++) {
                q[i] = c[rng_below(8u)];
            }
            break;
        }
        default:
            rng_unit_quat(q);
            break;
        }
        float e[3] = { NAN, NAN, NAN };
        quat_euler(q, e);
        PROP(roll_ok(e[0]) && pitch_ok(e[1]) && heading_ok(e[2]),
             "q = %a %a %a %a: %a %a %a", (double)q[0], (double)q[1], (double)q[2],
             (double)q[3], (double)e[0], (double)e[1], (double)e[2]);
        /* quat_from_euler of angles in range gives a unit q */
        const float ang[3] = { rng_range(-179.99998f, 180.0f), rng_range(-90.0f, 90.0f),
                               rng_range(0.0f, 359.99997f) };
        quat_from_euler(q, ang);
        PROP(finite_n(q, 4) && fabs(norm4(q) - 1.0) < 1e-5, "euler %a %a %a",
             (double)ang[0], (double)ang[1], (double)ang[2]);
    }
    prop_end("quaternion to Euler");
}

/* The gyro-only angles as app.c integrates them (gyro_integrate): the window's mean rate
 * times its duration turns q, then q is normalised; the start from one sample
 * (quat_from_sample). Rates from any counts, calibrated; windows of 10..40 samples. */
static void test_props_gyro_integration_stays_a_unit_rotation(void)
{
    prop_begin();
    rng_seed(707u);
    for (int run = 0; run < 40; run++) {
        calib_t c;
        rng_accepted_calib(&c);
        float acc[3];
        float mag[3];
        float q[4];
        data_accel(&c, acc);
        data_mag(&c, mag);
        const float decl = rng_range(-180.0f, 180.0f);
        quat_from_sample(q, acc, (run % 3 == 0) ? NULL : mag, decl);
        PROP(finite_n(q, 4) && fabs(norm4(q) - 1.0) < 1e-5,
             "start acc %a %a %a mag %a %a %a decl %a", (double)acc[0], (double)acc[1],
             (double)acc[2], (double)mag[0], (double)mag[1], (double)mag[2], (double)decl);
        float w[3];
        data_gyro(&c, w);
        for (int step = 0; step < 5000; step++) {
            if (run % 2 == 0 || step % 50 == 0) {
                data_gyro(&c, w);   /* else the same rate for a while: a steady spin */
            }
            const float dt = (float)(10u + rng_below(31u)) / 1000.0f;
            float h[3];
            for (int k = 0; k < 3; k++) {
                h[k] = w[k] * (0.5f * 0.01745329252f) * dt;
            }
            quat_turn(q, h);
            const bool ok = quat_normalise(q);
            PROP(ok && finite_n(q, 4) && fabs(norm4(q) - 1.0) < 1e-3,
                 "run %d step %d: w %a %a %a dt %a", run, step, (double)w[0], (double)w[1],
                 (double)w[2], (double)dt);
            if (step % 10 == 0) {
                float e[3];
                quat_euler(q, e);
                PROP(roll_ok(e[0]) && pitch_ok(e[1]) && heading_ok(e[2]), "run %d step %d",
                     run, step);
            }
        }
    }
    prop_end("gyro integration");
}

/* ------------------------------------------------------------------ fusion.c */

/* The filter's state after any call: every float finite, the times >= 0, the bias within its
 * bound, the Euler angles in range; @p unit: |q| = 1 (after a correction: it normalises q). */
static bool fusion_sane(const fusion_t *f, bool unit)
{
    const float *v = (const float *)(const void *)f;
    if (!finite_n(v, (int)(offsetof(fusion_t, flags) / sizeof(float)))) {
        return false;
    }
    if (f->time_s < 0.0f || f->still_t < 0.0f || f->acc_bad_t < 0.0f || f->mag_bad_t < 0.0f) {
        return false;
    }
    for (int i = 0; i < 3; i++) {
        if (fabsf(f->bias_fb[i]) > FUSION_BIAS_MAX_RADPS) {
            return false;
        }
    }
    if (unit && fabs(norm4(f->q) - 1.0) > 1e-3) {
        return false;
    }
    float e[3];
    fusion_euler(f, &e[0], &e[1], &e[2]);
    float b[3];
    fusion_gyro_bias(f, b);
    return roll_ok(e[0]) && pitch_ok(e[1]) && heading_ok(e[2]) && finite_n(b, 3);
}

/* A correction's input vector: NULL, zero, tiny, data-path values, huge, non-finite, or the
 * opposite of what the filter expects (@p expect, body frame: gravity's specific force, the
 * field, a turn about the vertical, at their usual strength). */
static const float *fusion_vec(float v[3], float max, const float expect[3])
{
    switch (rng_below(10u)) {
    case 0u:
        return NULL;
    case 1u:
        v[0] = v[1] = v[2] = 0.0f;
        break;
    case 2u:
        for (int k = 0; k < 3; k++) {
            v[k] = (rng_u32() & 1u) ? 1.4e-45f : -1.0e-30f;
        }
        break;
    case 3u:
        for (int k = 0; k < 3; k++) {
            v[k] = rng_float_any();
        }
        break;
    case 4u: {
        static const float bad[] = { NAN, INFINITY, -INFINITY, FLT_MAX };
        for (int k = 0; k < 3; k++) {
            v[k] = rng_float_data(max);
        }
        v[rng_below(3u)] = bad[rng_below(4u)];
        break;
    }
    case 5u:
    case 6u: {
        /* opposite to the expectation (@p expect at a plausible strength) */
        const float s = -rng_range(0.5f, 1.5f);
        for (int k = 0; k < 3; k++) {
            v[k] = expect[k] * s;
        }
        break;
    }
    case 7u:
        v[0] = v[1] = v[2] = rng_float_data(max);
        break;
    default:
        for (int k = 0; k < 3; k++) {
            v[k] = rng_float_data(max);
        }
        break;
    }
    return v;
}

/* dt_s of a correction: ordinary, the limits of (0, 1], outside them, non-finite */
static float fusion_dt(void)
{
    static const float k[] = { 0.02f, 0.01f, 1.0f, 1.0000001f, 0.0f, -0.0f, -0.01f, 2.0f,
                               1.4e-45f, FLT_MIN, NAN, INFINITY, -INFINITY, 1.0e-7f };
    return (rng_below(3u) == 0u) ? k[rng_below((uint32_t)(sizeof k / sizeof k[0]))] :
                                   rng_range(0.001f, 0.05f);
}

static void test_props_fusion_random_and_extreme_inputs(void)
{
    prop_begin();
    rng_seed(808u);
    for (int run = 0; run < 300; run++) {
        fusion_t f;
        fusion_init(&f);
        PROP(fusion_sane(&f, true), "run %d: after init", run);
        for (int step = 0; step < 400; step++) {
            /* what the filter expects: its down and north rows, body frame */
            float e[3];
            fusion_euler(&f, &e[0], &e[1], &e[2]);
            const float *q = f.q;
            const float down[3] = { 2.0f * (q[1] * q[3] - q[0] * q[2]),
                                    2.0f * (q[2] * q[3] + q[0] * q[1]),
                                    q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3] };
            const float grav[3] = { -down[0] * 9.8f, -down[1] * 9.8f, -down[2] * 9.8f };
            const float north[3] = { q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3],
                                     2.0f * (q[1] * q[2] - q[0] * q[3]),
                                     2.0f * (q[1] * q[3] + q[0] * q[2]) };
            float field[3];
            for (int k = 0; k < 3; k++) {
                field[k] = 20.0f * north[k] + 45.0f * down[k];
            }
            float gv[3];
            float av[3];
            float mv[3];
            const float spin[3] = { 100.0f * down[0], 100.0f * down[1], 100.0f * down[2] };
            const float *gyr = fusion_vec(gv, 2050.0f, spin);
            const float *acc = fusion_vec(av, 500.0f, grav);
            const float *mag = fusion_vec(mv, 8000.0f, field);
            if (step % 4 == 0 && acc != NULL) {
                /* a sample of a board at rest, so that the filter also runs its still and
                 * steady paths */
                for (int k = 0; k < 3; k++) {
                    av[k] = grav[k] + rng_range(-0.05f, 0.05f);
                }
                acc = av;
            }
            const float dt = fusion_dt();
            const float sample_dt = (rng_below(4u) == 0u) ? rng_range(0.0005f, 0.01f) : 0.002f;
            if (step % 7 == 3) {
                float upd[3];
                for (int k = 0; k < 3; k++) {
                    upd[k] = rng_float_data(2050.0f);
                }
                fusion_update(&f, upd, acc != NULL ? acc : grav, mag, dt);
            } else {
                fusion_correct(&f, gyr, acc, mag, dt, sample_dt);
            }
            /* a correction normalises q, unless dt_s is outside (0, 1]: then nothing
             * happens */
            const bool ran = dt > 0.0f && dt <= 1.0f;
            PROP(fusion_sane(&f, ran), "run %d step %d: gyr %a acc %a %a %a mag %a %a %a "
                 "dt %a", run, step, gyr ? (double)gyr[0] : 0.0, acc ? (double)acc[0] : 0.0,
                 acc ? (double)acc[1] : 0.0, acc ? (double)acc[2] : 0.0,
                 mag ? (double)mag[0] : 0.0, mag ? (double)mag[1] : 0.0,
                 mag ? (double)mag[2] : 0.0, (double)dt);
            /* the predictions until the next correction, as the firmware makes them: half
             * angles of two samples of any counts at the widest range, up to the longest run
             * of samples between two corrections (APP_WINDOW_MAX + APP_WINDOW) */
            const uint32_t n = 1u + rng_below((APP_WINDOW_MAX + APP_WINDOW) / APP_PREDICT_N);
            for (uint32_t i = 0u; i < n; i++) {
                float h[3];
                for (int k = 0; k < 3; k++) {
                    h[k] = rng_float_data(2050.0f) * (0.5f * 0.01745329252f) * sample_dt;
                }
                fusion_predict(&f, h);
            }
            PROP(fusion_sane(&f, false), "run %d step %d: %u predictions", run, step,
                 (unsigned)n);
        }
    }
    prop_end("fusion, random and extreme");
}

/* A long run on the firmware's schedule (a prediction every 2 ms, a correction every 20 ms)
 * with the board held in random poses and turned between them, the field of any strength and
 * now and then a sample of any counts. */
static void test_props_fusion_long_run_stays_unit(void)
{
    prop_begin();
    rng_seed(909u);
    fusion_t f;
    fusion_init(&f);
    float pose[4];
    rng_unit_quat(pose);
    float rate[3] = { 0.0f, 0.0f, 0.0f };
    const float field[3] = { 20.0f, -1.0f, 45.0f };
    for (long c = 0; c < 100000; c++) {
        if (c % 500 == 0) {
            for (int k = 0; k < 3; k++) {
                rate[k] = (rng_below(3u) == 0u) ? 0.0f : rng_range(-300.0f, 300.0f);
            }
        }
        float h[3];
        for (int k = 0; k < 3; k++) {
            h[k] = rate[k] * (0.5f * 0.01745329252f) * 0.02f;
        }
        quat_turn(pose, h);
        (void)quat_normalise(pose);
        /* the true specific force and field in the body frame: rows of R(pose) */
        const float *q = pose;
        const float down[3] = { 2.0f * (q[1] * q[3] - q[0] * q[2]),
                                2.0f * (q[2] * q[3] + q[0] * q[1]),
                                q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3] };
        const float north[3] = { q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3],
                                 2.0f * (q[1] * q[2] - q[0] * q[3]),
                                 2.0f * (q[1] * q[3] + q[0] * q[2]) };
        const float east[3] = { 2.0f * (q[1] * q[2] + q[0] * q[3]),
                                q[0] * q[0] - q[1] * q[1] + q[2] * q[2] - q[3] * q[3],
                                2.0f * (q[2] * q[3] - q[0] * q[1]) };
        float acc[3];
        float mag[3];
        float gyr[3];
        for (int k = 0; k < 3; k++) {
            acc[k] = -9.80665f * down[k] + rng_range(-0.1f, 0.1f);
            mag[k] = field[0] * north[k] + field[1] * east[k] + field[2] * down[k];
            gyr[k] = rate[k] + rng_range(-0.2f, 0.2f);
        }
        if (c % 997 == 0) {
            calib_t id;
            calib_identity(&id);
            data_accel(&id, acc);
            data_gyro(&id, gyr);
            data_mag(&id, mag);
        }
        fusion_correct(&f, gyr, acc, (c % 2 == 0) ? mag : NULL, 0.02f, 0.002f);
        PROP(fusion_sane(&f, true), "correction %ld", c);
        for (int i = 0; i < 10; i++) {
            float hp[3];
            for (int k = 0; k < 3; k++) {
                hp[k] = gyr[k] * (0.5f * 0.01745329252f) * 0.002f;
            }
            fusion_predict(&f, hp);
        }
    }
    prop_end("fusion, long run");
}

/* ------------------------------------------------------------------ mag_fit.c */

/* A solve's outputs: refused or a fit whose every figure is finite and sane. The figures are
 * printed even after a refusal (cal_proc.c's message): finite always. @p gated: the default
 * gates were on, so W has det 1 (with every gate off, a 1000:1 flat ellipsoid gets a W of det
 * 1.5 to 2: the square root's 6 iterations cover axis ratios up to about 12, mag_fit.c; finite
 * and positive all the same). */
static void check_fit(mag_fit_status_t st, const mag_fit_solver_t *sv, const char *what,
                      int run, bool gated)
{
    const mag_fit_result_t *fig = mag_fit_solve_figures(sv);
    PROP(st <= MAG_FIT_OK && st >= MAG_FIT_ERR_STATE, "%s %d: status %d", what, run, (int)st);
    PROP(isfinite(fig->residual_pct) && isfinite(fig->field) && fig->coverage_pct <= 100u &&
         fig->spread_pct <= 100u, "%s %d: figures res %a field %a", what, run,
         (double)fig->residual_pct, (double)fig->field);
    const mag_fit_result_t *r = mag_fit_solve_result(sv);
    PROP((st == MAG_FIT_OK) == (r != NULL), "%s %d", what, run);
    if (r != NULL) {
        float adj[3][3];
        const double det = (double)mag_fit_adj3(r->w, adj);
        bool sym = true;
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                sym = sym && fabsf(r->w[i][j] - r->w[j][i]) <= 1e-4f * (fabsf(r->w[i][j]) + 1.0f);
            }
        }
        PROP(finite_n(r->centre, 3) && finite_n(&r->w[0][0], 9) && isfinite(r->field) &&
             r->field > 0.0f && isfinite(r->residual_pct) && r->residual_pct >= 0.0f &&
             det > 0.0 && (!gated || fabs(det - 1.0) < 1e-2) && sym,
             "%s %d: fit centre %a %a %a field %a det %a",
             what, run, (double)r->centre[0], (double)r->centre[1], (double)r->centre[2],
             (double)r->field, det);
    }
}

/* One of the degenerate or extreme sets of counts (sample i of n). */
static void fit_point(int kind, int i, const float centre_f[3], float radius_f,
                      const float ax_f[3], const float bx_f[3], int16_t out[3])
{
    double p[3];
    double centre[3];
    double ax[3];
    double bx[3];
    const double radius = (double)radius_f;
    for (int k = 0; k < 3; k++) {
        centre[k] = (double)centre_f[k];
        ax[k] = (double)ax_f[k];
        bx[k] = (double)bx_f[k];
    }
    const double t = (double)i * 2.399963;          /* golden angle */
    const double z = 1.0 - 2.0 * ((double)(i % 2000) + 0.5) / 2000.0;   /* sphere, 2000 points */
    const double zz = (z > 1.0) ? 1.0 : ((z < -1.0) ? -1.0 : z);
    const double s = sqrt(1.0 - zz * zz);
    const double u[3] = { s * cos(t), s * sin(t), zz };
    switch (kind) {
    case 0:   /* all equal */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k];
        }
        break;
    case 1:   /* a plane: the span of ax and bx */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + radius * (cos(t) * ax[k] + sin(t * 1.7) * bx[k]);
        }
        break;
    case 2:   /* a line */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + radius * sin(t) * ax[k];
        }
        break;
    case 3:   /* a circle in a tilted plane */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + radius * (cos(t) * ax[k] + sin(t) * bx[k]);
        }
        break;
    case 4:   /* two points, alternating */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + ((i & 1) ? radius : -radius) * ax[k];
        }
        break;
    case 5:   /* uniform in a cube */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + radius * (double)rng_range(-1.0f, 1.0f);
        }
        break;
    case 6:   /* a flat ellipsoid: axes radius, radius, 1 count (with rounding noise) */
        p[0] = centre[0] + radius * u[0];
        p[1] = centre[1] + radius * u[1];
        p[2] = centre[2] + u[2];
        break;
    default:  /* a sphere (any centre and radius: huge, tiny) with a little noise */
        for (int k = 0; k < 3; k++) {
            p[k] = centre[k] + radius * u[k] + (double)rng_range(-0.5f, 0.5f);
        }
        break;
    }
    for (int k = 0; k < 3; k++) {
        const double v = floor(p[k] + 0.5);
        out[k] = (int16_t)((v > 32767.0) ? 32767.0 : ((v < -32768.0) ? -32768.0 : v));
    }
}

static void test_props_mag_fit_degenerate_sets_refused_or_finite(void)
{
    prop_begin();
    rng_seed(1001u);
    static mag_fit_area_t area;
    static mag_fit_t fit;
    long ok_fits = 0;
    for (int run = 0; run < 600; run++) {
        const int kind = run % 8;
        float centre[3];
        float ax[3];
        float bx[3];
        for (int k = 0; k < 3; k++) {
            centre[k] = (run % 3 == 0) ? ((rng_u32() & 1u) ? 30000.0f : -30000.0f) :
                                         rng_range(-1000.0f, 1000.0f);
            ax[k] = rng_range(-1.0f, 1.0f);
            bx[k] = rng_range(-1.0f, 1.0f);
        }
        if (run % 5 == 0) {
            ax[0] = 1.0f;   /* along an axis */
            ax[1] = ax[2] = 0.0f;
            bx[1] = 1.0f;
            bx[0] = bx[2] = 0.0f;
        }
        static const float radii[] = { 0.0f, 1.0f, 2.0f, 3.0f, 30.0f, 300.0f, 1000.0f, 2040.0f };
        const float radius = radii[rng_below(8u)];
        const int n = (run % 4 == 0) ? 9 + (int)rng_below(20u) : 600 + (int)rng_below(1500u);
        /* gates: the defaults; every gate off, so that degenerate data reach the numerics;
         * and the defaults in the body frame and uT of the board (the firmware's solve) */
        mag_fit_config_t cfg;
        mag_fit_config_default(&cfg);
        float frame[3][3] = { { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f } };
        const int gates = run % 3;
        if (gates == 1) {
            cfg.min_samples = 9u;
            cfg.min_coverage_pct = 0u;
            cfg.min_spread_pct = 0u;
            cfg.field_gate = false;
            cfg.max_residual_pct = 1.0e30f;
        } else if (gates == 2) {
            /* as cal_proc.c's mag_frame(): uT per count of each axis (any ASA) and the
             * AK8963-to-body axes */
            const int16_t one[3] = { 1, 1, 1 };
            uint8_t asa[3];
            float d[3];
            for (int k = 0; k < 3; k++) {
                asa[k] = (uint8_t)rng_u32();
            }
            imu_mag_body_ut(one, asa, d);
            frame[0][1] = d[0];
            frame[1][0] = d[1];
            frame[2][2] = d[2];
            cfg.frame = (const float(*)[3])frame;
        }
        /* apart (the host's solve) and overlaid on the sums (the firmware's area) */
        mag_fit_init(&fit);
        mag_fit_init(&area.fit);
        for (int i = 0; i < n; i++) {
            int16_t m[3];
            fit_point(kind, i, centre, radius, ax, bx, m);
            if (i == n / 2 && run % 7 == 0) {
                m[0] = (int16_t)(m[0] > 0 ? INT16_MIN : INT16_MAX);   /* an outlier */
            }
            const bool a = mag_fit_add(&fit, m);
            const bool b = mag_fit_add(&area.fit, m);
            PROP(a == b, "run %d sample %d", run, i);
        }
        mag_fit_solver_t sv;
        mag_fit_solve_begin(&sv, &fit, &cfg);
        mag_fit_status_t st;
        int steps = 0;
        do {
            st = mag_fit_solve_step(&sv);
        } while (st == MAG_FIT_BUSY && ++steps < 1000);
        PROP(st != MAG_FIT_BUSY, "run %d: the solve never ends", run);
        check_fit(st, &sv, "apart", run, gates != 1);
        ok_fits += (st == MAG_FIT_OK);
        mag_fit_solve_begin(&area.solve.sv, &area.fit, &cfg);
        mag_fit_status_t st2;
        steps = 0;
        do {
            st2 = mag_fit_solve_step(&area.solve.sv);
        } while (st2 == MAG_FIT_BUSY && ++steps < 1000);
        PROP(st2 == st, "run %d: area status %d, apart %d", run, (int)st2, (int)st);
        check_fit(st2, &area.solve.sv, "area", run, gates != 1);
    }
    printf("# %ld of 600 sets gave a fit\n", ok_fits);
    prop_end("mag fit");
}

/* ------------------------------------------------------------------ printed text */

/* what the procedures and the application print: checked line by line as it comes */
static char line_buf[512];
static size_t line_len;
static long lines_seen;
static char first_bad_line[512];

static bool is_letter(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
}

/* "nan" or "inf" (any case) as a word of its own, as a number would print: "info" is not */
static bool text_has_nan_or_inf(const char *s)
{
    for (const char *p = s; p[0] != '\0' && p[1] != '\0' && p[2] != '\0'; p++) {
        char w[4];
        for (int i = 0; i < 3; i++) {
            w[i] = (char)(p[i] | 0x20);
        }
        w[3] = '\0';
        if ((strcmp(w, "nan") == 0 || strcmp(w, "inf") == 0) &&
            (p == s || !is_letter(p[-1])) && !is_letter(p[3])) {
            return true;
        }
    }
    return false;
}

static void line_check(const char *line);

static void check_sink(char ch)
{
    if (ch == '\n') {
        line_buf[line_len] = '\0';
        lines_seen++;
        line_check(line_buf);
        line_len = 0u;
        return;
    }
    if (line_len + 1u < sizeof line_buf) {
        line_buf[line_len++] = ch;
    }
}

/* The texts of the calibration procedures: no NaN, no infinity (nor its clamp, 1e7). */
static long text_failures;

static void text_fail(const char *line)
{
    if (text_failures++ == 0) {
        snprintf(first_bad_line, sizeof first_bad_line, "%s", line);
    }
}

/* Any number printed in a line must be far from term_fixed()'s clamp of 1e7 (where an
 * infinity would land). */
static bool numbers_finite(const char *line)
{
    for (const char *p = line; *p != '\0'; p++) {
        if ((*p >= '0' && *p <= '9') && (p == line || !(p[-1] >= '0' && p[-1] <= '9'))) {
            char *end;
            const double v = strtod(p, &end);
            if (!isfinite(v) || fabs(v) >= 1.0e7) {
                return false;
            }
            p = end - 1;
        }
    }
    return true;
}

static bool in_stream_check;   /* also check the data records (app level) */
static void record_check(const char *line);

static void line_check(const char *line)
{
    if (text_has_nan_or_inf(line) || !numbers_finite(line)) {
        text_fail(line);
        return;
    }
    if (in_stream_check) {
        record_check(line);
    }
}

static void sink_reset(void)
{
    line_len = 0u;
    lines_seen = 0;
    text_failures = 0;
    first_bad_line[0] = '\0';
    term_init(check_sink);
}

/* ------------------------------------------------------------------ cal_proc.c */

/* The accelerometer and gyro samples of a procedure run (body units, uncalibrated, as
 * app.c's raw_body() gives them), by kind. */
typedef struct {
    int kind;
    uint8_t fs_a;
    uint8_t fs_g;
    int16_t hold_a[3];
    int16_t hold_g[3];
    uint32_t hold_until;
    int face;
    float face_scale;
    float tilt[3];
} sample_gen_t;

static void gen_sample(sample_gen_t *g, uint32_t ms, float acc[3], float gyr[3])
{
    int16_t ra[3];
    int16_t rg[3];
    switch (g->kind) {
    case 0:   /* one constant sample of any counts for ever */
        memcpy(ra, g->hold_a, sizeof ra);
        memcpy(rg, g->hold_g, sizeof rg);
        break;
    case 1:   /* any counts, every sample */
        rng_i16x3(ra);
        rng_i16x3(rg);
        break;
    case 2:   /* held poses of any counts, 0.3 .. 2.5 s each, with noise */
        if (ms >= g->hold_until) {
            rng_i16x3(g->hold_a);
            rng_i16x3(g->hold_g);
            g->hold_until = ms + 300u + rng_below(2200u);
        }
        for (int k = 0; k < 3; k++) {
            const int32_t na = g->hold_a[k] + (int32_t)rng_below(5u) - 2;
            const int32_t ng = g->hold_g[k] + (int32_t)rng_below(5u) - 2;
            ra[k] = (int16_t)((na > INT16_MAX) ? INT16_MAX : ((na < INT16_MIN) ? INT16_MIN : na));
            rg[k] = (int16_t)((ng > INT16_MAX) ? INT16_MAX : ((ng < INT16_MIN) ? INT16_MIN : ng));
        }
        break;
    default: {
        /* the six faces in turn, 1.6 s each after 0.3 s of turning, at any strength from 0.05
         * to 16 g and up to 15 deg off the axis: the six-face solve gets all kinds of means */
        const uint32_t phase = ms % 1900u;
        if (phase == 0u) {
            g->face = (g->face + 1) % 6;
            g->face_scale = (rng_below(4u) == 0u) ? rng_range(0.05f, 16.0f) :
                                                    rng_range(0.8f, 1.2f);
            for (int k = 0; k < 3; k++) {
                g->tilt[k] = rng_range(-0.27f, 0.27f);
            }
        }
        float f[3];
        for (int k = 0; k < 3; k++) {
            f[k] = g->tilt[k];
        }
        f[g->face / 2] = (g->face % 2 == 0) ? -1.0f : 1.0f;
        /* chip frame (x, -y, -z of the body), counts at the range */
        const float cpg = 16384.0f / (float)(1u << g->fs_a);
        const float chip[3] = { f[0], -f[1], -f[2] };
        for (int k = 0; k < 3; k++) {
            float c = chip[k] * g->face_scale * cpg + rng_range(-3.0f, 3.0f);
            c = (c > 32767.0f) ? 32767.0f : ((c < -32768.0f) ? -32768.0f : c);
            ra[k] = (int16_t)c;
            rg[k] = (phase < 300u) ? (int16_t)(2000 + k) : (int16_t)((int32_t)rng_below(5u) - 2);
        }
        break;
    }
    }
    imu_accel_body_mps2(ra, g->fs_a, acc);
    imu_gyro_body_dps(rg, g->fs_g, gyr);
}

/* magnetometer counts of a procedure run (AK8963 frame), by kind */
static void gen_mag(int kind, int i, const float centre[3], float radius, const float ax[3],
                    const float bx[3], int16_t m[3])
{
    if (kind == 8) {
        rng_i16x3(m);   /* any counts */
        return;
    }
    fit_point(kind, i, centre, radius, ax, bx, m);
}

static void test_props_cal_proc_results_finite_or_failure(void)
{
    prop_begin();
    rng_seed(1101u);
    static calp_t p;
    long done = 0;
    long failed = 0;
    long done_by[4] = { 0, 0, 0, 0 };
    for (int run = 0; run < 84; run++) {
        const calp_sensor_t sensor = (calp_sensor_t)(1 + run % 3);   /* gyro, accel, mag */
        sink_reset();
        calp_init(&p);
        calib_t cal;
        rng_accepted_calib(&cal);
        uint8_t asa[3];
        for (int k = 0; k < 3; k++) {
            asa[k] = (uint8_t)rng_u32();
        }
        sample_gen_t g;
        memset(&g, 0, sizeof g);
        g.kind = (run / 3) % 4;
        if (sensor == CALP_GYRO && g.kind == 3) {
            g.kind = 2;
        }
        g.fs_a = (uint8_t)rng_below(4u);
        g.fs_g = (uint8_t)rng_below(4u);
        rng_i16x3(g.hold_a);
        rng_i16x3(g.hold_g);
        /* the magnetometer's samples: the degenerate sets, extreme centres, any counts */
        const int mkind = (run / 3) % 9;
        float centre[3];
        float ax[3];
        float bx[3];
        for (int k = 0; k < 3; k++) {
            centre[k] = (run % 2 == 0) ? rng_range(-31000.0f, 31000.0f) :
                                         rng_range(-300.0f, 300.0f);
            ax[k] = rng_range(-1.0f, 1.0f);
            bx[k] = rng_range(-1.0f, 1.0f);
        }
        /* a tiny radius, any, or one that gives a field of 30 .. 90 uT (the field gate) */
        float radius = (run % 4 == 0) ? rng_range(0.0f, 5.0f) : rng_range(100.0f, 2000.0f);
        if (run % 4 == 3) {
            const float ut_per_count = 4912.0f / 32760.0f * (float)(asa[0] + 128u) / 256.0f;
            radius = rng_range(30.0f, 90.0f) / ut_per_count;
        }
        uint32_t now = 1000u + rng_below(100000u);
        calp_start(&p, sensor, false, asa, now);
        calp_event_t ev = CALP_RUNNING;
        calib_t *out = calp_result(&p);
        uint32_t ms = 0u;
        int mi = 0;
        /* the longest procedure times out after 180 s */
        while (ev == CALP_RUNNING && ms < 200000u) {
            float acc[3];
            float gyr[3];
            gen_sample(&g, ms, acc, gyr);
            if (sensor == CALP_MAG && ms % 10u == 0u) {
                int16_t m[3];
                gen_mag(mkind, mi++, centre, radius, ax, bx, m);
                calp_feed_mag(&p, m);
            }
            ev = calp_feed(&p, acc, gyr, now, &cal, out);
            now++;
            ms++;
        }
        PROP(ev != CALP_RUNNING, "run %d: still running after %u ms", run, (unsigned)ms);
        if (ev == CALP_DONE) {
            done++;
            done_by[sensor]++;
            PROP(finite_n((const float *)(const void *)out, 29), "run %d: a result not finite",
                 run);
        } else {
            failed++;
        }
        PROP(!calp_is_running(&p) && lines_seen > 0, "run %d", run);
        PROP(text_failures == 0, "run %d (sensor %d, kind %d): printed \"%s\"", run,
             (int)sensor, g.kind, first_bad_line);
    }
    printf("# cal_proc: %ld done (gyro %ld, accel %ld, mag %ld), %ld failed\n", done,
           done_by[CALP_GYRO], done_by[CALP_ACCEL], done_by[CALP_MAG], failed);
    /* every procedure reached its result at least once, and some failed */
    CHECK(done_by[CALP_GYRO] > 0 && done_by[CALP_ACCEL] > 0 && done_by[CALP_MAG] > 0);
    CHECK(failed > 0);
    prop_end("calibration procedures");
}

/* The accelerometer's six-face solve on any six means: a result is finite, or refused. */
static void test_props_accel_solve_finite_or_refused(void)
{
    prop_begin();
    rng_seed(1201u);
    long solved = 0;
    for (int t = 0; t < 100000; t++) {
        float mean[6][3];
        const float g = 9.80665f;
        const int mode = t % 3;
        for (int face = 0; face < 6; face++) {
            for (int k = 0; k < 3; k++) {
                if (mode == 0) {
                    mean[face][k] = rng_float_any();
                } else if (mode == 1) {
                    mean[face][k] = rng_float_data(160.0f);
                } else {
                    /* near a real sensor's faces: scale and offset errors up to 30 % */
                    const float ideal = (k == face / 2) ? ((face % 2 == 0) ? -g : g) : 0.0f;
                    mean[face][k] = ideal * rng_range(0.85f, 1.15f) + rng_range(-2.5f, 2.5f);
                }
            }
        }
        float off[3] = { NAN, NAN, NAN };
        float m[3][3];
        if (calp_accel_solve((const float(*)[3])mean, off, m)) {
            solved++;
            PROP(finite_n(off, 3) && finite_n(&m[0][0], 9), "means %d", t);
        }
    }
    printf("# %ld of 100000 solved\n", solved);
    CHECK(solved > 1000);
    prop_end("six-face solve");
}

/* ------------------------------------------------------------------ app.c */

static mpu9250_t app_dev;
static app_t app;
/* the EEPROM (test/fakes/fake_nvm.c) */
#define app_eeprom fake_nvm_bytes
#define app_nvm fake_nvm

static long records_seen;
static long record_failures;
static char first_bad_record[512];

/* A data record: each labelled value in its range (PROTOCOL.md). */
static void record_check(const char *line)
{
    if (line[0] == '#' || line[0] == '!' || line[0] == '@' || line[0] == '=' ||
        strncmp(line, "Cal", 3) == 0) {
        return;
    }
    records_seen++;
    const char *p = line;
    if (strncmp(p, "Raw:", 4) == 0) {
        p += 4;
    }
    bool ok = true;
    while (*p != '\0' && *p != '\r') {
        char label[16] = "";
        const char *colon = strchr(p, ':');
        const char *comma = strchr(p, ',');
        if (colon != NULL && (comma == NULL || colon < comma)) {
            const size_t n = (size_t)(colon - p);
            if (n < sizeof label) {
                memcpy(label, p, n);
                label[n] = '\0';
            }
            p = colon + 1;
        }
        char *end;
        const double v = strtod(p, &end);
        if (end == p) {
            ok = false;
            break;
        }
        const size_t ln = strlen(label);
        const char *tail3 = (ln >= 3) ? label + ln - 3 : label;
        const char *tail4 = (ln >= 4) ? label + ln - 4 : label;
        const char *tail5 = (ln >= 5) ? label + ln - 5 : label;
        const char *tail7 = (ln >= 7) ? label + ln - 7 : label;
        if (strcmp(tail4, "roll") == 0) {
            ok = ok && v > -180.0 && v <= 180.0;
        } else if (strcmp(tail5, "pitch") == 0) {
            ok = ok && v >= -90.0 && v <= 90.0;
        } else if (strcmp(tail3, "yaw") == 0 || strcmp(tail7, "heading") == 0) {
            ok = ok && v >= 0.0 && v < 360.0;
        }
        ok = ok && isfinite(v) && fabs(v) < 1.0e6;
        p = end;
        if (*p == ',') {
            p++;
        }
    }
    if (!ok && record_failures++ == 0) {
        snprintf(first_bad_record, sizeof first_bad_record, "%s", line);
    }

}

static void app_type(const char *s)
{
    while (*s != '\0') {
        app_feed_byte(&app, (uint8_t)*s++);
    }
}

/* The raw sample of a step: any counts, held extremes, or a board lying still near the
 * directions where the angles wrap (heading north, upside down, nose up), which the
 * records round to their last digit. */
typedef struct {
    int kind;
    mpu9250_raw_t hold;
} app_gen_t;

static void app_sample(app_gen_t *g, uint32_t ms, mpu9250_raw_t *r)
{
    memset(r, 0, sizeof *r);
    r->fresh = true;
    switch (g->kind) {
    case 0:
        rng_i16x3(r->accel);
        rng_i16x3(r->gyro);
        rng_i16x3(r->mag);
        r->mag_new = (rng_u32() & 1u) != 0u;
        r->mag_overflow = rng_below(8u) == 0u;
        break;
    case 1:
        *r = g->hold;
        r->mag_new = (ms % 10u) == 0u;
        break;
    default: {
        /* still, near a wrap: the chip's z (body -z) holds +-1 g, the others near 0, the
         * field along the chip's y (body x: north) with a little of x */
        const int up = (g->kind == 3) ? -1 : 1;
        const int16_t one_g = (int16_t)(16384 >> app_dev.cfg.accel_fs);
        r->accel[0] = (int16_t)((int32_t)rng_below(3u) - 1);
        r->accel[1] = (int16_t)((int32_t)rng_below(3u) - 1);
        r->accel[2] = (int16_t)(up * one_g);
        if (g->kind == 4) {
            r->accel[0] = one_g;   /* nose up: pitch 90 */
            r->accel[2] = (int16_t)((int32_t)rng_below(3u) - 1);
        }
        r->gyro[0] = (int16_t)((int32_t)rng_below(3u) - 1);
        r->gyro[1] = (int16_t)((int32_t)rng_below(3u) - 1);
        r->gyro[2] = (int16_t)((int32_t)rng_below(3u) - 1);
        r->mag[0] = (int16_t)((int32_t)rng_below(3u) - 1);   /* AK x = body -y */
        r->mag[1] = 133;                                    /* AK y = body x: 20 uT north */
        r->mag[2] = 300;
        r->mag_new = (ms % 10u) == 0u;
        break;
    }
    }
}

static void test_props_app_outputs_never_nan_inf_or_out_of_range(void)
{
    static const char *const streams[] = { "stream angles\n", "stream sensors\n",
                                           "stream cal\n", "stream raw\n",
                                           "stream motioncal\n" };
    prop_begin();
    rng_seed(1301u);
    long compass_checks = 0;
    for (int run = 0; run < 120; run++) {
        memset(&app_dev, 0, sizeof app_dev);
        app_dev.imu = (run % 6 == 5) ? IMU_MPU6500 : IMU_MPU9250;
        app_dev.has_mag = app_dev.imu == IMU_MPU9250;
        app_dev.cfg = MPU9250_CONFIG_DEFAULT;
        app_dev.cfg.accel_fs = (uint8_t)rng_below(4u);
        app_dev.cfg.gyro_fs = (uint8_t)rng_below(4u);
        for (int k = 0; k < 3; k++) {
            app_dev.asa[k] = (run % 4 == 0) ? 128u : (uint8_t)rng_u32();
        }
        /* any calibration the store accepts, or none */
        memset(app_eeprom, 0xFF, sizeof app_eeprom);
        if (run % 5 != 0) {
            calib_t c;
            rng_accepted_calib(&c);
            if (run % 5 == 1) {
                calib_identity(&c);   /* small offsets: the wraps are reached */
                c.decl_deg = (rng_u32() & 1u) ? 0.0f : rng_range(-0.01f, 0.01f);
            }
            CHECK_EQ_INT(cal_store_save(&app_nvm, &c), STATUS_OK);
        }
        sink_reset();
        in_stream_check = true;
        records_seen = 0;
        record_failures = 0;
        first_bad_record[0] = '\0';
        app_init(&app, &app_dev, &app_nvm);
        app_report_boot(&app, "power");
        app_type(streams[run % 5]);
        char cmd[32];
        snprintf(cmd, sizeof cmd, "rate %u\n", (unsigned)(1u + rng_below(100u)));
        app_type(cmd);
        app_gen_t g;
        memset(&g, 0, sizeof g);
        g.kind = (run / 5) % 5;
        app_sample(&g, 0u, &g.hold);   /* kind 1 holds a sample of any counts */
        rng_i16x3(g.hold.accel);
        rng_i16x3(g.hold.gyro);
        rng_i16x3(g.hold.mag);
        /* the start time: shortly after the boot, or just before the clock wraps */
        const uint32_t t0 = (run % 7 == 3) ? 0xFFFFF000u + rng_below(4096u) : rng_below(1000u);
        uint32_t samples = 0u;
        for (uint32_t ms = 0u; ms < 6000u; ms++) {
            mpu9250_raw_t r;
            app_sample(&g, ms, &r);
            if (app_sample_room(&app, 1u)) {
                app_on_sample(&app, &r, t0 + ms);
                samples++;
            }
            if (ms % (1u + (uint32_t)(run % 3) * 7u) == 0u) {
                app_tick(&app, t0 + ms);
            }
            if (ms == 2000u && run % 3 == 0) {
                app_type("gyro reset\n");
            }
            if (ms == 3000u && run % 4 == 1) {
                app_type((run % 8 == 1) ? "cal gyro\n" : "cal mag\n");
            }
            if (ms % 500u == 0u) {
                compass_view_t v;
                app_compass_view(&app, &v);
                compass_checks++;
                PROP((v.heading_d10 == -1 || (v.heading_d10 >= 0 && v.heading_d10 < 3600)) &&
                     v.roll_d10 >= -1800 && v.roll_d10 <= 1800 && v.pitch_d10 >= -900 &&
                     v.pitch_d10 <= 900, "run %d at %u ms: compass %d %d %d", run,
                     (unsigned)ms, v.heading_d10, v.roll_d10, v.pitch_d10);
                float e[3];
                app_fused_euler(&app, e);
                PROP(roll_ok(e[0]) && pitch_ok(e[1]) && (heading_ok(e[2]) ||
                     (!app_dev.has_mag && isfinite(e[2]))), "run %d at %u ms: fused %a %a %a",
                     run, (unsigned)ms, (double)e[0], (double)e[1], (double)e[2]);
            }
        }
        app_type("cal show\ninfo\n");
        in_stream_check = false;
        PROP(text_failures == 0, "run %d (kind %d): printed \"%s\"", run, g.kind,
             first_bad_line);
        PROP(record_failures == 0, "run %d (kind %d, %s): record \"%s\"", run, g.kind,
             streams[run % 5], first_bad_record);
        PROP(records_seen > 0 || samples == 0u, "run %d: no record", run);
    }
    printf("# app: %ld compass views\n", compass_checks);
    prop_end("app outputs");
}

int main(void)
{
    RUN(test_props_units_finite_and_within_full_scale);
    RUN(test_props_calib_apply_finite_for_every_accepted_calibration);
    RUN(test_props_accel_roll_pitch_in_range);
    RUN(test_props_mag_heading_in_range);
    RUN(test_props_wrap360_any_float);
    RUN(test_props_quat_euler_in_range_for_any_quaternion);
    RUN(test_props_gyro_integration_stays_a_unit_rotation);
    RUN(test_props_fusion_random_and_extreme_inputs);
    RUN(test_props_fusion_long_run_stays_unit);
    RUN(test_props_mag_fit_degenerate_sets_refused_or_finite);
    RUN(test_props_cal_proc_results_finite_or_failure);
    RUN(test_props_accel_solve_finite_or_refused);
    RUN(test_props_app_outputs_never_nan_inf_or_out_of_range);
    return unit_summary();
}
