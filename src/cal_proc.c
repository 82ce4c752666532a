/**
 * @file cal_proc.c
 * @brief Calibration procedures (PAPER.txt 2.2): stillness detection in 250 ms blocks, gyro bias,
 * six-position accelerometer, magnetometer ellipsoid fit.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "cal_proc.h"
#include "cal_store.h"
#include "fvm.h"
#include "status.h"
#include "imu_units.h"
#include "pgm.h"
#include "profile.h"
#include "term.h"

/* The magnetometer part of calib_t and a fit result share a layout: offset/centre, matrix,
 * field strength, 13 floats one after the other. */
#define MAG_FLOATS 13u
typedef char mag_layout_same[(offsetof(calib_t, mag_field_ut) -
                              offsetof(calib_t, mag_offset_ut) == 12u * sizeof(float) &&
                              offsetof(mag_fit_result_t, field) -
                              offsetof(mag_fit_result_t, centre) == 12u * sizeof(float)) ? 1 : -1];

/* Texts used more than once: one copy each (every PSTR() is an array of its own) */
static const char S_TIMEOUT[] PROGMEM = "timeout";
static const char S_FIT[] PROGMEM = "fit";
static const char S_COVERAGE[] PROGMEM = "coverage";
static const char S_DONE_OFFSET[] PROGMEM = "done offset=";
static const char S_SAMPLES[] PROGMEM = " samples=";

static const char FACES[] PROGMEM = "x+\0x-\0y+\0y-\0z+\0z-";

const char *calp_face_name_P(uint8_t face)
{
    return &FACES[3u * (face % 6u)];
}

/* The sensors' names (the idle state's is "mag", as the switch this replaces had it): where
 * each starts in SENSORS, by calp_sensor_t */
static const char SENSORS[] PROGMEM = "mag\0gyro\0accel";
static const uint8_t SENSOR_AT[4] PROGMEM = { 0u, 4u, 9u, 0u };

static const char *sensor_name_P(calp_sensor_t s)
{
    return &SENSORS[PGM_READ_U8(&SENSOR_AT[(uint8_t)s & 3u])];
}

/* The first prompt of each procedure, where it starts in PROMPTS by calp_sensor_t */
static const char PROMPTS[] PROGMEM = "Tumble the board slowly\0Keep still 3 s\0"
                                      "Hold each face still 1 s";
static const uint8_t PROMPT_AT[4] PROGMEM = { 0u, 24u, 39u, 0u };

/* The time-outs by calp_sensor_t, in units of 16 ms: el_ms >= T exactly when el_ms / 16 >= T /
 * 16 (floor) for a T that 16 divides; one comparison in calp_feed() for the three */
#define TIMEOUT_16MS(t) ((uint16_t)((t) / 16u))
typedef char timeouts_exact[(CALP_GYRO_TIMEOUT_MS % 16u == 0u &&
                             CALP_ACCEL_TIMEOUT_MS % 16u == 0u &&
                             CALP_MAG_TIMEOUT_MS % 16u == 0u &&
                             CALP_ACCEL_TIMEOUT_MS / 16u <= 0xFFFFu) ? 1 : -1];
static const uint16_t TIMEOUT_AT[4] PROGMEM = {
    0u, TIMEOUT_16MS(CALP_GYRO_TIMEOUT_MS), TIMEOUT_16MS(CALP_ACCEL_TIMEOUT_MS),
    TIMEOUT_16MS(CALP_MAG_TIMEOUT_MS)
};

static void event(calp_sensor_t s, const char *what_P)
{
    term_puts_P(PSTR("@cal "));
    term_puts_P(sensor_name_P(s));
    term_putc(' ');
    term_puts_P(what_P);
}

static void say_P(const char *text_P)
{
    term_puts_P(PSTR("# "));
    term_puts_P(text_P);
    term_eol();
}

static void vec(const float *v, uint8_t n, uint8_t decimals)
{
    for (uint8_t i = 0u; i < n; i++) {
        if (i > 0u) {
            term_putc(',');
        }
        term_fixed(v[i], decimals);
    }
}

static void block_reset(calp_block_t *b, uint32_t now_ms)
{
    /* the sums and sums of squares; the previous means stay */
    memset(b->g_sum, 0, 6u * sizeof(float));
    memset(b->a_sum, 0, 6u * sizeof(float));
    b->n = 0u;
    b->start_ms = now_ms;
}

/* sums_reset() and begin() clear runs of calp_t's fields with one memset each */
typedef char calp_runs_check[(offsetof(calp_t, progress) < offsetof(calp_t, start_ms) &&
                              offsetof(calp_t, start_ms) < offsetof(calp_t, u) &&
                              offsetof(calp_t, u) < offsetof(calp_t, asa) &&
                              offsetof(calp_still_t, still_blocks) <
                                  offsetof(calp_still_t, prompted) &&
                              offsetof(calp_still_t, prompted) < offsetof(calp_still_t, acc_sum) &&
                              offsetof(calp_still_t, acc_sum) < offsetof(calp_still_t, gyr_sum) &&
                              offsetof(calp_still_t, gyr_sum) < offsetof(calp_still_t, sum_n)) ?
                             1 : -1];

