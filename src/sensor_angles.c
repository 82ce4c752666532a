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
#define RAD_PER_DEG 0.01745329252f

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

float angles_wrap360(float deg)
{
    if ((bits_of(deg) & 0x7FFFFFFFL) > BITS_1E6) {
        return 0.0f;  /* |deg| > 1e6, infinite or NaN */
    }
    /* the same steps as "subtract 360 while >= 360, add 360 while < 0": a value pushed up to
     * exactly 360 (-1e-8 + 360 rounds to 360.0f in float) goes round once more to 0, so the
     * interval stays half-open */
    for (;;) {
        const int32_t b = bits_of(deg);
        float step;   /* one addition call: x - 360 is x + (-360), bit for bit */
        if (b >= BITS_360) {
            step = -360.0f;
        } else if (b < 0 && b != INT32_MIN) {
            step = 360.0f;   /* negative; -0 (INT32_MIN) stays, as -0 < 0 is false */
        } else {
            return deg;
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

/* roll's atan2 arguments -f_y, -f_z into S_Y, S_X; sqrt(f_y^2 + f_z^2) into S_SP */
static const uint8_t P_TILT[] PROGMEM = {
    V1, FVM_NEG, FVM_ST(S_Y), V2, FVM_NEG, FVM_ST(S_X),
    V1, V1, FVM_MUL, V2, V2, FVM_MUL, FVM_ADD, FVM_SQRT, FVM_ST(S_SP), FVM_END
};

void angles_accel_roll_pitch(const float f[3], float *roll_deg, float *pitch_deg)
{
    float b[3];
    (void)fvm_run(P_TILT, (float *)(uintptr_t)f, b);   /* P_TILT only reads bank a */
    /* atan2f(0, 0) is 0 in C99 Annex F and avr-libc: a zero vector gives level, not NaN */
    *pitch_deg = angles_atan2_deg(f[0], b[S_SP - FVM_SPLIT]);
    const float roll = angles_atan2_deg(b[S_Y - FVM_SPLIT], b[S_X - FVM_SPLIT]);
    *roll_deg = (roll <= -180.0f) ? 180.0f : roll;   /* PROTOCOL.md: roll in (-180, 180] */
}

/* sin and cos of the angle in degrees at s[0], into s[0] and s[1] (the angle is passed in
 * its place: the caller keeps no float of its own across the calls) */
static NOINLINE void sin_cos_deg(float *s)
{
    const float r = s[0] * RAD_PER_DEG;
    s[0] = (float)sinf(r);
    s[1] = (float)cosf(r);
}

/* Rotate the body field back to the level frame, first undoing roll, then pitch: horizontal
 * x_h = m_x ct + (m_y sp + m_z cp) st into S_X, and -y_h = -(m_y cp - m_z sp) into S_Y */
static const uint8_t P_LEVEL[] PROGMEM = {
    V0, S_CT, FVM_MUL, V1, S_SP, FVM_MUL, V2, S_CP, FVM_MUL, FVM_ADD, S_ST, FVM_MUL, FVM_ADD,
    FVM_ST(S_X),
    V1, S_CP, FVM_MUL, V2, S_SP, FVM_MUL, FVM_SUB, FVM_NEG, FVM_ST(S_Y), FVM_END
};

float angles_mag_heading(const float m[3], float roll_deg, float pitch_deg)
{
    float b[6];
    b[S_SP - FVM_SPLIT] = roll_deg;
    b[S_ST - FVM_SPLIT] = pitch_deg;
    sin_cos_deg(&b[S_SP - FVM_SPLIT]);
    sin_cos_deg(&b[S_ST - FVM_SPLIT]);
    (void)fvm_run(P_LEVEL, (float *)(uintptr_t)m, b);   /* P_LEVEL only reads bank a */
    /* Heading clockwise from magnetic north: the field's east component is -yh in the body. */
    return angles_wrap360(angles_atan2_deg(b[S_Y - FVM_SPLIT], b[S_X - FVM_SPLIT]));
}
