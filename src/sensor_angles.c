/**
 * @file sensor_angles.c
 * @brief Single-sensor roll, pitch and heading.
 *
 * The products and sums run on the float stack machine (fvm.h): on the AVR each float operation
 * written in C is a call of about 28 bytes, a byte of an fvm program is one. These functions
 * run at most at the records' and the filter's rate (100 Hz), never per sample.
 */
#include <math.h>
#include <stdint.h>

/* avr-libc declares the float functions as macros for the double ones (both 32-bit there);
 * the casts keep -Wdouble-promotion quiet without changing a bit. */
#include "sensor_angles.h"
#include "fvm.h"
#include "pgm.h"
#include "status.h"

#define DEG_PER_RAD 57.29577951f

/* The bits of a float as a signed integer. For floats that are not NaN, a >= b for b >= 0 is
 * the same as bits(a) >= bits(b) (positive floats order like their bits, negative ones have the
 * sign bit): wrap360's comparisons are integer compares instead of float calls. */
static int32_t bits_of(float x)
{
    union {
        float f;
        int32_t i;
    } u;
    u.f = x;
    return u.i;
}

#define BITS_360 0x43B40000L   /* 360.0f */
#define BITS_1E6 0x49742400L   /* 1.0e6f */
/* 359.994995f, the smallest float that two decimals (term_fixed(), the records) round up to
 * "360.00": from there up the result is 0, so that a printed heading stays in [0, 360) */
#define BITS_PRINTS_360 0x43B3FF5CL

NOINLINE float angles_wrap360(float deg)
{
    if ((bits_of(deg) & 0x7FFFFFFFL) > BITS_1E6) {
        return 0.0f;  /* |deg| > 1e6, infinite or NaN */
    }
    /* the same steps as "subtract 360 while >= 360, add 360 while < 0": a value pushed up to
     * exactly 360 (-1e-8 + 360 rounds to 360.0f in float) goes round once more to 0, so the
     * interval stays half-open; the last 0.005 deg below 360 are 0 as well (the printed
     * resolution: the same angle) */
    for (;;) {
        const int32_t b = bits_of(deg);
        float step = 360.0f;   /* one addition call: x - 360 is x + (-360), bit for bit */
        if (b >= BITS_360) {
            step = -step;
        } else if (b >= BITS_PRINTS_360) {
            return 0.0f;
        } else if ((uint32_t)b <= 0x80000000u) {
            return deg;   /* not negative; -0 (the bits 0x80000000) stays, as -0 < 0 is false */
        }
        deg += step;
    }
}

NOINLINE float angles_atan2_deg(float y, float x)
{
    return (float)atan2f(y, x) * DEG_PER_RAD;
}

/* Registers: bank a is the caller's vector (read only), bank b the scratch of one call. */
enum { V0 = 0, V1, V2 };
enum { S_Y = FVM_SPLIT, S_X, S_SP, S_CP, S_ST, S_CT };
/* atan2(x, y) in degrees, as angles_atan2_deg() */
#define ATAN2_DEG FVM_ATAN2, FVM_K_DEG, FVM_MUL

/* pitch atan2(f_x, sqrt(f_y^2 + f_z^2)) into S_X, roll atan2(-f_y, -f_z) into S_Y; the flag:
 * roll <= -179.994995, the largest float that two decimals (term_fixed(), the records) round
 * to "-180.00" (as -179.99498, the float above it, > roll: false for a NaN): such a roll is
 * 180, so that a printed roll stays in (-180, 180] */
static const uint8_t P_TILT[] PROGMEM = {
    V0, V1, V1, FVM_MUL, V2, V2, FVM_MUL, FVM_ADD, FVM_SQRT, ATAN2_DEG, FVM_ST(S_X),
    FVM_K_ROLL_MIN, V1, FVM_NEG, V2, FVM_NEG, ATAN2_DEG, FVM_DUP, FVM_ST(S_Y), FVM_GT, FVM_END
};

void angles_accel_roll_pitch(const float f[3], float *roll_deg, float *pitch_deg)
{
    float b[2];
    /* (P_TILT only reads bank a) atan2f(0, 0) is 0 in C99 Annex F and avr-libc: a zero vector
     * gives level, not NaN */
    const uint8_t wrap = fvm_run(P_TILT, (float *)(uintptr_t)f, b);
    *pitch_deg = b[S_X - FVM_SPLIT];
    *roll_deg = (wrap != 0u) ? 180.0f : b[S_Y - FVM_SPLIT];   /* PROTOCOL.md: (-180, 180] */
}

/* Rotate the body field back to the level frame, first undoing roll (degrees in S_SP), then
 * pitch (in S_ST): sines and cosines of both, then horizontal x_h = m_x ct + (m_y sp + m_z cp)
 * st into S_X and -y_h = -(m_y cp - m_z sp) into S_Y; the heading clockwise from magnetic
 * north, atan2(-y_h, x_h) (the field's east component is -y_h in the body), into S_Y */
#define SIN_COS_DEG(s, c) s, FVM_K_RAD, FVM_MUL, FVM_DUP, FVM_SIN, FVM_ST(s), FVM_COS, FVM_ST(c)
static const uint8_t P_LEVEL[] PROGMEM = {
    SIN_COS_DEG(S_SP, S_CP), SIN_COS_DEG(S_ST, S_CT),
    V0, S_CT, FVM_MUL, V1, S_SP, FVM_MUL, V2, S_CP, FVM_MUL, FVM_ADD, S_ST, FVM_MUL, FVM_ADD,
    V1, S_CP, FVM_MUL, V2, S_SP, FVM_MUL, FVM_SUB, FVM_NEG, FVM_SWAP, ATAN2_DEG,
    FVM_ST(S_Y), FVM_END
};

NOINLINE float angles_mag_heading(const float m[3], float roll_deg, float pitch_deg)
{
    float b[6];
    b[S_SP - FVM_SPLIT] = roll_deg;
    b[S_ST - FVM_SPLIT] = pitch_deg;
    (void)fvm_run(P_LEVEL, (float *)(uintptr_t)m, b);   /* P_LEVEL only reads bank a */
    return angles_wrap360(b[S_Y - FVM_SPLIT]);
}
