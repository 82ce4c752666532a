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

#include <string.h>

#include "fvm.h"
#include "pgm.h"
#include "sensor_angles.h"
#include "status.h"

#define DEG_PER_RAD 57.29577951f
#define RAD_PER_DEG 0.01745329252f
#define GYRO_MAX_DPS 4000.0f    /* twice the MPU9250's largest range: anything above is junk */
#define ACC_MAX_MPS2 2000.0f    /* far above the 16 g range */
#define MAG_MAX_UT 5000.0f      /* AK8963 range is +-4912 uT */
#define MAG_REF_TAU_S 0.25f     /* low-pass of the magnetic reference while it is learned */


/* The bits of a float: for x >= 0 (and +NaN, +inf) their order as integers is that of the
 * values, so a comparison of two floats whose signs are known costs an integer compare instead
 * of a float call; a NaN or inf has larger bits (with the sign cleared) than any finite value. */
static uint32_t fbits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

#define ABS_BITS(u) ((u) & 0x7FFFFFFFul)

/* v != NULL and |v[i]| <= max for each (so finite), max finite */
static bool vec_is_valid(const float *v, float max)
{
    if (v == NULL) {
        return false;
    }
    const uint32_t m = fbits(max);
    for (uint8_t i = 0u; i < 3u; i++) {
        if (ABS_BITS(fbits(*v++)) > m) {
            return false;
        }
    }
    return true;
}

/* fusion_reset() clears the floats from q to down_prev as one run (C99 has no static assert:
 * a negative array size fails the build if the layout changes) */
typedef char fusion_reset_check[(offsetof(fusion_t, g_lo2) - offsetof(fusion_t, q) ==
                                 21u * sizeof(float)) ? 1 : -1];

void fusion_reset(fusion_t *f)
{
    float *p = f->q;
    /* q, fb_half, bias_fb and the times and references: one float run, then the flags */
    for (uint8_t i = 0u; i < 21u; i++) {
        *p++ = 0.0f;
    }
    f->q[0] = 1.0f;
    f->flags = 0u;
}

/* The thresholds the programs compare with, worked out by the compiler (constant expressions:
 * no code); sin(FUSION_ACC_REJECT_DEG) is the one value C cannot fold, written out here and
 * checked by test_fusion.c against sin(). */
#define FUSION_SIN_ACC_REJECT 0.139173101f   /* sin(8 deg) */
#define ACC_LO (FUSION_GRAVITY_MPS2 - FUSION_ACC_REJECT_MPS2)
#define ACC_HI (FUSION_GRAVITY_MPS2 + FUSION_ACC_REJECT_MPS2)
#define STILL_W (FUSION_STILL_DPS * RAD_PER_DEG)
static const float LIMITS[5] PROGMEM = {
    ACC_LO * ACC_LO, ACC_HI * ACC_HI,
    0.25f * FUSION_SIN_ACC_REJECT * FUSION_SIN_ACC_REJECT,   /* vs |unit x half|^2 */
    STILL_W * STILL_W, FUSION_MAG_REJECT_UT
};
typedef char fusion_limits_check[(offsetof(fusion_t, mag_reject_ut) - offsetof(fusion_t, g_lo2) ==
                                  4u * sizeof(float)) ? 1 : -1];

void fusion_init(fusion_t *f)
{
    memcpy_P(&f->g_lo2, LIMITS, sizeof LIMITS);
    fusion_reset(f);
}

/*
 * The arithmetic runs on the float stack machine (fvm.h): one byte per operand or operator in
 * flash instead of a call of about 28 bytes. Register names: the fusion_t floats are bank a
 * (their index is their offset / 4), the scratch of one call is bank b.
 */
#define FR(m) ((uint8_t)(offsetof(fusion_t, m) / sizeof(float)))
enum {
    Q0 = FR(q[0]), Q1 = FR(q[1]), Q2 = FR(q[2]), Q3 = FR(q[3]),
    FB0 = FR(fb_half[0]), FB1 = FR(fb_half[1]), FB2 = FR(fb_half[2]),
    B0 = FR(bias_fb[0]), B1 = FR(bias_fb[1]), B2 = FR(bias_fb[2]), TIME = FR(time_s),
    STILL_T = FR(still_t), REFV = FR(mag_ref_v), REFH = FR(mag_ref_h),
    DP0 = FR(down_prev[0]), DP1 = FR(down_prev[1]), DP2 = FR(down_prev[2]), GLO2 = FR(g_lo2), GHI2 = FR(g_hi2),
    TILT2 = FR(tilt_sin2),
    STILL2 = FR(still2), MAG_REJ = FR(mag_reject_ut)
};
/* The scratch of fusion_correct(), bank b: the inputs and the intermediate vectors (the
 * programs' constants are the machine's own, FVM_K_*). */
