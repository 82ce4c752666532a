/**
 * @file fvm.c
 * @brief The float stack machine of fvm.h.
 *
 * The top of the stack lives in a local (four registers on the AVR), the rest in a small array:
 * a push or a binary operator then moves one float through memory instead of two, which makes
 * a program byte about a third cheaper than with the whole stack in memory.
 */
#include "fvm.h"

#include <math.h>
#include <stdbool.h>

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
    0.0f, 1.0f, 0.5f, 2.0f, 0.01745329252f, 57.29577951f
};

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
        if (op == FVM_NEG) {
            tos = -tos;
            continue;
        }
        if (op == FVM_SQRT) {
            tos = (float)sqrtf(tos);
            continue;
        }
        if (op == FVM_ABS) {
            if (0.0f > tos) {
                tos = -tos;
            }
            continue;
        }
        /* binary: x = the value below the top, y = tos */
        FVM_CHECK(depth > 1u, "binary operator on one value");
        FVM_DEPTH_ADD(-1);
        const float x = *--sp;
        if (op == FVM_SUB) {
            tos = -tos;   /* x - y is x + (-y), bit for bit */
            op = FVM_ADD;
        }
        if (op == FVM_ADD) {
            tos = x + tos;
        } else if (op == FVM_MUL) {
            tos = x * tos;
        } else if (op == FVM_DIV) {
            tos = x / tos;
        } else if (op == FVM_SWAP) {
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