static void sums_reset(calp_t *p)
{
    /* still_blocks, prompted, acc_sum, gyr_sum and sum_n lie one after the other (0.0f is
     * all-zero bits) */
    memset(&p->u.st.still_blocks, 0, offsetof(calp_still_t, sum_n) + sizeof p->u.st.sum_n -
                                     offsetof(calp_still_t, still_blocks));
}

void calp_init(calp_t *p)
{
    memset(p, 0, sizeof *p);
    p->sensor = CALP_IDLE;
}

bool calp_is_running(const calp_t *p)
{
    return p->sensor != CALP_IDLE || p->next != CALP_IDLE;
}

/* calp_result()'s place: past the stillness sums and the face means (which the gyro's and the
 * accelerometer's results are made from after their result is begun; it overlays the block,
 * unused by then) and the caller's 124-byte buffer, inside the magnetometer solver's work arrays (the fit's sums and the Cholesky factor, dead when the
 * procedure finishes) and before the solver's result, which mag_result() reads while it writes
 * calp_result() (C99 has no static assert: a negative array size fails the build) */
#define CALP_MAG_RES_AT (offsetof(calp_t, u.mag.area.solve.sv.res) - offsetof(calp_t, u))
typedef char calp_result_check[(CALP_RESULT_OFFSET >= offsetof(calp_still_t, blk) &&
                                CALP_RESULT_OFFSET >= sizeof(cal_store_buf_t) &&
                                CALP_RESULT_OFFSET % 4u == 0u &&
                                CALP_RESULT_OFFSET + sizeof(calib_t) <= CALP_MAG_RES_AT) ? 1 :
                               -1];

calib_t *calp_result(calp_t *p)
{
    return (calib_t *)(void *)((uint8_t *)&p->u + CALP_RESULT_OFFSET);
}

void *calp_scratch(calp_t *p)
{
    return (p->sensor == CALP_IDLE) ? (void *)&p->u : 0;
}

/* "# Left: x+ ..." (lead '#') or the end ". Left: ..." of a face prompt (lead '.'): the faces
 * not yet taken, a line's end */
static NOINLINE void faces_left(char lead, uint8_t done)
{
    term_putc(lead);
    term_puts_P(PSTR(" Left:"));
    const char *name_P = FACES;
    for (uint8_t f = 6u; f != 0u; f--, done >>= 1) {
        if ((done & 1u) == 0u) {
            term_putc(' ');
            term_puts_P(name_P);
        }
        name_P += 3;
    }
    term_eol();
}

static uint8_t popcount6(uint8_t v)
{
    uint8_t n = 0u;
    for (; v != 0u; v &= (uint8_t)(v - 1u)) {   /* clears the lowest bit set */
        n++;
    }
    return n;
}

static void begin(calp_t *p, calp_sensor_t s, uint32_t now_ms)
{
    p->sensor = s;
    /* progress (no face taken, no coverage reported), the block (its previous means too: unused
     * until have_prev), the sums and the sensor's part: mag_fit_init() is a memset of the
     * accumulator too, and solving false */
    memset(&p->progress, 0, offsetof(calp_t, asa) - offsetof(calp_t, progress));
    p->start_ms = now_ms;
    if (s != CALP_MAG) {
        p->u.st.blk.start_ms = now_ms;   /* (the magnetometer's fit lies there) */
    }
    event(s, PSTR("start"));
    term_eol();
    say_P(&PROMPTS[PGM_READ_U8(&PROMPT_AT[(uint8_t)s & 3u])]);
    if (s == CALP_ACCEL) {
        faces_left('#', 0u);
    }
}

void calp_start(calp_t *p, calp_sensor_t sensor, bool chain, const uint8_t asa[3],
                uint32_t now_ms)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        p->asa[i] = asa[i];
    }
    p->chain = chain;
    begin(p, chain ? CALP_GYRO : sensor, now_ms);
}

static calp_event_t fail(calp_t *p, const char *reason_P)
{
    event(p->sensor, PSTR("failed reason="));
    term_puts_P(reason_P);
    term_eol();
    p->sensor = CALP_IDLE;
    p->next = CALP_IDLE;
    p->chain = false;
    return CALP_FAILED;
}

void calp_abort(calp_t *p)
{
    if (p->sensor == CALP_IDLE && p->next != CALP_IDLE) {
        p->sensor = p->next;  /* a chain between two procedures: the next one is the aborted */
    }
    if (p->sensor != CALP_IDLE) {
        (void)fail(p, PSTR("aborted"));
    }
}