enum {
    AX = FVM_SPLIT, AY, AZ,    /* acceleration, then the measured down, unit */
    S0,                        /* a scalar from C */
    DT,                        /* dt_s (0 for P_FEEDBACK after the start-up: time_s += DT) */
    KI2,                       /* P_FEEDBACK's bias gain: dt_s while still or 0 (memset) */
    T0, T1, T2,                /* measured east (mag), then east, halved; temporaries */
    EAX, EAY, EAZ,             /* tilt error */
    MX, MY, MZ,                /* field, uT */
    WX, WY, WZ,                /* rate, deg/s, then rad/s with the bias removed */
    HX, HY, HZ,                /* a row of R, halved: down (or north) */
    EMX, EMY, EMZ              /* heading error */
};
/* the gains of feedback(), set by C into the temporaries */
#define KA T0
#define KM T1
#define HALF S0
/* The registers C reads or writes come first in the scratch (A at its start, then the scalars,
 * the gains, ea, m): on the AVR an offset below 64 bytes from a pointer is one instruction, a
 * larger one three. q must be first: the quaternion programs also run on a bare q[4]. */
typedef char fusion_scratch_check[(EMZ < 64 && FR(mag_reject_ut) < FVM_SPLIT &&
                                   FR(q[0]) == 0) ? 1 : -1];
#define SCRATCH_N (EMZ + 1 - FVM_SPLIT)

/* The quaternion programs run on a bare q[4] (bank a) with scratch of their own, numbered from
 * the start of bank b so that their callers' arrays are small (they sit on deep stack paths:
 * the gyro-only integration, the records, the compass). */
enum {
    QN = FVM_SPLIT,            /* quat_normalise: |q|^2, then the scale */
    QD0 = FVM_SPLIT, QD1, QD2, /* quat_euler: minus the down row (a specific force) */
    QN0, QN1, QN2,             /* ... the north row */
    QE0, QE1, QE2,             /* ... the east row */
    QYAW,                      /* ... the yaw, degrees */
    QC0 = FVM_SPLIT, QC1, QC2, /* quat_from_euler: the angles, then the half angles' cosines */
    QS0, QS1, QS2,             /* ... sines */
    QCC, QSS, QCS, QSC         /* ... their products */
};
#define QNORM_N 1u
#define QEULER_N (QYAW + 1u - FVM_SPLIT)
#define QFROM_N (QSC + 1u - FVM_SPLIT)

/* o = u x v, o distinct from u and v: fvm code, 24 bytes, written out where it is needed */
#define CROSS(u0, u1, u2, v0, v1, v2, o0, o1, o2)                             \
    u1, v2, FVM_MUL, u2, v1, FVM_MUL, FVM_SUB, FVM_ST(o0),                    \
    u2, v0, FVM_MUL, u0, v2, FVM_MUL, FVM_SUB, FVM_ST(o1),                    \
    u0, v1, FVM_MUL, u1, v0, FVM_MUL, FVM_SUB, FVM_ST(o2)
#define DOT(u0, u1, u2, v0, v1, v2) \
    u0, v0, FVM_MUL, u1, v1, FVM_MUL, FVM_ADD, u2, v2, FVM_MUL, FVM_ADD
/* row r of R(body -> NED) halved: entries q_a q_b +- q_c q_d, minus 1/2 on the diagonal */
#define PROD(a, b, c, d, op) a, b, FVM_MUL, c, d, FVM_MUL, op
#define ROW_DOWN(o0, o1, o2)                                                         \
    PROD(Q1, Q3, Q0, Q2, FVM_SUB), FVM_ST(o0), PROD(Q2, Q3, Q0, Q1, FVM_ADD), FVM_ST(o1), \
    PROD(Q0, Q0, Q3, Q3, FVM_ADD), FVM_K_HALF, FVM_SUB, FVM_ST(o2)
#define ROW_EAST(o0, o1, o2)                                                         \
    PROD(Q1, Q2, Q0, Q3, FVM_ADD), FVM_ST(o0), PROD(Q0, Q0, Q2, Q2, FVM_ADD),           \
    FVM_K_HALF, FVM_SUB, FVM_ST(o1), PROD(Q2, Q3, Q0, Q1, FVM_SUB), FVM_ST(o2)
#define ROW_NORTH(o0, o1, o2)                                                        \
    PROD(Q0, Q0, Q1, Q1, FVM_ADD), FVM_K_HALF, FVM_SUB, FVM_ST(o0),                     \
    PROD(Q1, Q2, Q0, Q3, FVM_SUB), FVM_ST(o1), PROD(Q1, Q3, Q0, Q2, FVM_ADD), FVM_ST(o2)
#define SCALE3(x, y, z, k)                                                           \
    x, k, FVM_MUL, FVM_ST(x), y, k, FVM_MUL, FVM_ST(y), z, k, FVM_MUL, FVM_ST(z)


/* |acc|^2 into T1 and S0 */
static const uint8_t P_ACC_N2[] PROGMEM = {
    DOT(AX, AY, AZ, AX, AY, AZ), FVM_DUP, FVM_ST(T1), FVM_ST(S0), FVM_END
};
/* a = -acc S0 (S0 = 1/|acc|), ea = a x hd; flags: bit 3 |acc|^2 (T1) < g_lo2, bit 2 |acc|^2 >
 * g_hi2, bit 1 the measured and the estimated down disagree by more than 90 deg, bit 0
 * |ea|^2 > tilt_sin2 */
