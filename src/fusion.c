/**
 * @file fusion.c
 * @brief Mahony-type quaternion filter with x-io Fusion-style rejection and start-up.
 *
 * Why Mahony and not Madgwick or a Kalman filter: the correction is two cross products and a
 * gain, with no Jacobian and no matrix, so one update costs about a hundred float operations on
 * the ATmega328P; its integral term is exactly a gyro-bias estimator, which we simply gate on
 * stillness. From x-io Fusion we take what makes it robust in practice: the magnetometer only
 * corrects heading (its error is built from east vectors that are both perpendicular to the
 * estimated down axis, so the correction lies along that axis and cannot tilt the estimate),
 * acceleration and magnetic rejection with a hold time and a recovery timeout, and a high-gain
 * start-up after initialising the quaternion straight from the first accelerometer and
 * magnetometer sample.
 *
 * Two rates: fusion_predict() turns q by each gyro sample (about 25 float operations, so it
 * keeps up with the MPU9250's 1 kHz); fusion_correct() runs at the magnetometer's 100 Hz on the
 * mean of the samples since the last one, and leaves its feedback (proportional and integral,
 * times half the sample period) for the predictions to add. With one correction per sample
 * (fusion_update) this is exactly the single-rate filter. The feedback's bandwidth (kp_acc =
 * 0.5 rad/s, about 0.08 Hz) is far below 100 Hz, so the slower correction changes nothing
 * measurable (test_fusion.c runs BROAD both ways).
 *
 * Conventions: q = q(body -> NED), scalar first; v_NED = q (x) v_body (x) q*. The
 * accelerometer gives specific force, so the measured down direction in the body is -f/|f|.
 * Every vector the filter compares is expressed in the body frame; "half" vectors are rows of
 * the rotation matrix divided by two (Mahony's trick: it saves the factor 2 in six products).
 */
#include "fusion.h"

#include <math.h>
#include <stddef.h>

#include "pgm.h"
#include "sensor_angles.h"
#include "status.h"

#define DEG_PER_RAD 57.29577951f
#define RAD_PER_DEG 0.01745329252f
#define GYRO_MAX_DPS 4000.0f    /* twice the MPU9250's largest range: anything above is junk */
#define ACC_MAX_MPS2 2000.0f    /* far above the 16 g range */
#define MAG_MAX_UT 5000.0f      /* AK8963 range is +-4912 uT */
#define BIAS_MAX_RADPS 0.35f    /* 20 deg/s: the MPU9250 ZRO tolerance is +-5 deg/s */
#define MAG_REF_TAU_S 0.25f     /* low-pass of the magnetic reference while it is learned */

const fusion_settings_t fusion_settings_default = {
    .kp_acc = 0.5f,
    .kp_mag = 0.1f,
    .ki = 0.2f,
    .kp_start = 10.0f,
    .start_s = 1.5f,
    .gravity_mps2 = 9.80665f,
    .acc_reject_mps2 = 0.98f,
    .acc_reject_deg = 8.0f,
    .mag_reject_ut = 8.0f,
    .reject_hold_s = 0.1f,
    .recovery_s = 10.0f,
    .still_dps = 5.0f,
    .still_s = 0.5f,
    .declination_deg = 0.0f,
};

static bool is_finite(float x)
{
    return (x == x) && (x <= 3.0e38f) && (x >= -3.0e38f);
}

static float absf(float x)
{
    return (x < 0.0f) ? -x : x;
}

static bool vec_is_valid(const float *v, float max)
{
    if (v == NULL) {
        return false;
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        if (!is_finite(v[i]) || absf(v[i]) > max) {
            return false;
        }
    }
    return true;
}

/*
 * 1/sqrt(x) with one Newton step and the constants of Moroz et al. (2018): relative error below
 * 6.5e-4, which only scales a vector we then use as a direction. Three multiplications instead
 * of a sqrt and a division (about 1,000 AVR cycles). x must be positive and finite.
 */
static float inv_sqrt(float x)
{
    union {
        float f;
        uint32_t i;
    } u;
    u.f = x;
    u.i = 0x5F1FFFF9ul - (u.i >> 1);
    u.f *= 0.703952253f * (2.38924456f - x * u.f * u.f);
    return u.f;
}