/* The procedure of one sensor ended well: chain on, or stop. */
typedef char chain_order[(CALP_ACCEL == CALP_GYRO + 1 && CALP_MAG == CALP_ACCEL + 1) ? 1 : -1];
static calp_event_t finish(calp_t *p)
{
    OPAQUE(p);
    const calp_sensor_t s = p->sensor;
    p->sensor = CALP_IDLE;
    /* the next procedure of a chain begins with the next sample: until then the work area is
     * free for the caller's save (calp_scratch) */
    if (p->chain && s != CALP_MAG) {
        p->next = (calp_sensor_t)(s + 1u);   /* gyro, accel, mag in order */
    } else {
        p->chain = false;
    }
    return CALP_DONE;
}

/* A procedure's result starts as the calibration in force with its own sensor's part marked
 * measured; the caller fills that part in (on a failure *out is not used). */
static NOINLINE void draft(calib_t *out, const calib_t *cal, uint8_t has)
{
    *out = *cal;
    out->flags |= has;
}

/* ------------------------------------------------------------------ stillness */

/* The stillness test runs on the float stack machine (fvm.h): about 20 float operations per
 * block, a byte each in flash instead of a call each. Bank a is one sensor's part of the block
 * (its 3 sums, 3 sums of squares and 3 previous means, in this order), bank b the scratch: the
 * sensor's two limits and n from C, then 1/n and the mean of the axis. */
typedef char block_layout_same[(offsetof(calp_block_t, g_sq) - offsetof(calp_block_t, g_sum) ==
                                3u * sizeof(float) &&
                                offsetof(calp_block_t, g_prev) - offsetof(calp_block_t, g_sum) ==
                                6u * sizeof(float) &&
                                offsetof(calp_block_t, a_sum) - offsetof(calp_block_t, g_sum) ==
                                9u * sizeof(float) &&
                                offsetof(calp_block_t, a_sq) - offsetof(calp_block_t, a_sum) ==
                                3u * sizeof(float) &&
                                offsetof(calp_block_t, a_prev) - offsetof(calp_block_t, a_sum) ==
                                6u * sizeof(float)) ? 1 : -1];
enum { B_SUM = 0, B_SQ = 3, B_PREV = 6 };
enum { K_INV_N = FVM_SPLIT, K_VAR_MAX, K_DRIFT_MAX, K_MEAN, K_N };
/* one axis: m = sum / n; flags: variance sq / n - m^2 above its limit, then |m - prev| above
 * its limit; prev = m */
#define STILL_AXIS(i)                                                                       \
    B_SUM + (i), K_INV_N, FVM_MUL, FVM_ST(K_MEAN),                                         \
    B_SQ + (i), K_INV_N, FVM_MUL, K_MEAN, K_MEAN, FVM_MUL, FVM_SUB, K_VAR_MAX, FVM_GT,     \
    K_MEAN, B_PREV + (i), FVM_SUB, FVM_ABS, K_DRIFT_MAX, FVM_GT, K_MEAN, FVM_ST(B_PREV + (i))
static const uint8_t P_BLOCK_STILL[] PROGMEM = { FVM_K_1, K_N, FVM_DIV, FVM_ST(K_INV_N),
                                                 STILL_AXIS(0), STILL_AXIS(1), STILL_AXIS(2),
                                                 FVM_END };
#define STILL_VAR_FLAGS 0x2Au    /* bits 5, 3, 1: the variance of axes 0, 1, 2 */
#define STILL_ALL_FLAGS 0x3Fu    /* and bits 4, 2, 0: their drift */

/* The squared standard deviation limit and the drift limit of the gyro, then the accelerometer */
static const float STILL_LIMITS[2][2] PROGMEM = {
    { CALP_STILL_GYRO_DPS * CALP_STILL_GYRO_DPS, CALP_DRIFT_GYRO_DPS },
    { CALP_STILL_ACC_MPS2 * CALP_STILL_ACC_MPS2, CALP_DRIFT_ACC_MPS2 },
};

/* A block ended: is the standard deviation of each axis of both sensors, and the drift of their
 * means against the previous block, below the limits? (the previous means are updated for
 * both sensors) */
static bool block_is_still(calp_block_t *b)
{
    float k[5];
    k[K_N - FVM_SPLIT] = (float)b->n;   /* 1 / n by the program (each sensor's run alike) */
    const uint8_t mask = b->have_prev ? STILL_ALL_FLAGS : STILL_VAR_FLAGS;
    uint8_t moved = 0u;
    float *part = b->g_sum;
    for (uint8_t i = 0u; i < 2u; i++) {
        memcpy_P(&k[1], STILL_LIMITS[i], 2u * sizeof(float));
        moved |= (uint8_t)(fvm_run(P_BLOCK_STILL, part, k) & mask);
        part += 9;   /* the accelerometer's part */
    }
    b->have_prev = true;
    return moved == 0u;
}