static const uint8_t P_ACC_ERR[] PROGMEM = {
    GLO2, T1, FVM_GT, T1, GHI2, FVM_GT, S0, FVM_NEG, FVM_ST(S0),
    SCALE3(AX, AY, AZ, S0), CROSS(AX, AY, AZ, HX, HY, HZ, EAX, EAY, EAZ),
    FVM_K_0, DOT(AX, AY, AZ, HX, HY, HZ), FVM_GT, DOT(EAX, EAY, EAZ, EAX, EAY, EAZ), TILT2,
    FVM_GT, FVM_END
};
/* measured east T = hd x m; the measured field's vertical (2 hd . m) into MX (m is not
 * needed after this, nor hd), |T|^2 into HX and S0 */
static const uint8_t P_MAG_EAST[] PROGMEM = {
    CROSS(HX, HY, HZ, MX, MY, MZ, T0, T1, T2), DOT(HX, HY, HZ, MX, MY, MZ), FVM_K_2, FVM_MUL,
    FVM_ST(MX), DOT(T0, T1, T2, T0, T1, T2), FVM_DUP, FVM_ST(HX), FVM_ST(S0), FVM_END
};
/* the measured field's horizontal (2 |T|^2 S0 = 2 |T|: S0 = 1/|T| now) into MY; learned += k
 * (measured - learned), k = min(4 MZ, 1) (MZ is dt while the reference is learned, 0 after, 1
 * for the first one: a low-pass of MAG_REF_TAU_S = 1/4 s); then MX, MY = measured - learned,
 * and the flags say which of them exceeds mag_reject_ut */
static const uint8_t P_MAG_LEARN[] PROGMEM = {
    HX, S0, FVM_MUL, FVM_K_2, FVM_MUL, FVM_ST(MY),
    MZ, FVM_K_2, FVM_K_2, FVM_MUL, FVM_MUL, FVM_K_1, FVM_MIN, FVM_ST(MZ),
    REFV, MX, REFV, FVM_SUB, MZ, FVM_MUL, FVM_ADD, FVM_ST(REFV),
    REFH, MY, REFH, FVM_SUB, MZ, FVM_MUL, FVM_ADD, FVM_ST(REFH),
    MX, REFV, FVM_SUB, FVM_DUP, FVM_ST(MX), FVM_ABS, MAG_REJ, FVM_GT,
    MY, REFH, FVM_SUB, FVM_DUP, FVM_ST(MY), FVM_ABS, MAG_REJ, FVM_GT, FVM_END
};
/* the field has changed for good: learn the new one (learned += MX, MY) */
static const uint8_t P_MAG_RELEARN[] PROGMEM = {
    REFV, MX, FVM_ADD, FVM_ST(REFV), REFH, MY, FVM_ADD, FVM_ST(REFH), FVM_END
};
/* em = (T S0) x (estimated east, halved) */
static const uint8_t P_MAG_ERR[] PROGMEM = {
    SCALE3(T0, T1, T2, S0), ROW_EAST(MX, MY, MZ), CROSS(T0, T1, T2, MX, MY, MZ, EMX, EMY, EMZ),
    FVM_END
};
/* w = rate in rad/s + bias feedback; flags: bit 1 |w| below the stillness threshold, bit 0
 * the measured down (unit, in A) has moved by less than FUSION_STILL_TURN since the last
 * correction, whose down it replaces */
#define DIFF2(u, v) u, v, FVM_SUB, FVM_DUP, FVM_MUL
static const uint8_t P_STILL[] PROGMEM = {
    WX, FVM_K_RAD, FVM_MUL, B0, FVM_ADD, FVM_ST(WX),
    WY, FVM_K_RAD, FVM_MUL, B1, FVM_ADD, FVM_ST(WY),
    WZ, FVM_K_RAD, FVM_MUL, B2, FVM_ADD, FVM_ST(WZ),
    STILL2, DOT(WX, WY, WZ, WX, WY, WZ), FVM_GT,
    FVM_K_STILL_TURN2, DIFF2(AX, DP0), DIFF2(AY, DP1), FVM_ADD, DIFF2(AZ, DP2), FVM_ADD, FVM_GT,
    AX, FVM_ST(DP0), AY, FVM_ST(DP1), AZ, FVM_ST(DP2), FVM_END
};
/* still_t += dt */
static const uint8_t P_STILL_T[] PROGMEM = { STILL_T, DT, FVM_ADD, FVM_ST(STILL_T), FVM_END };
/* bias += ki2 (ea + em), clamped; fb = (bias + ka ea + km em) half; time_s += DT (KA KM
 * from C; KI2 = dt or 0, times 2 FUSION_KI = 2/5 here; HALF = sample_dt, halved here) */