/* fusion_reset() clears the floats from q to mag_ref_h as one run (C99 has no static assert:
 * a negative array size fails the build if the layout changes) */
typedef char fusion_reset_check[(offsetof(fusion_t, g_lo2) - offsetof(fusion_t, q) ==
                                 18u * sizeof(float)) ? 1 : -1];

void fusion_reset(fusion_t *f)
{
    float *p = f->q;
    /* q, fb_half, bias_fb and the times and references: one float run, then the flags */
    for (uint8_t i = 0u; i < 18u; i++) {
        *p++ = 0.0f;
    }
    f->q[0] = 1.0f;
    f->flags = 0u;
}

void fusion_init(fusion_t *f, const fusion_settings_t *settings)
{
    f->set = (settings != NULL) ? *settings : fusion_settings_default;
    float g = f->set.gravity_mps2;
    float t = f->set.acc_reject_mps2;
    float lo = (g > t) ? (g - t) : 0.0f;
    float s = (float)sinf(f->set.acc_reject_deg * RAD_PER_DEG);
    f->g_lo2 = lo * lo;
    f->g_hi2 = (g + t) * (g + t);
    f->tilt_sin2 = 0.25f * s * s;   /* compared with |unit x half| ^ 2 */
    fusion_reset(f);
}

/* Size: every float operation is a call with eight argument bytes to load, about 28 bytes of
 * code, so the vector work goes through these few out-of-line helpers (about 12 bytes a call). */