/* The mean over the consecutive still blocks: out = sum / sum_n, each axis, on the float stack
 * machine (bank a the sums, bank b out, which holds n until the three quotients are stored). */
static const uint8_t P_MEAN[] PROGMEM = {
    0u, FVM_SPLIT, FVM_DIV, 1u, FVM_SPLIT, FVM_DIV, 2u, FVM_SPLIT, FVM_DIV,
    FVM_ST(FVM_SPLIT + 2u), FVM_ST(FVM_SPLIT + 1u), FVM_ST(FVM_SPLIT), FVM_END
};

static void still_mean(const float *sum, uint16_t n, float *out)
{
    *out = (float)n;
    (void)fvm_run(P_MEAN, (float *)(uintptr_t)sum, out);   /* reads bank a only */
}

/* ------------------------------------------------------------------ gyro */

/* The board was still long enough: the bias is the mean of the episode (eq. 18). */
static calp_event_t gyro_done(calp_t *p, const calib_t *cal, calib_t *out)
{
    draft(out, cal, CALIB_HAS_GYRO);
    still_mean(p->u.st.gyr_sum, p->u.st.sum_n, out->gyro_bias_dps);
    event(CALP_GYRO, PSTR("done bias="));
    vec(out->gyro_bias_dps, 3u, 3u);
    term_puts_P(S_SAMPLES);
    term_u32(p->u.st.sum_n);
    term_eol();
    return finish(p);
}

/* ------------------------------------------------------------------ accelerometer */

/* One row of the six-face solve on the float stack machine (fvm.h): bank a is component i of
 * the faces (face j+ at 6 j, j- at 6 j + 3: a walk down column i of mean), bank b the row S_i0
 * S_i1 S_i2, the offset b_i, then constants. Flags, two per entry then one for the offset: the
 * entry is a sane diagonal (|S_ij - 1| < 0.2: scale off by less than 20 %), it is a sane cross
 * term (|S_ij| < 0.1: faces square to each other), |b_i| < 3 (300 mg). */
enum { R_S0 = FVM_SPLIT, R_S1, R_S2, R_B, R_HALF_G, R_SIXTH, R_TOL_DIAG, R_TOL_CROSS, R_TOL_B };
#define SOLVE_ENTRY(j, s)                                                                   \
    6 * (j) + 3, 6 * (j), FVM_SUB, R_HALF_G, FVM_MUL, FVM_ST(s),                            \
    R_TOL_DIAG, s, FVM_K_1, FVM_SUB, FVM_ABS, FVM_GT, R_TOL_CROSS, s, FVM_ABS, FVM_GT
#define SOLVE_PAIR(j) 6 * (j), 6 * (j) + 3, FVM_ADD, R_SIXTH, FVM_MUL, FVM_ADD
static const uint8_t P_SOLVE_ROW[] PROGMEM = {
    SOLVE_ENTRY(0, R_S0), SOLVE_ENTRY(1, R_S1), SOLVE_ENTRY(2, R_S2),
    FVM_K_0, SOLVE_PAIR(0), SOLVE_PAIR(1), SOLVE_PAIR(2), FVM_ST(R_B),
    R_TOL_B, R_B, FVM_ABS, FVM_GT, FVM_END
};
static const float SOLVE_K[R_TOL_B + 1 - R_HALF_G] PROGMEM = {
    0.5f / IMU_G_MPS2, 0.5f / 3.0f, 0.2f, 0.1f, 3.0f
};
/* the flags row i needs: the diagonal test of entry i, the cross test of the others, the
 * offset (entry 0 in bits 6 and 5, entry 1 in 4 and 3, entry 2 in 2 and 1, the offset bit 0) */
static const uint8_t SOLVE_NEED[3] PROGMEM = { 0x4Bu, 0x33u, 0x2Du };

/* |det S| > 0.5 (false for NaN), then det S replaced by 1 / det S (bank a and b the one
 * float) */
static const uint8_t P_INV_DET[] PROGMEM = {
    0u, FVM_ABS, FVM_K_HALF, FVM_GT, FVM_K_1, 0u, FVM_DIV, FVM_ST(0u), FVM_END
};