#define FEEDBACK_AXIS(b, ea, em, fb)                                                        \
    b, KI2, ea, em, FVM_ADD, FVM_MUL, FVM_ADD, FVM_K_BIAS_MAX, FVM_MIN, FVM_K_BIAS_MAX,       \
    FVM_NEG, FVM_MAX, FVM_DUP, FVM_ST(b), KA, ea, FVM_MUL, FVM_ADD, KM, em, FVM_MUL, FVM_ADD, \
    HALF, FVM_MUL, FVM_ST(fb)
static const uint8_t P_FEEDBACK[] PROGMEM = {
    KI2, FVM_K_2, FVM_K_2, FVM_K_2, FVM_MUL, FVM_K_1, FVM_ADD, FVM_DIV, FVM_MUL, FVM_ST(KI2),
    HALF, FVM_K_HALF, FVM_MUL, FVM_ST(HALF),
    FEEDBACK_AXIS(B0, EAX, EMX, FB0), FEEDBACK_AXIS(B1, EAY, EMY, FB1),
    FEEDBACK_AXIS(B2, EAZ, EMZ, FB2), TIME, DT, FVM_ADD, FVM_ST(TIME), FVM_END
};
/* the estimated down halved into H */
static const uint8_t P_DOWN[] PROGMEM = { ROW_DOWN(HX, HY, HZ), FVM_END };
/* n2 = |q|^2 into QN; the flags (all false for a NaN): bit 3 n2 > 0.98, bit 2 n2 < 1.02, bit 1
 * n2 > 1e-12, bit 0 n2 < inf */
static const uint8_t P_NORM2[] PROGMEM = {
    DOT(Q1, Q2, Q3, Q1, Q2, Q3), Q0, Q0, FVM_MUL, FVM_ADD, FVM_DUP, FVM_ST(QN),
    FVM_K_NEAR_LO, FVM_GT, FVM_K_NEAR_HI, QN, FVM_GT, QN, FVM_K_TINY2, FVM_GT, FVM_K_INF, QN,
    FVM_GT, FVM_END
};
/* the scale of q from S0 = |q|^2: near 1 a Newton step of 1/sqrt from 1 (error
 * 3/8 (n2 - 1)^2), else 1/sqrt(n2) */
static const uint8_t P_SC_NEAR[] PROGMEM = {
    FVM_K_1, FVM_K_HALF, FVM_ADD, FVM_K_HALF, QN, FVM_MUL, FVM_SUB, FVM_ST(QN), FVM_END
};
static const uint8_t P_SC_FAR[] PROGMEM = { FVM_K_1, QN, FVM_SQRT, FVM_DIV, FVM_ST(QN), FVM_END };
/* q *= S0 */
static const uint8_t P_QSCALE[] PROGMEM = { SCALE3(Q1, Q2, Q3, QN), Q0, QN, FVM_MUL,
                                            FVM_ST(Q0), FVM_END };
/* the ZYX quaternion of the angles in degrees at QC0 QC1 QC2: the cosines (into QC0 QC1 QC2)
 * and sines (QS0 QS1 QS2) of the half angles, then their products */
#define HALF_COS_SIN(e, s) \
    e, FVM_K_HALF_RAD, FVM_MUL, FVM_DUP, FVM_COS, FVM_ST(e), FVM_SIN, FVM_ST(s)
static const uint8_t P_FROM_EULER[] PROGMEM = {
    HALF_COS_SIN(QC0, QS0), HALF_COS_SIN(QC1, QS1), HALF_COS_SIN(QC2, QS2),
    QC1, QC2, FVM_MUL, FVM_ST(QCC),   /* cc */
    QS1, QS2, FVM_MUL, FVM_ST(QSS),   /* ss */
    QC1, QS2, FVM_MUL, FVM_ST(QCS),   /* cs */
    QS1, QC2, FVM_MUL, FVM_ST(QSC),   /* sc */
    QC0, QCC, FVM_MUL, QS0, QSS, FVM_MUL, FVM_ADD, FVM_ST(Q0),
    QS0, QCC, FVM_MUL, QC0, QSS, FVM_MUL, FVM_SUB, FVM_ST(Q1),
    QC0, QSC, FVM_MUL, QS0, QCS, FVM_MUL, FVM_ADD, FVM_ST(Q2),
    QC0, QCS, FVM_MUL, QS0, QSC, FVM_MUL, FVM_SUB, FVM_ST(Q3), FVM_END
};
/* minus the estimated down into QD (a specific force), the north row into QN, east into QE,
 * the yaw atan2(R10, R00) in degrees into QYAW; the flags: bit 3 the yaw is not a NaN
 * (the atan2 is in [-pi, pi], below 180 / pi), bits 2-0 |QD0|, |QD1|, |QD2| <= 1 (the float
 * above 1 is greater: false for a NaN) */
#define AT_MOST_1(r) FVM_K_ONE_UP, r, FVM_ABS, FVM_GT
static const uint8_t P_EULER[] PROGMEM = {
    ROW_DOWN(QD0, QD1, QD2), QD0, FVM_NEG, FVM_ST(QD0), QD1, FVM_NEG, FVM_ST(QD1), QD2, FVM_NEG,
    FVM_ST(QD2), ROW_NORTH(QN0, QN1, QN2), ROW_EAST(QE0, QE1, QE2),
    QE0, QN0, FVM_ATAN2, FVM_DUP, FVM_K_DEG, FVM_SWAP, FVM_GT, FVM_K_DEG, FVM_MUL,
    FVM_ST(QYAW), AT_MOST_1(QD0), AT_MOST_1(QD1), AT_MOST_1(QD2), FVM_END
};

