/**
 * @file test_fvm.c
 * @brief The float stack machine: each operator against C's own arithmetic (bit for bit: the
 * machine must not change a result by a rounding), the two register banks, the constants, and
 * a longer program (a cross product) against its C form.
 */
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "fvm.h"
#include "unit.h"

enum { A0 = 0, A1 = 1, A39 = 39, B0 = FVM_SPLIT, B1, B2, B22 = 62, B23 = 63, OUT = B22 };

static float a[FVM_SPLIT];
static float b[64 - FVM_SPLIT];

static void setup(void)
{
    for (unsigned i = 0u; i < FVM_SPLIT; i++) {
        a[i] = 1.0f + (float)i * 0.37f;
    }
    for (unsigned i = 0u; i < 64u - FVM_SPLIT; i++) {
        b[i] = -2.0f - (float)i * 1.13f;
    }
}

/* run a program that leaves its result in OUT */
static float run(const uint8_t *prog)
{
    b[OUT - FVM_SPLIT] = 12345.0f;
    (void)fvm_run(prog, a, b);
    return b[OUT - FVM_SPLIT];
}

static bool same_bits(float x, float y)
{
    return memcmp(&x, &y, sizeof x) == 0;
}

static void test_binary_operators(void)
{
    setup();
    const float x = a[A1];
    const float y = b[B2 - FVM_SPLIT];
    static const uint8_t ADD[] = { A1, B2, FVM_ADD, FVM_ST(OUT), FVM_END };
    static const uint8_t SUB[] = { A1, B2, FVM_SUB, FVM_ST(OUT), FVM_END };
    static const uint8_t MUL[] = { A1, B2, FVM_MUL, FVM_ST(OUT), FVM_END };
    static const uint8_t DIV[] = { A1, B2, FVM_DIV, FVM_ST(OUT), FVM_END };
    static const uint8_t MIN[] = { A1, B2, FVM_MIN, FVM_ST(OUT), FVM_END };
    static const uint8_t MAX[] = { A1, B2, FVM_MAX, FVM_ST(OUT), FVM_END };
    CHECK(same_bits(run(ADD), x + y));
    CHECK(same_bits(run(SUB), x - y));
    CHECK(same_bits(run(MUL), x * y));
    CHECK(same_bits(run(DIV), x / y));
    CHECK(same_bits(run(MIN), y));
    CHECK(same_bits(run(MAX), x));
}

static void test_unary_and_stack(void)
{
    setup();
    static const uint8_t NEG[] = { A39, FVM_NEG, FVM_ST(OUT), FVM_END };
    static const uint8_t SQRT[] = { A39, FVM_SQRT, FVM_ST(OUT), FVM_END };
    static const uint8_t DUP[] = { A39, FVM_DUP, FVM_MUL, FVM_ST(OUT), FVM_END };
    static const uint8_t SWAP[] = { A0, A1, FVM_SWAP, FVM_SUB, FVM_ST(OUT), FVM_END };   /* a1 - a0 */
    static const uint8_t EMPTY[] = { FVM_END };
    static const uint8_t ABS[] = { A39, FVM_NEG, FVM_ABS, FVM_ST(OUT), FVM_END };
    CHECK(same_bits(run(NEG), -a[A39]));
    CHECK(same_bits(run(SQRT), sqrtf(a[A39])));
    CHECK(same_bits(run(DUP), a[A39] * a[A39]));
    CHECK(same_bits(run(SWAP), a[A1] - a[A0]));
    CHECK(fvm_run(EMPTY, a, b) == 0u);
    CHECK(same_bits(run(ABS), a[A39]));
}

static void test_store_and_banks(void)
{
    setup();
    /* a39 -> b23 and b0 -> a0: the split goes where fvm.h says */
    static const uint8_t P[] = { A39, FVM_ST(B23), B0, FVM_ST(A0), FVM_END };
    const float a39 = a[A39];
    const float b0 = b[0];
    CHECK(fvm_run(P, a, b) == 0u);
    CHECK(same_bits(b[B23 - FVM_SPLIT], a39));
    CHECK(same_bits(a[A0], b0));
    CHECK(same_bits(a[A39], a39));   /* a push does not consume the register */
}

static void test_constants(void)
{
    static const uint8_t P[] = { FVM_K_0, FVM_K_1, FVM_ADD, FVM_K_HALF, FVM_ADD, FVM_K_2,
                                 FVM_MUL, FVM_ST(OUT), FVM_END };   /* (0 + 1 + 0.5) * 2 */
    static const uint8_t R[] = { FVM_K_RAD, FVM_K_DEG, FVM_MUL, FVM_ST(OUT), FVM_END };
    CHECK(run(P) == 3.0f);
    CHECK_NEAR(run(R), 1.0, 1e-6);
    CHECK_NEAR(run(R) / 1.0f, (float)(M_PI / 180.0) * (float)(180.0 / M_PI), 0.0);
}

static void test_nan_in_min_max(void)
{
    setup();
    a[A0] = NAN;
    static const uint8_t MIN[] = { A0, A1, FVM_MIN, FVM_ST(OUT), FVM_END };
    static const uint8_t MAX[] = { A1, A0, FVM_MAX, FVM_ST(OUT), FVM_END };
    CHECK(isnan(run(MIN)));   /* a NaN x stays NaN: a clamp cannot hide it */
    CHECK(same_bits(run(MAX), a[A1]));
}

static void test_comparisons_shift_into_the_flags(void)
{
    setup();
    a[A0] = NAN;
    /* a1 > a39 (no), a39 > a1 (yes), NaN > a1 (no), a1 > -a1 (yes), equal (no) */
    static const uint8_t P[] = { A1, A39, FVM_GT, A39, A1, FVM_GT, A0, A1, FVM_GT,
                                 A1, A1, FVM_NEG, FVM_GT, A1, A1, FVM_GT, FVM_END };
    CHECK_EQ_INT(fvm_run(P, a, b), 0x0A);   /* 0 1 0 1 0, the first in bit 4 */
}

static void test_cross_product(void)
{
    setup();
    /* o = u x v with u = a0..a2, v = b0..b2, o = b3..b5 */
    enum { U0 = 0, U1, U2, V0 = FVM_SPLIT, V1, V2, O0, O1, O2 };
    static const uint8_t P[] = {
        U1, V2, FVM_MUL, U2, V1, FVM_MUL, FVM_SUB, FVM_ST(O0),
        U2, V0, FVM_MUL, U0, V2, FVM_MUL, FVM_SUB, FVM_ST(O1),
        U0, V1, FVM_MUL, U1, V0, FVM_MUL, FVM_SUB, FVM_ST(O2),
        FVM_END
    };
    const float *u = a;
    const float *v = b;
    (void)fvm_run(P, a, b);
    CHECK(same_bits(b[3], u[1] * v[2] - u[2] * v[1]));
    CHECK(same_bits(b[4], u[2] * v[0] - u[0] * v[2]));
    CHECK(same_bits(b[5], u[0] * v[1] - u[1] * v[0]));
}

int main(void)
{
    RUN(test_binary_operators);
    RUN(test_unary_and_stack);
    RUN(test_store_and_banks);
    RUN(test_constants);
    RUN(test_nan_in_min_max);
    RUN(test_comparisons_shift_into_the_flags);
    RUN(test_cross_product);
    return unit_summary();
}