bool calp_accel_solve(const float mean[6][3], float offset[3], float m[3][3])
{
    /* Face j+ (body axis j down) sees f = -g e_j, face j- sees +g e_j. With raw = S f + b:
     * column j of S = (raw_j- - raw_j+) / 2g, and b = (raw_j+ + raw_j-) / 2 from every pair
     * (averaged). Eqs. 15-16 of the paper are the diagonal of this; the off-diagonal terms are
     * the cross-axis (misalignment) terms. Row i of S and offset i come from component i of
     * the faces. */
    float s[3][3];
    float b[R_TOL_B + 1 - FVM_SPLIT];
    memcpy_P(&b[R_HALF_G - FVM_SPLIT], SOLVE_K, sizeof SOLVE_K);
    float *sr = &s[0][0];
    for (uint8_t i = 0u; i < 3u; i++) {
        const uint8_t ok = fvm_run(P_SOLVE_ROW, (float *)(uintptr_t)&mean[0][i], b);
        const uint8_t need = PGM_READ_U8(&SOLVE_NEED[i]);
        if ((ok & need) != need) {
            return false;
        }
        memcpy(sr, b, 3u * sizeof(float));
        sr += 3;
        offset[i] = b[R_B - FVM_SPLIT];
    }
    /* M = S^-1 = adj S / det S; |det S| must exceed 0.5 (no accelerometer has scales that
     * small), false for NaN */
    float d = mag_fit_adj3((const float(*)[3])s, m);
    if (fvm_run(P_INV_DET, &d, &d) == 0u) {
        return false;
    }
    mag_fit_scale(&m[0][0], 9u, d);
    return true;
}

/* The face programs: bank a is the mean specific force f and a fourth float, the angle's place;
 * P_FACE_OFF's bank b starts at f_k (f + k). */
enum { F_X = 0, F_Y, F_Z, F_OFF, F_LEN };
enum { F_K = FVM_SPLIT };
/* flags: bit 2 |f_y| > |f_x|, bit 1 |f_z| > |f_x|, bit 0 |f_z| > |f_y| */
static const uint8_t P_FACE_AXIS[] PROGMEM = {
    F_Y, FVM_ABS, F_X, FVM_ABS, FVM_GT, F_Z, FVM_ABS, F_X, FVM_ABS, FVM_GT,
    F_Z, FVM_ABS, F_Y, FVM_ABS, FVM_GT, FVM_END
};
/* with f_k in F_K: the angle between f and axis k, atan2(|f across axis k|, |f along k|) in
 * degrees (as angles_atan2_deg()), |f across| = sqrt(|f|^2 - f_k^2), into F_OFF; flags: bit 1
 * the angle above 10 deg (CALP_FACE_MAX_DEG, 2 (2 2 + 1) exactly; false for NaN), bit 0 f_k < 0 */
typedef char face_max_is_10[((int)CALP_FACE_MAX_DEG == 10) ? 1 : -1];
static const uint8_t P_FACE_OFF[] PROGMEM = {
    F_X, F_X, FVM_MUL, F_Y, F_Y, FVM_MUL, FVM_ADD, F_Z, F_Z, FVM_MUL, FVM_ADD,
    F_K, F_K, FVM_MUL, FVM_SUB, FVM_SQRT, F_K, FVM_ABS, FVM_ATAN2, FVM_K_DEG, FVM_MUL,
    FVM_DUP, FVM_ST(F_OFF), FVM_K_2, FVM_K_2, FVM_K_2, FVM_MUL, FVM_K_1, FVM_ADD, FVM_MUL,
    FVM_GT, FVM_K_0, F_K, FVM_GT, FVM_END
};

/* The axis k for each value gt of those flags, in bits 2 gt + 1 .. 2 gt: for gt 4..7 (|f_y| >
 * |f_x|) z if |f_z| > |f_y|, else y; for gt 0..3 z if |f_z| > |f_x|, else x */
#define FACE_AXIS_K 0x99A0u

#define FACE_NONE 0xFFu

/* Face of a still specific-force vector f[0..2]: 0..5, or FACE_NONE if no axis is within 10
 * degrees of gravity; f[F_OFF] = angle to the nearest axis. */
static uint8_t face_of(float f[F_LEN])
{
    /* k: the axis of the largest |f_k|, the first of equals (bank b unused) */
    const uint8_t gt = fvm_run(P_FACE_AXIS, f, f);
    const uint8_t k = (uint8_t)((FACE_AXIS_K >> (2u * gt)) & 3u);
    const uint8_t fl = fvm_run(P_FACE_OFF, f, &f[k]);
    if ((fl & 2u) != 0u) {
        return FACE_NONE;
    }
    /* f is the reaction to gravity: pointing up. Axis k down means f_k < 0: face "k+". */
    return (uint8_t)(2u * k + (fl ^ 1u));
}

/* The figures of a solved accelerometer calibration (fvm.h). P_SCALE_CROSS: bank a is M, bank b
 * gets the paper's scale factor of each axis, 1 / M_ii, then the cross terms M_01 M_02 M_12.
 * P_RESIDUAL: bank a is a calibrated face mean c, bank b holds g and 1000 / g from C and gets
 * (|c| - g) in mg. */