/* cross product o = a x b */
static NOINLINE void cross(const float a[3], const float b[3], float o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static NOINLINE float dot(const float a[3], const float b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* o = v k (o may be v) */
static NOINLINE void scale3(const float v[3], float k, float o[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        *o++ = *v++ * k;
    }
}

/*
 * Row r (0 = north, 1 = east, 2 = down) of R(body -> NED), halved: each entry is
 * q_a q_b +- q_c q_d, minus 1/2 on the diagonal (w^2 + x^2 + y^2 + z^2 = 1).
 * Packed a | b << 2 | c << 4 | d << 6.
 */
static const uint8_t ROW_IDX[3][3] PROGMEM = {
    { 0x50u, 0xC9u, 0x8Du },  /* ww + xx, xy - wz, xz + wy */
    { 0xC9u, 0xA0u, 0x4Eu },  /* xy + wz, ww + yy, yz - wx */
    { 0x8Du, 0x4Eu, 0xF0u }   /* xz - wy, yz + wx, ww + zz */
};
static const uint8_t ROW_NEG[3] PROGMEM = { 0x02u, 0x04u, 0x01u };  /* bit j: minus */

static NOINLINE void half_row(const float q[4], uint8_t r, float o[3])
{
    const uint8_t neg = PGM_READ_U8(&ROW_NEG[r]);
    for (uint8_t j = 0u; j < 3u; j++) {
        const uint8_t e = PGM_READ_U8(&ROW_IDX[r][j]);
        const float u = q[e & 3u] * q[(e >> 2) & 3u];
        const float v = q[(e >> 4) & 3u] * q[e >> 6];
        float x = ((neg >> j) & 1u) ? u - v : u + v;
        if (j == r) {
            x -= 0.5f;
        }
        *o++ = x;
    }
}

/*
 * Attitude straight from one sample: roll and pitch from the accelerometer (paper eqs. 6-7),
 * yaw from the tilt-compensated compass (eqs. 13-14; 0 without a field), then the ZYX
 * quaternion of those angles. The same estimators as the sensors record, and no new code.
 */
static void init_from_sample(fusion_t *f, const float acc[3], const float *mag)
{
    float e[3];
    angles_accel_roll_pitch(acc, &e[0], &e[1]);
    e[2] = (mag != NULL) ? angles_mag_heading(mag, e[0], e[1]) : 0.0f;
    float c[3];
    float s[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        const float h = e[i] * (0.5f * RAD_PER_DEG);
        c[i] = (float)cosf(h);
        s[i] = (float)sinf(h);
    }
    const float cc = c[1] * c[2];
    const float ss = s[1] * s[2];
    const float cs = c[1] * s[2];
    const float sc = s[1] * c[2];
    f->q[0] = c[0] * cc + s[0] * ss;
    f->q[1] = s[0] * cc - c[0] * ss;
    f->q[2] = c[0] * sc + s[0] * cs;
    f->q[3] = c[0] * cs - s[0] * sc;
    f->flags |= FUSION_FLAG_INIT;
}

/*
 * Rejection bookkeeping shared by both aiding sensors. A bad sample holds the rejection for
 * reject_hold_s; rejected time accumulates (x-io Fusion's recovery trigger: +1 per rejected
 * second, -1/9 per accepted second, so it only fires when > 90 % of samples are rejected).
 * When it passes recovery_s the sensor is trusted again for a recovery window of the same
 * length, during which nothing is rejected. Returns true when the sample is to be used.
 * hold points at acc_hold_t or mag_hold_t; the accumulated time (acc_bad_t, mag_bad_t) follows.
 */
static NOINLINE bool gate(const fusion_settings_t *s, bool bad, float dt, float *hold,
                          uint8_t *flags, uint8_t recover_flag, bool *recovered)
{
    float *acc_t = hold + 1;   /* the rejected time follows the hold time in fusion_t */
    *recovered = false;
    if ((*flags & recover_flag) != 0u) {
        *acc_t -= dt;
        if (*acc_t <= 0.0f) {
            *acc_t = 0.0f;
            *flags &= (uint8_t)~recover_flag;
        }
        *hold = 0.0f;
        return true;
    }
    if (bad) {
        *hold = s->reject_hold_s;
        *acc_t += dt;
    } else {
        *hold -= dt;
        *acc_t -= dt * (1.0f / 9.0f);
        if (*acc_t < 0.0f) {
            *acc_t = 0.0f;
        }
    }
    if (*acc_t > s->recovery_s) {
        *flags |= recover_flag;
        *recovered = true;
        *hold = 0.0f;
        return true;
    }
    return !(*hold > 0.0f);
}

#define FLAG_ACC_RECOVER 0x20u
#define FLAG_MAG_RECOVER 0x40u

void fusion_predict(fusion_t *f, const float half_angle_rad[3])
{
    if ((f->flags & FUSION_FLAG_INIT) == 0u) {
        return;
    }
    const float *fb = f->fb_half;
    const float x = half_angle_rad[0] + fb[0];
    const float y = half_angle_rad[1] + fb[1];
    const float z = half_angle_rad[2] + fb[2];
    float *q = f->q;
    const float qw = q[0];
    const float qx = q[1];
    const float qy = q[2];
    const float qz = q[3];
    /* q += q (x) (0, h) */
    q[0] = qw - qx * x - qy * y - qz * z;
    q[1] = qx + qw * x + qy * z - qz * y;
    q[2] = qy + qw * y - qx * z + qz * x;
    q[3] = qz + qw * z + qx * y - qy * x;
}

/* Normalise q; false (and the filter starts over from the next sample) when it is no longer a
 * finite rotation, which only non-finite input could cause. */
static bool normalise_q(fusion_t *f)
{
    float *q = f->q;
    const float n2 = dot(&q[1], &q[1]) + q[0] * q[0];
    float sc;
    if (n2 > 0.98f && n2 < 1.02f) {
        sc = 1.5f - 0.5f * n2;   /* Newton step of 1/sqrt from 1: error 3/8 (n2 - 1)^2 */
    } else if (n2 > 1.0e-12f && is_finite(n2)) {
        sc = 1.0f / (float)sqrtf(n2);
    } else {
        fusion_reset(f);
        return false;
    }
    for (uint8_t i = 0u; i < 4u; i++) {
        *q = *q * sc;
        q++;
    }
    return true;
}

/* Tilt error ea = (measured down) x (estimated down) / 2 from the accelerometer, zero when the
 * sample is rejected. @return whether it was used; *level: |f| is close to g. */
static NOINLINE bool acc_error(fusion_t *f, const float acc[3], const float hd[3], bool start,
                               float dt_s, float ea[3], bool *level)
{
    const float an2 = dot(acc, acc);
    bool used = false;
    bool recovered;
    *level = false;
    if (an2 > 1.0e-6f) {
        float a[3];
        scale3(acc, -inv_sqrt(an2), a);
        cross(a, hd, ea);
        *level = an2 >= f->g_lo2 && an2 <= f->g_hi2;
        const bool bad = !*level || dot(a, hd) < 0.0f || dot(ea, ea) > f->tilt_sin2;
        used = gate(&f->set, bad && !start, dt_s, &f->acc_hold_t, &f->flags, FLAG_ACC_RECOVER,
                    &recovered);
    }
    if (!used) {
        scale3(ea, 0.0f, ea);
    }
    return used;
}

/* Heading error em from the magnetometer: measured east x estimated east, both perpendicular
 * to the estimated down, so em lies along it and never tilts the estimate. Zero when the
 * sample is rejected. @return whether it was used. */
static NOINLINE bool mag_error(fusion_t *f, const float mag[3], const float hd[3], bool start,
                               float dt_s, float em[3])
{
    float m_e[3];
    bool used = false;
    cross(hd, mag, m_e);  /* measured east, times |m_horizontal| / 2 */
    const float eh2 = dot(m_e, m_e);
    if (eh2 > 1.0e-6f) {
        const float inv = inv_sqrt(eh2);
        const float ref[2] = { 2.0f * dot(hd, mag),   /* vertical field (down), uT */
                               2.0f * eh2 * inv };     /* horizontal field, uT */
        float *learned = &f->mag_ref_v;                /* mag_ref_v, mag_ref_h */
        float k = 0.0f;
        if ((f->flags & FUSION_FLAG_MAG_REF) == 0u) {
            k = 1.0f;
        } else if (start) {
            k = dt_s * (1.0f / MAG_REF_TAU_S);
            k = (k > 1.0f) ? 1.0f : k;
        }
        f->flags |= FUSION_FLAG_MAG_REF;
        bool bad = false;
        for (uint8_t i = 0u; i < 2u; i++) {
            learned[i] += k * (ref[i] - learned[i]);
            bad = bad || absf(ref[i] - learned[i]) > f->set.mag_reject_ut;
        }
        bool recovered;
        used = gate(&f->set, bad && !start, dt_s, &f->mag_hold_t, &f->flags, FLAG_MAG_RECOVER,
                    &recovered);
        if (recovered) {
            learned[0] = ref[0];   /* the field has changed for good: learn the new one */
            learned[1] = ref[1];
        }
        if (used) {
            float he[3];   /* estimated east, halved */
            half_row(f->q, 1u, he);
            scale3(m_e, inv, m_e);
            cross(m_e, he, em);
        }
    }
    if (!used) {
        scale3(em, 0.0f, em);
    }
    return used;
}

/* The feedback the next predictions add: bias integral (while still) plus the gains. */
static NOINLINE void feedback(fusion_t *f, const float ea[3], const float em[3], bool start,
                              bool integrate, float dt_s, float sample_dt_s)
{
    const fusion_settings_t *s = &f->set;
    const float ka = 2.0f * (start ? s->kp_start : s->kp_acc);
    const float km = 2.0f * (start ? s->kp_start : s->kp_mag);
    const float ki2 = integrate ? 2.0f * s->ki * dt_s : 0.0f;
    const float half = 0.5f * sample_dt_s;
    float *bias = f->bias_fb;
    float *fb = f->fb_half;
    for (uint8_t i = 0u; i < 3u; i++) {
        float b = *bias + ki2 * (ea[i] + em[i]);
        b = (b > BIAS_MAX_RADPS) ? BIAS_MAX_RADPS : b;
        b = (b < -BIAS_MAX_RADPS) ? -BIAS_MAX_RADPS : b;
        *bias++ = b;
        *fb++ = (b + ka * ea[i] + km * em[i]) * half;
    }
}

void fusion_correct(fusion_t *f, const float *gyr_dps, const float *acc_mps2,
                    const float *mag_ut, float dt_s, float sample_dt_s)
{
    if (!(dt_s > 0.0f && dt_s <= 1.0f)) {
        return;
    }
    const fusion_settings_t *s = &f->set;
    const bool acc_ok = vec_is_valid(acc_mps2, ACC_MAX_MPS2);
    const bool mag_ok = vec_is_valid(mag_ut, MAG_MAX_UT);
    if ((f->flags & FUSION_FLAG_INIT) == 0u || !normalise_q(f)) {
        if (acc_ok) {
            init_from_sample(f, acc_mps2, mag_ok ? mag_ut : NULL);
        }
        return;
    }
    float hd[3];   /* estimated down, halved */
    half_row(f->q, 2u, hd);
    const bool start = f->time_s < s->start_s;
    float ea[3] = { 0.0f, 0.0f, 0.0f };
    float em[3] = { 0.0f, 0.0f, 0.0f };
    bool level = false;
    const bool acc_used = acc_ok && acc_error(f, acc_mps2, hd, start, dt_s, ea, &level);
    const bool mag_used = mag_ok && mag_error(f, mag_ut, hd, start, dt_s, em);

    /* bias integral only while still: rate (bias removed) small and |f| close to g */
    float w[3] = { 0.0f, 0.0f, 0.0f };
    if (vec_is_valid(gyr_dps, GYRO_MAX_DPS)) {
        scale3(gyr_dps, RAD_PER_DEG, w);
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        w[i] += f->bias_fb[i];
    }
    if (level && dot(w, w) < s->still_dps * s->still_dps * (RAD_PER_DEG * RAD_PER_DEG)) {
        if (f->still_t < s->still_s) {
            f->still_t += dt_s;
        }
    } else {
        f->still_t = 0.0f;
    }
    uint8_t fl = (uint8_t)(f->flags & (uint8_t)~(FUSION_FLAG_STILL | FUSION_FLAG_ACC_REJECTED |
                                                  FUSION_FLAG_MAG_REJECTED));
    if (acc_ok && !acc_used) {
        fl |= FUSION_FLAG_ACC_REJECTED;
    }
    if (mag_ok && !mag_used) {
        fl |= FUSION_FLAG_MAG_REJECTED;
    }
    const bool integrate = !start && f->still_t >= s->still_s && (acc_used || mag_used);
    if (integrate) {
        fl |= FUSION_FLAG_STILL;
    }
    f->flags = fl;
    feedback(f, ea, em, start, integrate, dt_s, sample_dt_s);
    if (start) {
        f->time_s += dt_s;
    }
}

void fusion_update(fusion_t *f, const float gyr_dps[3], const float acc_mps2[3],
                   const float mag_ut[3], float dt_s)
{
    fusion_correct(f, gyr_dps, acc_mps2, mag_ut, dt_s, dt_s);
    if (dt_s > 0.0f && dt_s <= 1.0f) {
        float h[3] = { 0.0f, 0.0f, 0.0f };
        if (vec_is_valid(gyr_dps, GYRO_MAX_DPS)) {
            for (uint8_t i = 0u; i < 3u; i++) {
                h[i] = gyr_dps[i] * (0.5f * RAD_PER_DEG) * dt_s;
            }
        }
        fusion_predict(f, h);
        if ((f->flags & FUSION_FLAG_INIT) != 0u) {
            (void)normalise_q(f);   /* a unit q after every step, as callers of one rate expect */
        }
    }
}

void fusion_euler(const fusion_t *f, float *roll_deg, float *pitch_deg, float *yaw_deg)
{
    /* Roll and pitch are those of the estimated gravity, by the accelerometer's own formulas
     * (specific force = -down); yaw is atan2(R10, R00). Between corrections |q| drifts by less
     * than 1e-3, which scales the rows alike and leaves these ratios alone. */
    float d[3];
    float n[3];
    float e[3];
    half_row(f->q, 2u, d);
    half_row(f->q, 1u, e);
    half_row(f->q, 0u, n);
    if (!vec_is_valid(d, 1.0f) || !vec_is_valid(e, 1.0f) || !vec_is_valid(n, 1.0f)) {
        scale3(d, 0.0f, d);   /* cannot happen with clamped inputs: report level, north */
        n[0] = 1.0f;
        e[0] = 0.0f;
    }
    scale3(d, -1.0f, d);
    angles_accel_roll_pitch(d, roll_deg, pitch_deg);
    *yaw_deg = angles_wrap360((float)atan2f(e[0], n[0]) * DEG_PER_RAD +
                              f->set.declination_deg);
}

void fusion_gyro_bias(const fusion_t *f, float bias_dps[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        bias_dps[i] = -f->bias_fb[i] * DEG_PER_RAD;
    }
}
