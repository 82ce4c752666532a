/**
 * @file test_cal_proc.c
 * @brief The calibration procedures fed with synthetic samples: gyro bias while still, restarts
 * when moved, time-out; six faces in any order with repeats and in-between poses; the solution of
 * the six means (offset, scale, cross-axis); the magnetometer fit on a tumbled ellipsoid; abort.
 */
#include <stdlib.h>
#include "cal_proc.h"
#include "imu_units.h"
#include "term.h"
#include "unit.h"

/* what the code under test printed (test/unit.c) */
#define out unit_out
#define out_len unit_out_len
#define sink unit_sink
#define clear unit_out_clear

static double gauss(void)
{
    double u = (rand() + 1.0) / (RAND_MAX + 2.0);
    double v = (rand() + 1.0) / (RAND_MAX + 2.0);
    return sqrt(-2.0 * log(u)) * cos(2.0 * M_PI * v);
}

static calp_t p;
static calib_t cal;
static calib_t next;
static uint32_t now;
static const uint8_t asa[3] = { 128u, 128u, 128u };

/* Feed @p ms of 1 kHz samples of a fixed pose; returns the first non-running event. */
static calp_event_t feed(uint32_t ms, const float acc[3], const float gyr[3], double noise)
{
    for (uint32_t i = 0; i < ms; i++) {
        float a[3];
        float g[3];
        for (int k = 0; k < 3; k++) {
            a[k] = acc[k] + (float)(noise * 0.08 * gauss());
            g[k] = gyr[k] + (float)(noise * 0.1 * gauss());
        }
        const calp_event_t ev = calp_feed(&p, a, g, now++, &cal, &next);
        if (ev != CALP_RUNNING) {
            return ev;
        }
    }
    return CALP_RUNNING;
}

static void setup(void)
{
    term_init(sink);
    clear();
    calib_identity(&cal);
    calp_init(&p);
    now = 1000u;
    srand(1);
}

static void test_calp_gyro_averages_bias_while_still(void)
{
    const float acc[3] = { 0.3f, -0.2f, -9.7f };
    const float bias[3] = { 1.234f, -2.5f, 0.75f };
    setup();
    calp_start(&p, CALP_GYRO, false, asa, now);
    CHECK(strstr(out, "@cal gyro start\r\n") != NULL);
    const uint32_t t0 = now;
    CHECK_EQ_INT(feed(10000u, acc, bias, 1.0), CALP_DONE);
    CHECK(now - t0 < 3000u);  /* 2 s of average plus the first block */
    for (int k = 0; k < 3; k++) {
        CHECK_NEAR(next.gyro_bias_dps[k], bias[k], 0.01);
    }
    CHECK(next.flags & CALIB_HAS_GYRO);
    CHECK(strstr(out, "@cal gyro done bias=1.23") != NULL);
    CHECK(!calp_is_running(&p));
}

static void test_calp_gyro_restarts_when_moved_and_times_out(void)
{
    const float acc[3] = { 0.0f, 0.0f, -9.8f };
    const float still[3] = { 0.5f, 0.5f, 0.5f };
    const float turning[3] = { 30.0f, 0.0f, 0.0f };
    setup();
    calp_start(&p, CALP_GYRO, false, asa, now);
    CHECK_EQ_INT(feed(1500u, acc, still, 1.0), CALP_RUNNING);
    CHECK_EQ_INT(feed(300u, acc, turning, 1.0), CALP_RUNNING);  /* a jump of the mean */
    CHECK(strstr(out, "# Moved") != NULL);
    CHECK_EQ_INT(feed(3000u, acc, still, 1.0), CALP_DONE);
    CHECK_NEAR(next.gyro_bias_dps[0], 0.5, 0.01);  /* the moving part is not in the average */
    /* shaking for ever: timeout after 30 s, nothing changes */
    setup();
    calp_start(&p, CALP_GYRO, false, asa, now);
    calp_event_t ev = CALP_RUNNING;
    for (int i = 0; i < 400 && ev == CALP_RUNNING; i++) {
        const float w[3] = { (i % 2) ? 20.0f : -20.0f, 0.0f, 0.0f };
        ev = feed(100u, acc, w, 1.0);
    }
    CHECK_EQ_INT(ev, CALP_FAILED);
    CHECK(strstr(out, "@cal gyro failed reason=timeout") != NULL);
    CHECK(now - 1000u >= 30000u && now - 1000u < 31000u);
}

/* The accelerometer of a board with bias b and matrix S (raw = S f + b). */
static void sensor(const double s[3][3], const double b[3], const double f[3], float raw[3])
{
    for (int i = 0; i < 3; i++) {
        raw[i] = (float)(s[i][0] * f[0] + s[i][1] * f[1] + s[i][2] * f[2] + b[i]);
    }
}

