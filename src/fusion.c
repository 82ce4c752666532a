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
 * Conventions: q = q(body -> NED), scalar first; v_NED = q (x) v_body (x) q*. The
 * accelerometer gives specific force, so the measured down direction in the body is -f/|f|.
 * Every vector the filter compares is expressed in the body frame; "half" vectors are rows of
 * the rotation matrix divided by two (Mahony's trick: it saves the factor 2 in six products).
 */
#include "fusion.h"

#include <math.h>
#include <stddef.h>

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

void fusion_reset(fusion_t *f)
{
    f->q[0] = 1.0f;
    f->q[1] = 0.0f;
    f->q[2] = 0.0f;
    f->q[3] = 0.0f;
    f->bias_fb[0] = 0.0f;
    f->bias_fb[1] = 0.0f;
    f->bias_fb[2] = 0.0f;
    f->time_s = 0.0f;
    f->still_t = 0.0f;
    f->acc_hold_t = 0.0f;
    f->acc_bad_t = 0.0f;
    f->mag_hold_t = 0.0f;
    f->mag_bad_t = 0.0f;
    f->mag_ref_v = 0.0f;
    f->mag_ref_h = 0.0f;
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

/* cross product o = a x b */
static void cross(const float a[3], const float b[3], float o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static float dot(const float a[3], const float b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* Normalise in place with an exact sqrt (start-up only); false when too short. */
static bool normalise(float v[3])
{
    float n2 = dot(v, v);
    if (!(n2 > 1.0e-12f) || !is_finite(n2)) {
        return false;
    }
    float inv = 1.0f / (float)sqrtf(n2);
    v[0] *= inv;
    v[1] *= inv;
    v[2] *= inv;
    return true;
}

/*
 * Attitude straight from one sample: the rows of R(body -> NED) are north, east and down seen
 * in the body. Down = -f; east = down x m (the field's vertical part drops out); north =
 * east x down. Without a usable field, body x (or y) stands in for north: yaw 0.
 */
static bool init_from_sample(fusion_t *f, const float acc[3], const float *mag)
{
    float d[3] = { -acc[0], -acc[1], -acc[2] };
    float e[3];
    float n[3];
    if (!normalise(d)) {
        return false;
    }
    if (mag != NULL) {
        cross(d, mag, e);
    }
    if (mag == NULL || !normalise(e)) {
        static const float x_axis[3] = { 1.0f, 0.0f, 0.0f };
        static const float y_axis[3] = { 0.0f, 1.0f, 0.0f };
        cross(d, x_axis, e);
        if (!normalise(e)) {
            cross(d, y_axis, e);
            (void)normalise(e);
        }
    }
    cross(e, d, n);
    /* Shepperd's method on R = [n; e; d] (rows), always dividing by the largest term */
    float tr = n[0] + e[1] + d[2];
    float w;
    float x;
    float y;
    float z;
    if (tr > 0.0f) {
        float s = 2.0f * (float)sqrtf(tr + 1.0f);
        w = 0.25f * s;
        x = (d[1] - e[2]) / s;
        y = (n[2] - d[0]) / s;
        z = (e[0] - n[1]) / s;
    } else if (n[0] > e[1] && n[0] > d[2]) {
        float s = 2.0f * (float)sqrtf(1.0f + n[0] - e[1] - d[2]);
        w = (d[1] - e[2]) / s;
        x = 0.25f * s;
        y = (n[1] + e[0]) / s;
        z = (n[2] + d[0]) / s;
    } else if (e[1] > d[2]) {
        float s = 2.0f * (float)sqrtf(1.0f + e[1] - n[0] - d[2]);
        w = (n[2] - d[0]) / s;
        x = (n[1] + e[0]) / s;
        y = 0.25f * s;
        z = (e[2] + d[1]) / s;
    } else {
        float s = 2.0f * (float)sqrtf(1.0f + d[2] - n[0] - e[1]);
        w = (e[0] - n[1]) / s;
        x = (n[2] + d[0]) / s;
        y = (e[2] + d[1]) / s;
        z = 0.25f * s;
    }
    float q[3] = { x, y, z };
    float n2 = w * w + dot(q, q);
    if (!(n2 > 0.5f) || !is_finite(n2)) {
        return false;
    }
    float inv = 1.0f / (float)sqrtf(n2);
    f->q[0] = w * inv;
    f->q[1] = x * inv;
    f->q[2] = y * inv;
    f->q[3] = z * inv;
    f->flags |= FUSION_FLAG_INIT;
    return true;
}

/*
 * Rejection bookkeeping shared by both aiding sensors. A bad sample holds the rejection for
 * reject_hold_s; rejected time accumulates (x-io Fusion's recovery trigger: +1 per rejected
 * second, -1/9 per accepted second, so it only fires when > 90 % of samples are rejected).
 * When it passes recovery_s the sensor is trusted again for a recovery window of the same
 * length, during which nothing is rejected. Returns true when the sample is to be used.
 */
static bool gate(const fusion_settings_t *s, bool bad, float dt, float *hold, float *acc_t,
                 uint8_t *flags, uint8_t recover_flag, bool *recovered)
{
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

void fusion_update(fusion_t *f, const float gyr_dps[3], const float acc_mps2[3],
                   const float mag_ut[3], float dt_s)
{
    if (!(dt_s > 0.0f && dt_s <= 1.0f)) {
        return;
    }
    const fusion_settings_t *s = &f->set;
    bool acc_ok = vec_is_valid(acc_mps2, ACC_MAX_MPS2);
    bool mag_ok = vec_is_valid(mag_ut, MAG_MAX_UT);
    if ((f->flags & FUSION_FLAG_INIT) == 0u) {
        if (acc_ok) {
            (void)init_from_sample(f, acc_mps2, mag_ok ? mag_ut : NULL);
        }
        return;
    }

    float w[3] = { 0.0f, 0.0f, 0.0f };
    if (vec_is_valid(gyr_dps, GYRO_MAX_DPS)) {
        w[0] = gyr_dps[0] * RAD_PER_DEG + f->bias_fb[0];
        w[1] = gyr_dps[1] * RAD_PER_DEG + f->bias_fb[1];
        w[2] = gyr_dps[2] * RAD_PER_DEG + f->bias_fb[2];
    }
    float qw = f->q[0];
    float qx = f->q[1];
    float qy = f->q[2];
    float qz = f->q[3];
    /* estimated down (third row of R) and east (second row), halved */
    float hd[3] = { qx * qz - qw * qy, qw * qx + qy * qz, qw * qw - 0.5f + qz * qz };

    bool start = f->time_s < s->start_s;
    float ea[3] = { 0.0f, 0.0f, 0.0f };
    float em[3] = { 0.0f, 0.0f, 0.0f };
    bool acc_used = false;
    bool acc_level = false;
    bool recovered;

    if (acc_ok) {
        float an2 = dot(acc_mps2, acc_mps2);
        if (an2 > 1.0e-6f) {
            float inv = -inv_sqrt(an2);
            float a[3] = { acc_mps2[0] * inv, acc_mps2[1] * inv, acc_mps2[2] * inv };
            cross(a, hd, ea);
            acc_level = an2 >= f->g_lo2 && an2 <= f->g_hi2;
            bool bad = !acc_level || dot(a, hd) < 0.0f || dot(ea, ea) > f->tilt_sin2;
            acc_used = gate(s, bad && !start, dt_s, &f->acc_hold_t, &f->acc_bad_t, &f->flags,
                            FLAG_ACC_RECOVER, &recovered);
            if (!acc_used) {
                ea[0] = 0.0f;
                ea[1] = 0.0f;
                ea[2] = 0.0f;
            }
        }
    }

    bool mag_used = false;
    if (mag_ok) {
        float m_e[3];
        cross(hd, mag_ut, m_e);  /* measured east, times |m_horizontal| / 2 */
        float eh2 = dot(m_e, m_e);
        if (eh2 > 1.0e-6f) {
            float inv = inv_sqrt(eh2);
            float h = 2.0f * eh2 * inv;              /* horizontal field, uT */
            float v = 2.0f * dot(hd, mag_ut);        /* vertical field (down), uT */
            if (start || (f->flags & FUSION_FLAG_MAG_REF) == 0u) {
                float k = ((f->flags & FUSION_FLAG_MAG_REF) == 0u) ? 1.0f
                          : dt_s * (1.0f / MAG_REF_TAU_S);
                k = (k > 1.0f) ? 1.0f : k;
                f->mag_ref_v += k * (v - f->mag_ref_v);
                f->mag_ref_h += k * (h - f->mag_ref_h);
                f->flags |= FUSION_FLAG_MAG_REF;
            }
            bool bad = absf(v - f->mag_ref_v) > s->mag_reject_ut
                       || absf(h - f->mag_ref_h) > s->mag_reject_ut;
            mag_used = gate(s, bad && !start, dt_s, &f->mag_hold_t, &f->mag_bad_t, &f->flags,
                            FLAG_MAG_RECOVER, &recovered);
            if (recovered) {
                f->mag_ref_v = v;   /* the field has changed for good: learn the new one */
                f->mag_ref_h = h;
            }
            if (mag_used) {
                float he[3] = { qx * qy + qw * qz, qw * qw - 0.5f + qy * qy, qy * qz - qw * qx };
                m_e[0] *= inv;
                m_e[1] *= inv;
                m_e[2] *= inv;
                cross(m_e, he, em);
            }
        }
    }

    /* bias integral only while still: rate (bias removed) small and |f| close to g */
    if (acc_level && dot(w, w) < s->still_dps * s->still_dps * (RAD_PER_DEG * RAD_PER_DEG)) {
        if (f->still_t < s->still_s) {
            f->still_t += dt_s;
        }
    } else {
        f->still_t = 0.0f;
    }
    float ka = 2.0f * (start ? s->kp_start : s->kp_acc);
    float km = 2.0f * (start ? s->kp_start : s->kp_mag);
    f->flags &= (uint8_t)~(FUSION_FLAG_STILL | FUSION_FLAG_ACC_REJECTED | FUSION_FLAG_MAG_REJECTED);
    f->flags |= (uint8_t)((acc_ok && !acc_used) ? FUSION_FLAG_ACC_REJECTED : 0u);
    f->flags |= (uint8_t)((mag_ok && !mag_used) ? FUSION_FLAG_MAG_REJECTED : 0u);
    bool integrate = !start && f->still_t >= s->still_s && (acc_used || mag_used);
    if (integrate) {
        f->flags |= FUSION_FLAG_STILL;
    }
    float ki2 = 2.0f * s->ki * dt_s;
    for (uint8_t i = 0u; i < 3u; i++) {
        if (integrate) {
            float b = f->bias_fb[i] + ki2 * (ea[i] + em[i]);
            b = (b > BIAS_MAX_RADPS) ? BIAS_MAX_RADPS : b;
            f->bias_fb[i] = (b < -BIAS_MAX_RADPS) ? -BIAS_MAX_RADPS : b;
        }
        w[i] = (w[i] + ka * ea[i] + km * em[i]) * (0.5f * dt_s);
    }

    /* q += 1/2 q (x) (0, w) dt */
    float nw = qw - qx * w[0] - qy * w[1] - qz * w[2];
    float nx = qx + qw * w[0] + qy * w[2] - qz * w[1];
    float ny = qy + qw * w[1] - qx * w[2] + qz * w[0];
    float nz = qz + qw * w[2] + qx * w[1] - qy * w[0];
    float n2 = nw * nw + nx * nx + ny * ny + nz * nz;
    float sc;
    if (n2 > 0.98f && n2 < 1.02f) {
        sc = 1.5f - 0.5f * n2;   /* Newton step of 1/sqrt from 1: error 3/8 (n2 - 1)^2 */
    } else if (n2 > 1.0e-12f && is_finite(n2)) {
        sc = 1.0f / (float)sqrtf(n2);
    } else {
        return;                  /* cannot happen with clamped inputs; keep the old state */
    }
    f->q[0] = nw * sc;
    f->q[1] = nx * sc;
    f->q[2] = ny * sc;
    f->q[3] = nz * sc;
    if (start) {
        f->time_s += dt_s;
    }
}

void fusion_euler(const fusion_t *f, float *roll_deg, float *pitch_deg, float *yaw_deg)
{
    float w = f->q[0];
    float x = f->q[1];
    float y = f->q[2];
    float z = f->q[3];
    float sp = 2.0f * (w * y - x * z);
    sp = (sp > 1.0f) ? 1.0f : ((sp < -1.0f) ? -1.0f : sp);
    float roll = (float)atan2f(2.0f * (w * x + y * z), 1.0f - 2.0f * (x * x + y * y)) * DEG_PER_RAD;
    float pitch = (float)asinf(sp) * DEG_PER_RAD;
    float yaw = (float)atan2f(2.0f * (w * z + x * y), 1.0f - 2.0f * (y * y + z * z)) * DEG_PER_RAD;
    yaw += f->set.declination_deg;
    if (!is_finite(yaw) || yaw > 1.0e4f || yaw < -1.0e4f) {
        yaw = 0.0f;
    }
    while (yaw >= 360.0f) {
        yaw -= 360.0f;
    }
    while (yaw < 0.0f) {
        yaw += 360.0f;
    }
    *roll_deg = (roll <= -180.0f) ? 180.0f : roll;   /* PROTOCOL.md: roll in (-180, 180] */
    *pitch_deg = pitch;
    *yaw_deg = (yaw >= 360.0f) ? 0.0f : yaw;
}

void fusion_gyro_bias(const fusion_t *f, float bias_dps[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        bias_dps[i] = -f->bias_fb[i] * DEG_PER_RAD;
    }
}