static uint8_t run(const uint8_t *prog, fusion_t *f, float *b)
{
    return fvm_run(prog, (float *)(void *)f, b);
}

/* The ZYX quaternion of roll, pitch, yaw (degrees): the products of the half angles' cosines
 * and sines. */
void quat_from_euler(float q[4], const float e_deg[3])
{
    float b[QFROM_N];
    memcpy(&b[QC0 - FVM_SPLIT], e_deg, 3u * sizeof(float));
    (void)fvm_run(P_FROM_EULER, q, b);
}

/*
 * Attitude straight from one sample: roll and pitch from the accelerometer (paper eqs. 6-7),
 * yaw from the tilt-compensated compass (eqs. 13-14) plus decl_deg, wrapped (0 without a
 * field), then the ZYX quaternion of those angles. The same estimators as the sensors record,
 * and no new code; shared by the filter's start and the gyro-only integration's.
 */
NOINLINE void quat_from_sample(float q[4], const float acc[3], const float *mag, float decl_deg)
{
    /* the angles straight into P_FROM_EULER's registers (no copy of them on this deep path:
     * the filter's start runs below a compass page) */
    float b[QFROM_N];
    float *e = &b[QC0 - FVM_SPLIT];
    angles_accel_roll_pitch(acc, &e[0], &e[1]);
    e[2] = (mag != NULL) ?
        angles_wrap360(angles_mag_heading(mag, e[0], e[1]) + decl_deg) : 0.0f;
    (void)fvm_run(P_FROM_EULER, q, b);
}

static void init_from_sample(fusion_t *f, float *b, bool mag)
{
    /* the heading is in [0, 360) already: + 0 and the wrap leave it (but for -0, now +0) */
    quat_from_sample(f->q, &b[AX - FVM_SPLIT], mag ? &b[MX - FVM_SPLIT] : NULL, 0.0f);
    f->flags |= FUSION_FLAG_INIT;
}

/*
 * Rejection bookkeeping shared by both aiding sensors. A bad sample holds the rejection for
 * reject_hold_s; rejected time accumulates (x-io Fusion's recovery trigger: +1 per rejected
 * second, -1/9 per accepted second, so it only fires when > 90 % of samples are rejected).
 * When it passes recovery_s the sensor is trusted again for a recovery window of the same
 * length, during which nothing is rejected. Returns GATE_USED when the sample is to be used,
 * with GATE_RECOVERED when the recovery starts now. hold points at acc_hold_t or mag_hold_t; the
 * accumulated time (acc_bad_t, mag_bad_t) follows: the programs run on them as bank a.
 */
/* the registers of the gate programs: a = hold (then the rejected time), b = the scratch of
 * fusion_correct() (its DT) */
enum { G_HOLD = 0, G_BAD_T = 1 };
#define G_DT DT
#define G_HOLD_S FVM_K_REJECT_HOLD
#define G_RECOVERY_S FVM_K_RECOVERY
#define G_NINTH FVM_K_NINTH
/* recovering: rejected time -= dt (not below 0), hold = 0; flag: the time is still > 0 */
static const uint8_t P_GATE_RECOVERING[] PROGMEM = {
    G_BAD_T, G_DT, FVM_SUB, FVM_K_0, FVM_MAX, FVM_DUP, FVM_ST(G_BAD_T), FVM_K_0, FVM_GT,
    FVM_K_0, FVM_ST(G_HOLD), FVM_END
};
/* a bad sample: hold = hold time, rejected time += dt; a good one: hold -= dt, rejected time
 * -= dt / 9 (not below 0). Then the flags: bit 1 rejected time > recovery time, bit 0 hold > 0 */
#define GATE_FLAGS G_BAD_T, G_RECOVERY_S, FVM_GT, G_HOLD, FVM_K_0, FVM_GT, FVM_END
static const uint8_t P_GATE_BAD[] PROGMEM = {
    G_HOLD_S, FVM_ST(G_HOLD), G_BAD_T, G_DT, FVM_ADD, FVM_ST(G_BAD_T), GATE_FLAGS
};
/* a bad sample that says nothing about the estimate (shaking): hold only */
static const uint8_t P_GATE_HOLD[] PROGMEM = { G_HOLD_S, FVM_ST(G_HOLD), GATE_FLAGS };
static const uint8_t P_GATE_GOOD[] PROGMEM = {
    G_HOLD, G_DT, FVM_SUB, FVM_ST(G_HOLD),
    G_BAD_T, G_DT, G_NINTH, FVM_MUL, FVM_SUB, FVM_K_0, FVM_MAX, FVM_ST(G_BAD_T), GATE_FLAGS
};