static const double S[3][3] = { { 1.02, 0.015, -0.01 }, { 0.008, 0.97, 0.02 },
                                { -0.012, 0.005, 1.01 } };
static const double B[3] = { 0.4, -0.55, 0.3 };

static void face_force(int face, double f[3])
{
    const double g = 9.80665;
    f[0] = f[1] = f[2] = 0.0;
    f[face / 2] = (face % 2 == 0) ? -g : g;  /* face k+: axis k down, force up = -g e_k */
}

static void test_calp_accel_six_faces_any_order(void)
{
    const float zero[3] = { 0.0f, 0.0f, 0.0f };
    const int order[] = { 4, 1, 4, 2, 5, 0, 3 };  /* z+ x- z+(again) y+ z- x+ y- */
    setup();
    calp_start(&p, CALP_ACCEL, false, asa, now);
    CHECK(strstr(out, "# Left: x+ x- y+ y- z+ z-") != NULL);
    calp_event_t ev = CALP_RUNNING;
    for (unsigned i = 0; i < sizeof order / sizeof order[0]; i++) {
        double f[3];
        float raw[3];
        face_force(order[i], f);
        sensor(S, B, f, raw);
        const float moving[3] = { 40.0f, 0.0f, 0.0f };
        ev = feed(300u, raw, moving, 1.0);  /* turning to the face */
        CHECK_EQ_INT(ev, CALP_RUNNING);
        ev = feed(1600u, raw, zero, 1.0);   /* then held still */
    }
    CHECK_EQ_INT(ev, CALP_DONE);
    CHECK(strstr(out, "@cal accel face z+\r\n") != NULL);
    CHECK(strstr(out, "# Face z+ done") != NULL);
    CHECK(strstr(out, "(2 of 6). Left: x+ y+ y- z-") != NULL);
    CHECK(strstr(out, "@cal accel done offset=") != NULL);
    /* calibrated = M (raw - b) gives back the true force in every direction */
    const double tests[][3] = { { 0, 0, -9.80665 }, { 5, 5, -6.9 }, { -9.8, 0, 0 } };
    for (int t = 0; t < 3; t++) {
        float raw[3];
        float c[3];
        sensor(S, B, tests[t], raw);
        calib_apply(next.accel_offset_mps2, next.accel_m, raw, c);
        for (int k = 0; k < 3; k++) {
            CHECK_NEAR(c[k], tests[t][k], 0.005);
        }
    }
    CHECK(next.flags & CALIB_HAS_ACCEL);
}

static void test_calp_accel_prompts_between_faces(void)
{
    const float zero[3] = { 0.0f, 0.0f, 0.0f };
    setup();
    calp_start(&p, CALP_ACCEL, false, asa, now);
    /* 30 degrees of roll: no face */
    const float tilted[3] = { 0.0f, -4.9f, -8.49f };
    CHECK_EQ_INT(feed(2000u, tilted, zero, 1.0), CALP_RUNNING);
    CHECK(strstr(out, "# Not on a face: 30 deg off") != NULL);
    CHECK(strstr(out, "@cal accel face") == NULL);
    /* 5 degrees off z+ is still a face */
    const float near[3] = { 0.0f, -0.855f, -9.77f };
    CHECK_EQ_INT(feed(2000u, near, zero, 1.0), CALP_RUNNING);
    CHECK(strstr(out, "@cal accel face z+") != NULL);
    calp_abort(&p);
    CHECK(strstr(out, "@cal accel failed reason=aborted") != NULL);
    CHECK(!calp_is_running(&p));
}

static void test_calp_accel_solve_recovers_the_model_exactly(void)
{
    float mean[6][3];
    float off[3];
    float m[3][3];
    for (int face = 0; face < 6; face++) {
        double f[3];
        face_force(face, f);
        sensor(S, B, f, mean[face]);
    }
    CHECK(calp_accel_solve(mean, off, m));
    for (int i = 0; i < 3; i++) {
        CHECK_NEAR(off[i], B[i], 1e-5);
    }
    /* m * S = identity */
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            double v = 0.0;
            for (int k = 0; k < 3; k++) {
                v += (double)m[i][k] * S[k][j];
            }
            CHECK_NEAR(v, i == j ? 1.0 : 0.0, 1e-5);
        }
    }
    /* faces that cannot come from a sensor (swapped sign) are refused */
    float bad[6][3];
    memcpy(bad, mean, sizeof bad);
    for (int k = 0; k < 3; k++) {
        const float tmp = bad[0][k];
        bad[0][k] = bad[1][k];
        bad[1][k] = tmp;
    }
    CHECK(!calp_accel_solve(bad, off, m));
}

