/**
 * @file sensor_angles.c
 * @brief Single-sensor roll, pitch and heading.
 */
#include <math.h>

/* avr-libc declares the float functions as macros for the double ones (both 32-bit there);
 * the casts keep -Wdouble-promotion quiet without changing a bit. */
#include "sensor_angles.h"

#define DEG_PER_RAD 57.29577951f
#define RAD_PER_DEG 0.01745329252f

float angles_wrap360(float deg)
{
    if (!(deg >= -1.0e6f && deg <= 1.0e6f)) {
        return 0.0f;  /* NaN fails both comparisons */
    }
    while (deg >= 360.0f) {
        deg -= 360.0f;
    }
    while (deg < 0.0f) {
        deg += 360.0f;
    }
    /* -1e-8 + 360 rounds to 360.0f in float: keep the interval half-open */
    return (deg >= 360.0f) ? 0.0f : deg;
}

void angles_accel_roll_pitch(const float f[3], float *roll_deg, float *pitch_deg)
{
    /* atan2f(0, 0) is 0 in C99 Annex F and avr-libc: a zero vector gives level, not NaN */
    *roll_deg = (float)atan2f(-f[1], -f[2]) * DEG_PER_RAD;
    *pitch_deg = (float)atan2f(f[0], (float)sqrtf(f[1] * f[1] + f[2] * f[2])) * DEG_PER_RAD;
    if (*roll_deg <= -180.0f) {
        *roll_deg = 180.0f;  /* PROTOCOL.md: roll in (-180, 180] */
    }
}

float angles_mag_heading(const float m[3], float roll_deg, float pitch_deg)
{
    const float phi = roll_deg * RAD_PER_DEG;
    const float theta = pitch_deg * RAD_PER_DEG;
    const float sp = (float)sinf(phi);
    const float cp = (float)cosf(phi);
    const float st = (float)sinf(theta);
    const float ct = (float)cosf(theta);
    /* Rotate the body field back to the level frame: first undo roll, then pitch. */
    const float xh = m[0] * ct + (m[1] * sp + m[2] * cp) * st;
    const float yh = m[1] * cp - m[2] * sp;
    /* Heading clockwise from magnetic north: the field's east component is -yh in the body. */
    return angles_wrap360((float)atan2f(-yh, xh) * DEG_PER_RAD);
}
