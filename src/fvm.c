/**
 * @file fvm.c
 * @brief The float stack machine of fvm.h.
 *
 * The top of the stack lives in a local (four registers on the AVR), the rest in a small array:
 * a push or a binary operator then moves one float through memory instead of two, which makes
 * a program byte about a third cheaper than with the whole stack in memory. The arithmetic
 * operators and the unary functions are one table of functions called from one place: each
 * costs a table entry and (on the AVR) a jump to its library routine, not a call site of its
 * own.
 */
#include "fvm.h"

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "fusion.h"
#include "pgm.h"

#ifndef __AVR__
#include <stdio.h>
#include <stdlib.h>
/* A wrong program is a bug in this code base, never a run-time condition: stop loudly. The
 * host build counts the values on the stack (depth) and checks every access. */
#define FVM_CHECK(ok, what)                                                      \
    do {                                                                         \
        if (!(ok)) {                                                             \
            fprintf(stderr, "fvm: %s at byte %u\n", what, (unsigned)(pc - 1u));  \
            abort();                                                             \
        }                                                                        \
    } while (0)
#define FVM_DEPTH_ADD(n) (depth = (unsigned)((int)depth + (n)))
#else
#define FVM_CHECK(ok, what) ((void)0)
#define FVM_DEPTH_ADD(n) ((void)0)
#endif

static const float K[FVM_K_COUNT_ - FVM_K_0] PROGMEM = {
    0.0f, 1.0f, 0.5f, 2.0f, 0.01745329252f, 57.29577951f, 0.5f * 0.01745329252f,
    0.703952253f, 2.38924456f, -0x1.67fd6ep+7f,
    FUSION_BIAS_MAX_RADPS, FUSION_STILL_TURN * FUSION_STILL_TURN, FUSION_REJECT_HOLD_S,
    FUSION_RECOVERY_S, 1.0f / 9.0f, 0.98f, 1.02f, 1.0e-12f, INFINITY,
    0x1.000002p+0f
};

/* The functions of the operators FVM_ADD .. FVM_RSQRT0. The sums and products get y (the
 * top) first and x (the value below it) second, the order in which this machine has always
 * computed them (y + x, y * x, and x - y as (-y) + x: on the host a NaN meeting a NaN keeps
 * the first one's sign, and a compiler would fold (-y) + x into x - y, whose NaN keeps y's);
 * the others x and y, a unary one y twice (so that a library routine of one float is its
 * entry's whole body). */
typedef float (*fvm_fn_t)(float a, float b);

static float fn_add(float y, float x)
{
    return y + x;
}

static float fn_mul(float y, float x)
{
    return y * x;
}

static float fn_div(float x, float y)
{
    return x / y;
}

static float fn_atan2(float x, float y)
{
    return (float)atan2f(x, y);
}

static float fn_neg(float y, float unused)
{
    (void)unused;
    return -y;
}

static float fn_sqrt(float y, float unused)
{
    (void)unused;
    return (float)sqrtf(y);
}

static float fn_sin(float y, float unused)
{
    (void)unused;
    return (float)sinf(y);
}

static float fn_cos(float y, float unused)
{
    (void)unused;
    return (float)cosf(y);
}

/* 1/sqrt(y) to 3.5 % (the first guess of Moroz et al. 2018, for one Newton step in a program) */
static float fn_rsqrt0(float y, float unused)
{
    (void)unused;
    uint32_t u;
    memcpy(&u, &y, sizeof u);
    u = 0x5F1FFFF9ul - (u >> 1);
    memcpy(&y, &u, sizeof y);
    return y;
}

static const fvm_fn_t FN[FVM_DUP - FVM_ADD] PROGMEM = {
    fn_add, fn_add, fn_mul, fn_div, fn_atan2,
    fn_neg, fn_sqrt, fn_sin, fn_cos, fn_rsqrt0
};

#ifdef __AVR__
#define FN_READ(p) ((fvm_fn_t)pgm_read_word(p))
#else
#define FN_READ(p) (*(p))
#endif