static void test_calp_mag_fits_tumbled_ellipsoid(void)
{
    const float zero[3] = { 0.0f, 0.0f, -9.8f };
    const double centre[3] = { 150.0, -80.0, 40.0 };   /* counts */
    const double w[3][3] = { { 1.08, 0.05, -0.03 }, { 0.05, 0.93, 0.04 }, { -0.03, 0.04, 1.0 } };
    setup();
    calp_start(&p, CALP_MAG, false, asa, now);
    CHECK(strstr(out, "@cal mag start") != NULL);
    calp_event_t ev = CALP_RUNNING;
    for (int i = 0; i < 60000 && ev == CALP_RUNNING; i++) {
        if (i % 10 == 0) {
            /* a point of the sphere of directions, radius 320 counts (48 uT) */
            const double t = i * 0.0005;
            const double th = acos(1.0 - 2.0 * fmod(t * 0.37, 1.0));
            const double ph = t * 7.3;
            const double u[3] = { sin(th) * cos(ph), sin(th) * sin(ph), cos(th) };
            int16_t c[3];
            for (int k = 0; k < 3; k++) {
                const double v = 320.0 * (w[k][0] * u[0] + w[k][1] * u[1] + w[k][2] * u[2]);
                c[k] = (int16_t)lrint(v + centre[k] + 1.5 * gauss());
            }
            calp_feed_mag(&p, c);
        }
        ev = calp_feed(&p, zero, zero, now++, &cal, &next);
    }
    CHECK_EQ_INT(ev, CALP_DONE);
    CHECK(strstr(out, "@cal mag progress 50") != NULL);
    CHECK(strstr(out, "@cal mag done offset=") != NULL);
    CHECK(now - 1000u < 60000u);
    /* body frame: (y, -x, z) of the AK8963's, times 4912/32760 uT per count */
    const double lsb = 4912.0 / 32760.0;
    CHECK_NEAR(next.mag_offset_ut[0], centre[1] * lsb, 0.3);
    CHECK_NEAR(next.mag_offset_ut[1], -centre[0] * lsb, 0.3);
    CHECK_NEAR(next.mag_offset_ut[2], centre[2] * lsb, 0.3);
    CHECK(next.flags & CALIB_HAS_MAG);
    CHECK(next.mag_field_ut > 40.0f && next.mag_field_ut < 56.0f);
}

static void test_calp_mag_refuses_one_sided_data(void)
{
    const float zero[3] = { 0.0f, 0.0f, -9.8f };
    setup();
    calp_start(&p, CALP_MAG, false, asa, now);
    calp_event_t ev = CALP_RUNNING;
    for (int i = 0; i < 100000 && ev == CALP_RUNNING; i++) {
        if (i % 10 == 0) {
            /* only turned about z: a circle, never the whole sphere */
            const double ph = i * 0.001;
            const int16_t c[3] = { (int16_t)lrint(300.0 * cos(ph)), (int16_t)lrint(300.0 * sin(ph)),
                                   (int16_t)lrint(100.0 + 2.0 * gauss()) };
            calp_feed_mag(&p, c);
        }
        ev = calp_feed(&p, zero, zero, now++, &cal, &next);
    }
    CHECK_EQ_INT(ev, CALP_FAILED);
    CHECK(strstr(out, "@cal mag failed reason=coverage") != NULL);
}

static void test_calp_all_chains_gyro_accel_mag(void)
{
    const float acc[3] = { 0.0f, 0.0f, -9.8f };
    const float zero[3] = { 0.0f, 0.0f, 0.0f };
    setup();
    calp_start(&p, CALP_MAG, true, asa, now);  /* chain: the sensor argument is ignored */
    CHECK(strstr(out, "@cal gyro start") != NULL);
    CHECK_EQ_INT(feed(5000u, acc, zero, 1.0), CALP_DONE);
    CHECK(calp_is_running(&p));
    CHECK(calp_scratch(&p) != NULL);  /* between two procedures: the area is free for a save */
    CHECK_EQ_INT(feed(1u, acc, zero, 1.0), CALP_RUNNING);
    CHECK(strstr(out, "@cal accel start") != NULL);
    CHECK(calp_scratch(&p) == NULL);
    calp_abort(&p);
    CHECK(strstr(out, "@cal accel failed reason=aborted") != NULL);
    CHECK(!calp_is_running(&p));
}

int main(void)
{
    RUN(test_calp_gyro_averages_bias_while_still);
    RUN(test_calp_gyro_restarts_when_moved_and_times_out);
    RUN(test_calp_accel_six_faces_any_order);
    RUN(test_calp_accel_prompts_between_faces);
    RUN(test_calp_accel_solve_recovers_the_model_exactly);
    RUN(test_calp_mag_fits_tumbled_ellipsoid);
    RUN(test_calp_mag_refuses_one_sided_data);
    RUN(test_calp_all_chains_gyro_accel_mag);
    return unit_summary();
}