#define GATE_USED 1u
#define GATE_RECOVERED 2u
/* what a sample is to gate(): good (0), bad (hold the rejection), or bad and also evidence that
 * the estimate is wrong (counts towards the recovery) */
#define GATE_BAD 1u
#define GATE_COUNT 2u

static NOINLINE uint8_t gate(fusion_t *f, uint8_t bad, float *g, float *hold, uint8_t recover_flag)
{
    if ((f->flags & recover_flag) != 0u) {
        if (fvm_run(P_GATE_RECOVERING, hold, g) == 0u) {
            f->flags &= (uint8_t)~recover_flag;
        }
        return GATE_USED;
    }
    const uint8_t *prog = P_GATE_GOOD;
    if (bad != 0u) {
        prog = ((bad & GATE_COUNT) != 0u) ? P_GATE_BAD : P_GATE_HOLD;
    }
    const uint8_t r = fvm_run(prog, hold, g);
    if ((r & 2u) != 0u) {
        f->flags |= recover_flag;
        *hold = 0.0f;
        return GATE_USED | GATE_RECOVERED;
    }
    return (r == 0u) ? GATE_USED : 0u;
}

#define FLAG_ACC_RECOVER 0x20u
#define FLAG_MAG_RECOVER 0x40u

/*
 * q += q (x) (0, h) as a loop over its twelve products instead of unrolled sums (12 multiplies
 * and 12 adds were about 650 bytes). Output n is q[n] plus three products q[i] h[j], i running
 * over the other three components in ascending order (the order of the sums as written out, so
 * the rounding is the same). The components below n have already been overwritten: they are
 * read from o, where each is saved when the walk passes it; those above n from q. The table
 * gives for each product 4 j in bits 2-3, bit 0 when it is subtracted, bit 1 when it is the
 * first with i > n, bit 4 when it is the last of its output. o is static (the turn never runs
 * in an interrupt, nor within itself): without a stack frame, and with r8 marked used, the
 * function takes the shared prologue (70 bytes less) and is as fast as with o on the stack.
 */
#define TT(j, above, neg, last) ((uint8_t)(((j) << 2) | ((above) << 1) | (neg) | ((last) << 4)))
static const uint8_t TURN[12] PROGMEM = {
    TT(0, 1, 1, 0), TT(1, 0, 1, 0), TT(2, 0, 1, 1),   /* w - x hx - y hy - z hz */
    TT(0, 0, 0, 0), TT(2, 1, 0, 0), TT(1, 0, 1, 1),   /* x + w hx + y hz - z hy */
    TT(1, 0, 0, 0), TT(2, 0, 1, 0), TT(0, 1, 0, 1),   /* y + w hy - x hz + z hx */
    TT(2, 0, 0, 0), TT(1, 0, 0, 0), TT(0, 0, 1, 1)    /* z + w hz + x hy - y hx */
};

NOINLINE void quat_turn(float q[4], const float h[3])
{
    SAVE_RUN("r8");
    static float o[3];   /* (12 bytes of static RAM) */
    const uint8_t *t = TURN;
    float *out = q;
    do {
        float acc = *out;
        float *qp = o;
        uint8_t e;
        do {
            e = PGM_READ_U8(t);
            t++;
            if ((e & 2u) != 0u) {
                *qp = *out;   /* o[n] = q[n], before it is overwritten */
                qp = out + 1;
            }
            const float *hp = (const float *)(const void *)((const uint8_t *)h + (e & 0x0Cu));
            float p = *qp++ * *hp;
            if ((e & 1u) != 0u) {
                p = -p;
            }
            acc += p;
        } while ((e & 0x10u) == 0u);
        *out++ = acc;
    } while (t != TURN + sizeof TURN);
}

void fusion_predict(fusion_t *f, const float half_angle_rad[3])
{
    if ((f->flags & FUSION_FLAG_INIT) == 0u) {
        return;
    }
    float h[3];
    const float *fb = f->fb_half;
    for (uint8_t i = 0u; i < 3u; i++) {
        h[i] = half_angle_rad[i] + fb[i];
    }
    quat_turn(f->q, h);
}

bool quat_normalise(float q[4])
{
    float b[QNORM_N];
    const uint8_t fl = fvm_run(P_NORM2, q, b);
    const uint8_t *sc;
    if ((fl & 0x0Cu) == 0x0Cu) {
        sc = P_SC_NEAR;
    } else if ((fl & 0x03u) == 0x03u) {
        sc = P_SC_FAR;
    } else {
        return false;
    }
    (void)fvm_run(sc, q, b);
    (void)fvm_run(P_QSCALE, q, b);
    return true;
}

/* Normalise q; false (and the filter starts over from the next sample) when it is no longer a
 * finite rotation, which only non-finite input could cause. */
static bool normalise_q(fusion_t *f)
{
    if (quat_normalise(f->q)) {
        return true;
    }
    fusion_reset(f);
    return false;
}

/*
 * 1/sqrt(x) of S0 with one Newton step and the constants of Moroz et al. (2018): relative error
 * below 6.5e-4, which only scales a vector we then use as a direction. Three multiplications
 * instead of a sqrt and a division (about 1,000 AVR cycles). x must be positive and finite.
 * y0 = FVM_RSQRT0(x) into S0, then y0 (A (B - (x y0) y0)).
 */