enum { M00 = 0, M01, M02, M10, M11, M12, M20, M21, M22 };
enum { V_SCALE = FVM_SPLIT, V_CROSS = FVM_SPLIT + 3, V_G = FVM_SPLIT + 6, V_MG, V_RES };
static const uint8_t P_SCALE_CROSS[] PROGMEM = {
    FVM_K_1, M00, FVM_DIV, FVM_ST(V_SCALE), FVM_K_1, M11, FVM_DIV, FVM_ST(V_SCALE + 1),
    FVM_K_1, M22, FVM_DIV, FVM_ST(V_SCALE + 2),
    M01, FVM_ST(V_CROSS), M02, FVM_ST(V_CROSS + 1), M12, FVM_ST(V_CROSS + 2), FVM_END
};
static const uint8_t P_RESIDUAL[] PROGMEM = {
    F_X, F_X, FVM_MUL, F_Y, F_Y, FVM_MUL, FVM_ADD, F_Z, F_Z, FVM_MUL, FVM_ADD, FVM_SQRT,
    V_G, FVM_SUB, V_MG, FVM_MUL, FVM_ST(V_RES), FVM_END
};
static const float RESIDUAL_K[2] PROGMEM = { IMU_G_MPS2, 1000.0f / IMU_G_MPS2 };

static NOINLINE calp_event_t accel_done(calp_t *p, const calib_t *cal, calib_t *out)
{
    draft(out, cal, CALIB_HAS_ACCEL);  /* solved in place: on a failure *out is not used */
    float *offset = out->accel_offset_mps2;
    if (!calp_accel_solve(p->u.st.mean, offset, out->accel_m)) {
        say_P(PSTR("Faces not flat?"));
        return fail(p, S_FIT);
    }
    float v[V_RES + 1 - FVM_SPLIT];
    event(CALP_ACCEL, S_DONE_OFFSET);
    vec(offset, 3u, 4u);
    (void)fvm_run(P_SCALE_CROSS, &out->accel_m[0][0], v);
    term_puts_P(PSTR(" scale="));
    vec(&v[V_SCALE - FVM_SPLIT], 3u, 4u);
    term_puts_P(PSTR(" cross="));
    vec(&v[V_CROSS - FVM_SPLIT], 3u, 4u);
    memcpy_P(&v[V_G - FVM_SPLIT], RESIDUAL_K, sizeof RESIDUAL_K);
    const float *mean = p->u.st.mean[0];
    for (uint8_t f = 0u; f < 6u; f++) {
        float c[3];
        calib_apply(offset, out->accel_m, mean, c);
        mean += 3;
        (void)fvm_run(P_RESIDUAL, c, v);
        v[f] = v[V_RES - FVM_SPLIT];   /* the scale and cross terms are printed: reuse */
    }
    term_puts_P(PSTR(" residual_mg="));
    vec(v, 6u, 2u);
    term_eol();
    return finish(p);
}

/* A still episode long enough for a face: take it, or say why not (once per episode). The faces
 * taken are p->progress, a bit each. */
static calp_event_t accel_still(calp_t *p, const calib_t *cal, calib_t *out)
{
    float f[F_LEN];
    still_mean(p->u.st.acc_sum, p->u.st.sum_n, f);
    const uint8_t face = face_of(f);
    p->u.st.prompted = true;  /* one capture or prompt per still episode */
    if (face == FACE_NONE) {
        term_puts_P(PSTR("# Not on a face: "));
        term_fixed(f[F_OFF], 0u);
        term_puts_P(PSTR(" deg off"));
        term_eol();
        return CALP_RUNNING;
    }
    const char *name_P = &FACES[3u * face];   /* calp_face_name_P(), face < 6 */
    uint8_t bit = 1u;
    for (uint8_t i = face; i != 0u; i--) {
        bit = (uint8_t)(bit << 1);   /* 1 << face in 8 bits */
    }
    const bool again = (p->progress & bit) != 0u;
    if (!again) {
        memcpy(p->u.st.mean[face], f, sizeof p->u.st.mean[face]);
        p->progress |= bit;
        event(CALP_ACCEL, PSTR("face "));
        term_puts_P(name_P);
        term_eol();
        if (p->progress == 0x3Fu) {
            return accel_done(p, cal, out);
        }
    }
    /* "# Face z+ done. Left: ..." for a face taken before, else "# Face z+ (2 of 6).
     * Left: ...": one copy of the common parts */
    term_puts_P(PSTR("# Face "));
    term_puts_P(name_P);
    if (again) {
        term_puts_P(PSTR(" done"));
    } else {
        term_puts_P(PSTR(" ("));
        term_u32(popcount6(p->progress));
        term_puts_P(PSTR(" of 6)"));
    }
    faces_left('.', p->progress);
    return CALP_RUNNING;
}

/* ------------------------------------------------------------------ magnetometer */

