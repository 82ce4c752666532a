/**
 * @file fvm.c
 * @brief The float stack machine of fvm.h.
 */
#include "fvm.h"

#include <math.h>

#include "pgm.h"

#ifndef __AVR__
#include <stdio.h>
#include <stdlib.h>
/* A wrong program is a bug in this code base, never a run-time condition: stop loudly. */
#define FVM_CHECK(ok, what)                                                      \
    do {                                                                         \
        if (!(ok)) {                                                             \
            fprintf(stderr, "fvm: %s at byte %u\n", what, (unsigned)(pc - 1u));  \
            abort();                                                             \
        }                                                                        \
    } while (0)
#else
#define FVM_CHECK(ok, what) ((void)0)
#endif

static const float K[FVM_K_COUNT_ - FVM_K_0] PROGMEM = {
    0.0f, 1.0f, 0.5f, 2.0f, 0.01745329252f, 57.29577951f
};

uint8_t fvm_run(const uint8_t *prog, float *a, float *b)
{
    uint8_t flags = 0u;
    float st[FVM_DEPTH];
    float *sp = st;   /* the next free slot; sp[-1] is the top */
#ifndef __AVR__
    unsigned pc = 0u;
#endif
    for (;;) {
        const uint8_t op = PGM_READ_U8(prog);
        prog++;
#ifndef __AVR__
        pc++;
#endif
        if (op < 0x80u) {
            const uint8_t i = (uint8_t)(op & 0x3Fu);
            float *r = (i < FVM_SPLIT) ? &a[i] : &b[i - FVM_SPLIT];
            if ((op & 0x40u) != 0u) {
                FVM_CHECK(sp > st, "store from an empty stack");
                *r = *--sp;
            } else {
                FVM_CHECK(sp < st + FVM_DEPTH, "stack overflow");
                *sp++ = *r;
            }
            continue;
        }
        if (op < FVM_ADD) {
            FVM_CHECK(op < FVM_K_COUNT_, "unknown constant");
            FVM_CHECK(sp < st + FVM_DEPTH, "stack overflow");
            *sp++ = PGM_READ_FLOAT(&K[op - FVM_K_0]);
            continue;
        }
        if (op == FVM_END) {
            return flags;
        }
        FVM_CHECK(sp > st, "operator on an empty stack");
        const float y = *--sp;
        float *x = sp - 1;   /* the second operand of a binary operator */
        switch (op) {
        case FVM_NEG:
            *sp++ = -y;
            continue;
        case FVM_SQRT:
            *sp++ = (float)sqrtf(y);
            continue;
        case FVM_ABS:
            *sp++ = (y < 0.0f) ? -y : y;
            continue;
        case FVM_DUP:
            FVM_CHECK(sp + 2 <= st + FVM_DEPTH, "stack overflow");
            *sp++ = y;
            *sp++ = y;
            continue;
        default:
            break;
        }
        FVM_CHECK(sp > st, "binary operator on one value");
        switch (op) {
        case FVM_ADD:
            *x += y;
            break;
        case FVM_SUB:
            *x -= y;
            break;
        case FVM_MUL:
            *x *= y;
            break;
        case FVM_DIV:
            *x /= y;
            break;
        case FVM_SWAP:
            *sp++ = *x;
            *x = y;
            break;
        case FVM_MIN:
            if (y < *x) {
                *x = y;
            }
            break;
        case FVM_MAX:
            if (y > *x) {
                *x = y;
            }
            break;
        case FVM_GT:
            flags = (uint8_t)((flags << 1) | ((*x > y) ? 1u : 0u));
            sp--;
            break;
        default:
            FVM_CHECK(0, "unknown operator");
            break;
        }
    }
}