static const uint8_t P_RSQRT[] PROGMEM = {
    S0, FVM_DUP, FVM_RSQRT0, FVM_DUP, FVM_ST(S0), FVM_MUL, S0, FVM_MUL, FVM_K_RSQRT_B, FVM_SWAP,
    FVM_SUB, FVM_K_RSQRT_A, FVM_MUL, S0, FVM_MUL, FVM_ST(S0), FVM_END
};

/* Run prog, which leaves r = |v|^2 (finite, >= 0) in S0; unless r is tiny, S0 = 1/|v|. */
static NOINLINE bool unit_scale(const uint8_t *prog, fusion_t *f, float *b)
{
    float *s0 = &b[S0 - FVM_SPLIT];
    (void)run(prog, f, b);
    if (fbits(*s0) <= fbits(1.0e-6f)) {
        return false;
    }
    (void)run(P_RSQRT, f, b);
    return true;
}

/* acc_error()'s result: the sample was used; |f| is close to g */
#define ACC_USED 1u
#define ACC_LEVEL 2u

/* Tilt error ea (bank b) = (measured down) x (estimated down) / 2 from the accelerometer, left
 * zero when the sample is rejected. @return ACC_USED when it was used, ACC_LEVEL when |f| is
 * close to g (one result byte instead of a flag written through a pointer). */
static NOINLINE uint8_t acc_error(fusion_t *f, float *b, bool start)
{
    SAVE_RUN("r17");
    uint8_t r = 0u;
    if (unit_scale(P_ACC_N2, f, b)) {
        const uint8_t off = run(P_ACC_ERR, f, b);
        if ((off & 0x0Cu) == 0u) {
            r = ACC_LEVEL;
        }
        /* Only a sample of magnitude g that points elsewhere while the board rests (still for
         * FUSION_STEADY_S) is evidence against the estimate and counts towards the recovery;
         * others are acceleration: shaking for minutes must not make the filter trust it. */
        uint8_t bad = 0u;
        if (off != 0u && !start) {
            bad = (r != 0u && fbits(f->still_t) >= fbits(FUSION_STEADY_S)) ?
                (GATE_BAD | GATE_COUNT) : GATE_BAD;
        }
        if ((gate(f, bad, b, &f->acc_hold_t, FLAG_ACC_RECOVER) & GATE_USED) != 0u) {
            return (uint8_t)(r | ACC_USED);
        }
    }
    memset(&b[EAX - FVM_SPLIT], 0, 3u * sizeof(float));
    return r;
}

/* Heading error em (bank b) from the magnetometer: measured east x estimated east, both
 * perpendicular to the estimated down, so em lies along it and never tilts the estimate. Left
 * zero (as fusion_correct() cleared it) when the sample is rejected. @return whether it was
 * used. */
static NOINLINE bool mag_error(fusion_t *f, float *b, bool start)
{
    if (!unit_scale(P_MAG_EAST, f, b)) {      /* measured east, times |m_horizontal| / 2, */
        return false;                         /* and the vertical field, uT */
    }
    float k = 0.0f;                           /* the reference's low-pass: P_MAG_LEARN */
    if ((f->flags & FUSION_FLAG_MAG_REF) == 0u) {
        k = 1.0f;
    } else if (start) {
        k = b[DT - FVM_SPLIT];
    }
    f->flags |= FUSION_FLAG_MAG_REF;
    b[MZ - FVM_SPLIT] = k;
    /* the horizontal field; MX, MY: measured - learned */
    const bool bad = run(P_MAG_LEARN, f, b) != 0u;
    const uint8_t g = gate(f, (bad && !start) ? (GATE_BAD | GATE_COUNT) : 0u, b,
                           &f->mag_hold_t, FLAG_MAG_RECOVER);
    if ((g & GATE_RECOVERED) != 0u) {
        (void)run(P_MAG_RELEARN, f, b);
    }
    if ((g & GATE_USED) == 0u) {
        return false;
    }
    (void)run(P_MAG_ERR, f, b);
    return true;
}

/* the gains of the feedback (accelerometer, magnetometer), times 2 (the errors are halved):
 * start-up, moving, the first seconds of stillness, still for longer */
static const float GAINS[4][2] PROGMEM = {
    { 2.0f * FUSION_KP_START, 2.0f * FUSION_KP_START },
    { 2.0f * FUSION_KP_ACC, 2.0f * FUSION_KP_MAG },
    { 2.0f * FUSION_KP_STEADY, 2.0f * FUSION_KP_STEADY },
    { 2.0f * FUSION_KP_STEADY, 2.0f * FUSION_KP_MAG_STILL }
};

/* v into dst when it is valid (vec_is_valid) */
static NOINLINE bool take(float *dst, const float *v, float max)
{
    SAVE_RUN("r28", "r29");
    if (!vec_is_valid(v, max)) {
        return false;
    }
    memcpy(dst, v, 3u * sizeof(float));
    return true;
}