NOINLINE void calp_feed_mag(calp_t *p, const int16_t counts[3])
{
    if (p->sensor != CALP_MAG || p->u.mag.solving) {
        return;
    }
    PROFILE_MARK(PROFILE_MAG_ADD);
    (void)mag_fit_add(&p->u.mag.area.fit, counts);
    PROFILE_MARK(PROFILE_MAG_ADD | PROFILE_END);
    const uint8_t cov = mag_fit_coverage_pct(&p->u.mag.area.fit);
    const uint8_t tens = (uint8_t)(cov / 10u);
    if (tens > p->progress) {   /* the tens reported so far */
        p->progress = tens;
        event(CALP_MAG, PSTR("progress "));
        term_u32((uint32_t)tens * 10u);
        term_eol();
    }
}

/* Units per count and the AK8963-to-body axes, body = (y, -x, z) (HARDWARE.md 3.4), from the
 * conversion of the samples itself: a count of 1 on each axis gives each axis' uT per count
 * ((1 (ASA + 128)) k is (ASA + 128) k exactly) with the body's signs. Written over the identity
 * that mag_fit_solve_begin() puts in res.w without a frame: where the frame waits for the frame
 * change (mag_fit.h), so neither a 3 x 3 copy on the stack nor its copy into the solver. */
static void mag_frame(const uint8_t asa[3], float t[3][3])
{
    int16_t one[3];
    float d[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        one[i] = 1;   /* a loop: an initialised array would be copied from a constant in RAM */
    }
    imu_mag_body_ut(one, asa, d);
    OPAQUE(t);
    t[0][0] = 0.0f;
    t[1][1] = 0.0f;
    t[0][1] = d[0];
    t[1][0] = d[1];
    t[2][2] = d[2];
}

/* What a refusal says, by status (MAG_FIT_ERR_SAMPLES -1 first): the coverage refusal that
 * reaches here comes from the spread gate ("one-sided"); the others are no ellipsoid */
static const char REFUSALS[] PROGMEM = "no ellipsoid\0one-sided\0residual\0field";
static const uint8_t REFUSAL_AT[8] PROGMEM = { 0u, 13u, 0u, 0u, 23u, 32u, 0u, 0u };
typedef char refusal_order[(MAG_FIT_ERR_SAMPLES == -1 && MAG_FIT_ERR_COVERAGE == -2 &&
                            MAG_FIT_ERR_RESIDUAL == -5 && MAG_FIT_ERR_FIELD == -6 &&
                            MAG_FIT_ERR_STATE == -7) ? 1 : -1];

static calp_event_t mag_result(calp_t *p, mag_fit_status_t st, const calib_t *cal,
                               calib_t *out)
{
    /* the solve ran in the body frame and uT (mag_poll's cfg.frame): on OK the figures are the
     * result */
    const mag_fit_result_t *body = mag_fit_solve_figures(&p->u.mag.area.solve.sv);
    OPAQUE(body); /* its fields within the short loads' reach of one pointer */
    const mag_fit_result_t *fig = body;
    if (st != MAG_FIT_OK) {
        term_puts_P(PSTR("# Fit refused: "));
        term_puts_P(&REFUSALS[PGM_READ_U8(&REFUSAL_AT[(uint8_t)(-1 - (int8_t)st) & 7u])]);
        term_puts_P(PSTR(", residual % "));
        term_fixed(fig->residual_pct, 2u);
        term_eol();
        return fail(p, st == MAG_FIT_ERR_COVERAGE ? S_COVERAGE : S_FIT);
    }
    draft(out, cal, CALIB_HAS_MAG);
    /* centre, w, field lie in the same order in both (checked below at compile time) */
    memcpy(out->mag_offset_ut, body->centre, MAG_FLOATS * sizeof(float));
    event(CALP_MAG, S_DONE_OFFSET);
    vec(body->centre, 3u, 2u);
    term_puts_P(PSTR(" field="));
    term_fixed(body->field, 2u);
    term_puts_P(PSTR(" residual="));
    term_fixed(body->residual_pct, 2u);
    term_puts_P(PSTR(" coverage="));
    term_u32(body->coverage_pct);
    term_puts_P(S_SAMPLES);
    term_u32(body->n);
    term_eol();
    return finish(p);
}

/* The magnetometer's part of calp_feed(): the solve's steps, its start, the time-out (@p late:
 * the procedure's time is up). Inlined with mag_result() into calp_feed(), bound to the global
 * like it: about 100 bytes less than out of line. */
