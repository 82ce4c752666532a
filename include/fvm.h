/**
 * @file fvm.h
 * @brief A tiny stack machine for straight-line float arithmetic, its programs kept in flash.
 *
 * Why: on the AVR every float operation is a call whose eight argument bytes must be loaded
 * and whose four result bytes stored, about 28 bytes of code per operation. A program of this
 * machine spends one byte per operand or operator instead, so the arithmetic of the filter's
 * correction and of the calibrated means costs a tenth of the flash. It is for code that runs
 * tens or hundreds of times a second (about 40 extra cycles per byte); the per-sample
 * prediction stays in C.
 *
 * A program is a byte string in reverse Polish notation:
 *   0x00-0x3F  push register i      (the value itself: `R_X` in a program pushes R_X)
 *   0x40-0x7F  pop into register i  (FVM_ST(i))
 *   0x80-0x9F  push constant k      (FVM_K_*: the table of fvm.c)
 *   0xA0-      operators            (FVM_ADD ... FVM_END)
 * Registers 0 .. FVM_SPLIT-1 are a[i], the others b[i - FVM_SPLIT]: typically a is the
 * object's float state and b the caller's scratch. Binary operators take the next-to-top x and
 * the top y and leave x op y. The host build checks the stack depth and the register indices
 * of every program it runs (the tests run them all); the AVR build trusts them.
 */
#ifndef FVM_H
#define FVM_H

#include <stdint.h>

#define FVM_SPLIT 40u   /**< registers below come from a, the rest from b */
#define FVM_DEPTH 6u    /**< the value stack's depth (the deepest program needs 5) */

#define FVM_ST(i) ((uint8_t)(0x40u | (i)))   /**< pop into register i */

enum {
    FVM_K_0 = 0x80, /**< 0 */
    FVM_K_1,        /**< 1 */
    FVM_K_HALF,     /**< 0.5 */
    FVM_K_2,        /**< 2 */
    FVM_K_RAD,      /**< pi / 180 */
    FVM_K_DEG,      /**< 180 / pi */
    FVM_K_HALF_RAD, /**< pi / 360: degrees to half angles in rad */
    FVM_K_RSQRT_A,  /**< the Newton step of FVM_RSQRT0: y0 A (B - x y0^2) */
    FVM_K_RSQRT_B,
    FVM_K_ROLL_MIN, /**< -179.99498, the float above -179.994995 (x <= -179.994995, which
                         prints as -180.00, is this > x) */
    /* the filter's constants (fusion.h, fusion.c) */
    FVM_K_BIAS_MAX,     /**< the bias feedback's bound, rad/s */
    FVM_K_STILL_TURN2,  /**< FUSION_STILL_TURN^2 */
    FVM_K_REJECT_HOLD,  /**< FUSION_REJECT_HOLD_S */
    FVM_K_RECOVERY,     /**< FUSION_RECOVERY_S */
    FVM_K_NINTH,        /**< 1/9 */
    FVM_K_NEAR_LO,      /**< 0.98: quat_normalise()'s bounds of |q|^2 */
    FVM_K_NEAR_HI,      /**< 1.02 */
    FVM_K_TINY2,        /**< 1e-12 */
    FVM_K_INF,          /**< +infinity */
    FVM_K_ONE_UP,       /**< 1.0000001, the float above 1 (x <= 1 is this > x) */
    FVM_K_COUNT_    /* not a constant: the table's size is FVM_K_COUNT_ - FVM_K_0 */
};

enum {
    FVM_ADD = 0xA0, /**< x + y */
    FVM_SUB,        /**< x - y */
    FVM_MUL,        /**< x * y */
    FVM_DIV,        /**< x / y */
    FVM_ATAN2,      /**< atan2(x, y), rad */
    FVM_NEG,        /**< -y (the unary functions of the top from here to FVM_RSQRT0) */
    FVM_SQRT,       /**< sqrt(y) */
    FVM_SIN,        /**< sin(y), y in rad */
    FVM_COS,        /**< cos(y), y in rad */
    FVM_RSQRT0,     /**< the first guess of 1/sqrt(y) (y > 0 and finite) of Moroz et al.
                         (2018), for a Newton step in the program */
    FVM_DUP,        /**< y y */
    FVM_ABS,        /**< |y| (but -0 and a NaN keep their sign) */
    FVM_SWAP,       /**< y x */
    FVM_MIN,        /**< (y < x) ? y : x (so a NaN x stays) */
    FVM_MAX,        /**< (y > x) ? y : x */
    FVM_GT,         /**< pops x and y, shifts (x > y) into the flags (false for NaN) */
    FVM_END         /**< stop */
};

/**
 * Run a program (in flash on the AVR) over the registers a and b.
 * @return the flags: the result of the last FVM_GT in bit 0, the one before in bit 1, ...
 */
uint8_t fvm_run(const uint8_t *prog, float *a, float *b);

#endif /* FVM_H */