void fusion_correct(fusion_t *f, const float *gyr_dps, const float *acc_mps2,
                    const float *mag_ut, float dt_s, float sample_dt_s)
{
    /* dt_s in (0, 1]: its bits in [1, bits(1)] (negatives, -0, NaN and inf are outside) */
    if (fbits(dt_s) - 1u >= fbits(1.0f)) {
        return;
    }
    float b[SCRATCH_N];
    memset(b, 0, sizeof b);
    b[DT - FVM_SPLIT] = dt_s;
    const bool acc_ok = take(&b[AX - FVM_SPLIT], acc_mps2, ACC_MAX_MPS2);
    const bool mag_ok = take(&b[MX - FVM_SPLIT], mag_ut, MAG_MAX_UT);
    (void)take(&b[WX - FVM_SPLIT], gyr_dps, GYRO_MAX_DPS);
    if ((f->flags & FUSION_FLAG_INIT) == 0u || !normalise_q(f)) {
        if (acc_ok) {
            init_from_sample(f, b, mag_ok);
        }
        return;
    }
    (void)run(P_DOWN, f, b);   /* the estimated down, halved */
    /* the times are >= 0 and finite: compared by their bits */
    const bool start = fbits(f->time_s) < fbits(FUSION_START_S);
    const uint8_t acc = acc_ok ? acc_error(f, b, start) : 0u;
    const bool acc_used = (acc & ACC_USED) != 0u;
    const bool mag_used = mag_ok && mag_error(f, b, start);

    /* still: rate (bias removed) small, |f| close to g and its direction steady */
    if ((acc & ACC_LEVEL) != 0u && run(P_STILL, f, b) == 3u) {
        if (fbits(f->still_t) < fbits(FUSION_STEADY_END_S)) {   /* (saturates there) */
            (void)run(P_STILL_T, f, b);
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
    /* the feedback the next predictions add: bias integral (while still) plus the gains */
    const float *gains = GAINS[0];
    if (!start) {
        /* Still (|f| close to g, no rotation): the gyro adds nothing to the references, so
         * both gains go up and the error the motion left (mostly the gyro's scale error, up
         * to 3 % of a turn) is gone within a second. After FUSION_STEADY_END_S the compass's
         * gain falls back: then it only averages the compass's own errors. */
        const uint32_t st = fbits(f->still_t);
        uint8_t row = 1u;
        if (st >= fbits(FUSION_STEADY_S)) {
            row = (st >= fbits(FUSION_STEADY_END_S)) ? 3u : 2u;
        }
        gains = GAINS[row];
        b[DT - FVM_SPLIT] = 0.0f;   /* time_s saturates */
        /* (not while recovering: the error then is what the rejection let build up, not the
         * gyro's bias) */
        if (fbits(f->still_t) >= fbits(FUSION_STILL_S) && (acc_used || mag_used) &&
            (fl & (FLAG_ACC_RECOVER | FLAG_MAG_RECOVER)) == 0u) {
            fl |= FUSION_FLAG_STILL;
            b[KI2 - FVM_SPLIT] = dt_s;   /* P_FEEDBACK: times 2 FUSION_KI */
        }
    }
    f->flags = fl;
    memcpy_P(&b[KA - FVM_SPLIT], gains, sizeof GAINS[0]);
    b[HALF - FVM_SPLIT] = sample_dt_s;               /* P_FEEDBACK: halved */
    (void)run(P_FEEDBACK, f, b);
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
            (void)normalise_q(f);   /* a unit q after every step, as callers of one rate
                                       expect */
        }
    }
}

void quat_euler(const float q[4], float e_deg[3])
{
    /* Roll and pitch are those of the estimated gravity, by the accelerometer's own formulas
     * (specific force = -down); yaw is atan2(R10, R00). Between corrections |q| drifts by less
     * than 1e-3, which scales the rows alike and leaves these ratios alone. */
    float b[QEULER_N];
    /* (P_EULER only reads bank a) */
    const uint8_t ok = fvm_run(P_EULER, (float *)(uintptr_t)q, b);
    float *d = &b[QD0 - FVM_SPLIT];
    if (ok != 0x0Fu) {   /* (as vec_is_valid(d, 1) and the yaw not a NaN) */
        /* cannot happen with clamped inputs: level, north */
        memset(d, 0, 3u * sizeof(float));
        b[QYAW - FVM_SPLIT] = 0.0f;
    }
    angles_accel_roll_pitch(d, &e_deg[0], &e_deg[1]);
    e_deg[2] = angles_wrap360(b[QYAW - FVM_SPLIT]);
}

void fusion_euler(const fusion_t *f, float *roll_deg, float *pitch_deg, float *yaw_deg)
{
    float e[3];
    quat_euler(f->q, e);
    *roll_deg = e[0];
    *pitch_deg = e[1];
    *yaw_deg = e[2];
}

void fusion_gyro_bias(const fusion_t *f, float bias_dps[3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        bias_dps[i] = -f->bias_fb[i] * DEG_PER_RAD;
    }
}