static calp_event_t mag_poll(calp_t *p, bool late, const calib_t *cal, calib_t *out)
{
    if (p->u.mag.solving) {
        PROFILE_MARK(PROFILE_MAG_SOLVE);
        const mag_fit_status_t st = mag_fit_solve_step(&p->u.mag.area.solve.sv);
        PROFILE_MARK(PROFILE_MAG_SOLVE | PROFILE_END);
        return (st == MAG_FIT_BUSY) ? CALP_RUNNING : mag_result(p, st, cal, out);
    }
    const uint8_t cov = mag_fit_coverage_pct(&p->u.mag.area.fit);
    const uint32_t n = mag_fit_count(&p->u.mag.area.fit);
    if (cov >= CALP_MAG_COVERAGE_PCT && n >= MAG_FIT_MIN_SAMPLES) {
        /* the default gates (cfg NULL); the solve gives the result in the body frame and uT
         * directly, so the field gate (15..100 uT) applies as it is: field_scale stays 1 */
        p->u.mag.solving = true;
        mag_fit_solver_t *sv = &p->u.mag.area.solve.sv;
        mag_fit_solve_begin(sv, &p->u.mag.area.fit, NULL);
        mag_frame(p->asa, sv->res.w);
        return CALP_RUNNING;
    }
    if (late) {
        if (n == 0u) {
            say_P(PSTR("No mag data"));
            return fail(p, S_TIMEOUT);
        }
        term_puts_P(PSTR("# Only "));
        term_u32(cov);
        term_puts_P(PSTR(" % covered"));
        term_eol();
        return fail(p, S_COVERAGE);
    }
    return CALP_RUNNING;
}

/* ------------------------------------------------------------------ feeding */

/* A still block joins the sums of the episode: acc_sum += a_sum, gyr_sum += g_sum, on the
 * float stack machine (bank a acc_sum and gyr_sum, adjacent; bank b the block from g_sum). */
typedef char still_sums_adjacent[(offsetof(calp_still_t, gyr_sum) -
                                  offsetof(calp_still_t, acc_sum) ==
                                  3u * sizeof(float)) ? 1 : -1];
#define SUMS_ADD(i, src) (i), FVM_SPLIT + (src), FVM_ADD, FVM_ST(i)
static const uint8_t P_SUMS_ADD[] PROGMEM = {
    SUMS_ADD(0u, 9u), SUMS_ADD(1u, 10u), SUMS_ADD(2u, 11u),
    SUMS_ADD(3u, 0u), SUMS_ADD(4u, 1u), SUMS_ADD(5u, 2u), FVM_END
};

/* sum[0..2] += v, sum[3..5] += v^2 (g_sum/g_sq and a_sum/a_sq are adjacent). A pointer walk:
 * avr-gcc 5.4 with -flto miscompiled the indexed form of such loops (r31 taken as a scratch
 * while Z still held a live address). */
static NOINLINE void block_add(float *sum, const float *v)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        const float x = *v++;
        sum[3] += x * x;
        *sum++ += x;
    }
}

/* Free to be inlined into its one caller in the firmware and bound to the global there (no
 * noclone): its fields are then absolute addresses, and the image is about 190 bytes smaller
 * than with the pointer kept. */
calp_event_t calp_feed(calp_t *p, const float acc[3], const float gyr[3], uint32_t now_ms,
                       const calib_t *cal, calib_t *out)
{
    const calp_sensor_t s = p->sensor;
    if (s == CALP_IDLE) {
        if (p->next != CALP_IDLE) {
            begin(p, p->next, now_ms);
            p->next = CALP_IDLE;
        }
        return CALP_RUNNING;
    }
    /* the time since the procedure began against its time-out (acted on when the procedure
     * looks at it: the gyro and the accelerometer at a block's end) */
    const bool late = ((now_ms - p->start_ms) >> 4) >= PGM_READ_U16(&TIMEOUT_AT[(uint8_t)s & 3u]);
    if (s == CALP_MAG) {
        return mag_poll(p, late, cal, out);
    }
    calp_block_t *b = &p->u.st.blk;
    block_add(b->g_sum, gyr);
    block_add(b->a_sum, acc);
    b->n++;
    if (now_ms - b->start_ms < CALP_BLOCK_MS || b->n < 10u) {
        return CALP_RUNNING;
    }
    const bool still = block_is_still(b);
    if (still) {
        (void)fvm_run(P_SUMS_ADD, p->u.st.acc_sum, b->g_sum);
        p->u.st.sum_n += b->n;
        p->u.st.still_blocks++;
    }
    block_reset(b, now_ms);
    /* the gyro and the accelerometer alike: a moving block ends the still episode; one still
     * long enough gives the gyro's result, or the accelerometer's face (once per episode:
     * prompted; the gyro's never is) */
    const bool gyro = s == CALP_GYRO;
    calp_event_t ev = CALP_RUNNING;
    if (!still) {
        if (gyro && p->u.st.still_blocks > 0u) {
            say_P(PSTR("Moved: restarting"));
        }
        sums_reset(p);
    } else if (!p->u.st.prompted &&
               p->u.st.still_blocks >= (gyro ? CALP_GYRO_STILL_MS : CALP_FACE_STILL_MS) /
                                   CALP_BLOCK_MS) {
        ev = gyro ? gyro_done(p, cal, out) : accel_still(p, cal, out);
    }
    if (ev == CALP_RUNNING && late) {
        if (gyro) {
            say_P(PSTR("Never still"));
        }
        ev = fail(p, S_TIMEOUT);
    }
    return ev;
}