/* Register i of op (its low six bits): a[i] below FVM_SPLIT, else b[i - FVM_SPLIT]. */
static float *fvm_reg(uint8_t op, float *a, float *b)
{
    uint8_t i = (uint8_t)(op & 0x3Fu);
    float *base = a;
    if (i >= FVM_SPLIT) {
        base = b;
        i = (uint8_t)(i - FVM_SPLIT);
    }
    return base + i;
}

uint8_t fvm_run(const uint8_t *prog, float *a, float *b)
{
    uint8_t flags = 0u;
    float st[FVM_DEPTH];   /* the values below the top; st[0] holds the empty stack's dummy */
    float *sp = st;        /* the next free slot */
    float tos = 0.0f;      /* the top */
#ifndef __AVR__
    unsigned pc = 0u;
    unsigned depth = 0u;   /* values on the stack, the top included */
#endif
    for (;;) {
        uint8_t op = PGM_READ_U8(prog);
        prog++;
#ifndef __AVR__
        pc++;
#endif
        if (op < 0x80u) {   /* a register */
            float *const r = fvm_reg(op, a, b);
            if ((op & 0x40u) != 0u) {
                FVM_CHECK(depth > 0u, "store from an empty stack");
                FVM_DEPTH_ADD(-1);
                *r = tos;
                tos = *--sp;
            } else {
                FVM_CHECK(depth < FVM_DEPTH, "stack overflow");
                FVM_DEPTH_ADD(1);
                *sp++ = tos;
                tos = *r;
            }
            continue;
        }
        if (op < FVM_ADD || op == FVM_DUP) {   /* a constant, the top */
            FVM_CHECK(op < FVM_K_COUNT_ || op >= FVM_ADD, "unknown constant");
            FVM_CHECK(depth < FVM_DEPTH, "stack overflow");
            FVM_DEPTH_ADD(1);
            *sp++ = tos;
            if (op < FVM_ADD) {
                tos = PGM_READ_FLOAT(&K[op - FVM_K_0]);
            }
            continue;
        }
        if (op == FVM_END) {
            return flags;
        }
        FVM_CHECK(depth > 0u, "operator on an empty stack");
        if (op < FVM_DUP) {   /* a function: of x and y, or of y alone */
            if (op == FVM_SUB) {
                tos = -tos;   /* x - y is (-y) + x, bit for bit */
            }
            float p = tos;
            float q = tos;
            if (op < FVM_NEG) {
                FVM_CHECK(depth > 1u, "binary operator on one value");
                FVM_DEPTH_ADD(-1);
                p = *--sp;
                if (op <= FVM_MUL) {   /* y first */
                    q = p;
                    p = tos;
                }
            }
            tos = FN_READ(&FN[op - FVM_ADD])(p, q);
            continue;
        }
        float x;
        if (op == FVM_ABS) {
            /* |y| is max(y, -y), bit for bit ((0 > y) ? -y : y: -0 and a NaN keep their sign) */
            x = tos;
            tos = -tos;
            op = FVM_MAX;
        } else {
            /* binary: x = the value below the top, y = tos */
            FVM_CHECK(depth > 1u, "binary operator on one value");
            FVM_DEPTH_ADD(-1);
            x = *--sp;
        }
        if (op == FVM_SWAP) {
            FVM_DEPTH_ADD(1);
            *sp++ = tos;
            tos = x;
        } else {
            /* MIN: (x > y) ? y : x, MAX: (y > x) ? y : x, GT: the flag x > y (all false for
             * a NaN) */
            FVM_CHECK(op <= FVM_GT, "unknown operator");
            float p = x;
            float q = tos;
            if (op == FVM_MAX) {
                p = tos;
                q = x;
            }
            const bool gt = p > q;
            if (op == FVM_GT) {
                FVM_DEPTH_ADD(-1);
                flags = (uint8_t)((flags << 1) | (gt ? 1u : 0u));
                tos = *--sp;
            } else if (!gt) {
                tos = x;
            }
        }
    }
}
