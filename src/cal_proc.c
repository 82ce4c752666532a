/**
 * @file cal_proc.c
 * @brief Calibration procedures (PAPER.txt 2.2): stillness detection in 250 ms blocks, gyro bias,
 * six-position accelerometer, magnetometer ellipsoid fit.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "cal_proc.h"
#include "status.h"
#include "imu_units.h"
#include "pgm.h"
#include "profile.h"
#include "term.h"

/* Out of line and not cloned for the one calp_t of the firmware: with -flto, gcc otherwise
 * makes a copy of a function bound to the global's address (a ".constprop" clone), and every
 * field access then is a 4-byte lds/sts instead of a 2-byte ldd/std through the pointer. */
#if defined(__GNUC__) && !defined(__clang__)
#define KEEP_PTR __attribute__((noinline, noclone))
#else
#define KEEP_PTR
#endif

/* The magnetometer part of calib_t and a fit result share a layout: offset/centre, matrix,
 * field strength, 13 floats one after the other. */
#define MAG_FLOATS 13u
typedef char mag_layout_same[(offsetof(calib_t, mag_field_ut) -
                              offsetof(calib_t, mag_offset_ut) == 12u * sizeof(float) &&
                              offsetof(mag_fit_result_t, field) -
                              offsetof(mag_fit_result_t, centre) == 12u * sizeof(float)) ? 1 : -1];

/* avr-libc's fabsf is the double fabs (both 32-bit there): keep the types float */
static float absf(float x)
{
    return (x < 0.0f) ? -x : x;
}

static const char FACES[] PROGMEM = "x+\0x-\0y+\0y-\0z+\0z-";

const char *calp_face_name_P(uint8_t face)
{
    return &FACES[3u * (face % 6u)];
}

static const char *sensor_name_P(calp_sensor_t s)
{
    switch (s) {
    case CALP_GYRO:
        return PSTR("gyro");
    case CALP_ACCEL:
        return PSTR("accel");
    default:
        return PSTR("mag");
    }
}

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
    for (uint8_t i = 0u; i < 3u; i++) {
        b->g_sum[i] = b->g_sq[i] = b->a_sum[i] = b->a_sq[i] = 0.0f;
    }
    b->n = 0u;
    b->start_ms = now_ms;
}

static void sums_reset(calp_t *p)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        p->acc_sum[i] = 0.0f;
        p->gyr_sum[i] = 0.0f;
    }
    p->sum_n = 0u;
    p->still_blocks = 0u;
    p->prompted = false;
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

void *calp_scratch(calp_t *p)
{
    return (p->sensor == CALP_IDLE) ? (void *)&p->u : 0;
}

static void remaining_faces(uint8_t done)
{
    for (uint8_t f = 0u; f < 6u; f++) {
        if ((done & (1u << f)) == 0u) {
            term_putc(' ');
            term_puts_P(calp_face_name_P(f));
        }
    }
}

static uint8_t popcount6(uint8_t v)
{
    uint8_t n = 0u;
    for (uint8_t f = 0u; f < 6u; f++) {
        n = (uint8_t)(n + ((v >> f) & 1u));
    }
    return n;
}

static void begin(calp_t *p, calp_sensor_t s, uint32_t now_ms)
{
    p->sensor = s;
    p->progress = 0u;
    p->start_ms = now_ms;
    p->blk.have_prev = false;
    block_reset(&p->blk, now_ms);
    sums_reset(p);
    event(s, PSTR("start"));
    term_eol();
    if (s == CALP_GYRO) {
        say_P(PSTR("Keep still 3 s"));
    } else if (s == CALP_ACCEL) {
        p->u.accel.done = 0u;
        say_P(PSTR("Hold each face still 1 s"));
        term_puts_P(PSTR("# Left:"));
        remaining_faces(0u);
        term_eol();
    } else {
        mag_fit_init(&p->u.mag.fit);
        p->u.mag.solving = false;
        p->u.mag.reported = 0u;
        say_P(PSTR("Tumble the board slowly"));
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
static calp_event_t finish(calp_t *p)
{
    const calp_sensor_t s = p->sensor;
    p->sensor = CALP_IDLE;
    /* the next procedure of a chain begins with the next sample: until then the work area is
     * free for the caller's save (calp_scratch) */
    if (p->chain && s != CALP_MAG) {
        p->next = (s == CALP_GYRO) ? CALP_ACCEL : CALP_MAG;
    } else {
        p->chain = false;
    }
    return CALP_DONE;
}

/* ------------------------------------------------------------------ stillness */

/* One sensor of a block that ended: is the standard deviation of each axis and the drift of
 * the mean against the previous block below the thresholds? @p sum holds the 3 sums and then
 * the 3 sums of squares; @p prev the previous means (replaced by these); @p var_max is the
 * squared standard deviation threshold. Pointer walks: see vec_add. */
static NOINLINE bool sensor_is_still(const float *sum, float *prev, float inv_n, bool have_prev,
                                     float var_max, float drift_max)
{
    bool still = true;
    for (uint8_t i = 0u; i < 3u; i++) {
        const float m = sum[0] * inv_n;
        const float var = sum[3] * inv_n - m * m;
        sum++;
        if (var > var_max || (have_prev && absf(m - *prev) > drift_max)) {
            still = false;
        }
        *prev++ = m;
    }
    return still;
}

/* A block ended: is it still? (both sensors; the previous means are updated for both) */
static bool block_is_still(calp_block_t *b)
{
    const float inv_n = 1.0f / (float)b->n;
    const bool g = sensor_is_still(b->g_sum, b->g_prev, inv_n, b->have_prev,
                                   CALP_STILL_GYRO_DPS * CALP_STILL_GYRO_DPS, CALP_DRIFT_GYRO_DPS);
    const bool a = sensor_is_still(b->a_sum, b->a_prev, inv_n, b->have_prev,
                                   CALP_STILL_ACC_MPS2 * CALP_STILL_ACC_MPS2, CALP_DRIFT_ACC_MPS2);
    b->have_prev = true;
    return g && a;
}

/* ------------------------------------------------------------------ gyro */

static calp_event_t gyro_block(calp_t *p, bool still, uint32_t now_ms, const calib_t *cal,
                               calib_t *out)
{
    if (!still) {
        if (p->still_blocks > 0u) {
            say_P(PSTR("Moved: restarting"));
        }
        sums_reset(p);
    } else if (p->still_blocks * CALP_BLOCK_MS >= CALP_GYRO_STILL_MS) {
        *out = *cal;
        for (uint8_t i = 0u; i < 3u; i++) {
            out->gyro_bias_dps[i] = p->gyr_sum[i] / (float)p->sum_n;
        }
        out->flags |= CALIB_HAS_GYRO;
        event(CALP_GYRO, PSTR("done bias="));
        vec(out->gyro_bias_dps, 3u, 3u);
        term_puts_P(PSTR(" samples="));
        term_u32(p->sum_n);
        term_eol();
        return finish(p);
    }
    if (now_ms - p->start_ms >= CALP_GYRO_TIMEOUT_MS) {
        say_P(PSTR("Never still"));
        return fail(p, PSTR("timeout"));
    }
    return CALP_RUNNING;
}

/* ------------------------------------------------------------------ accelerometer */

/* |v| < lim, false for NaN: the sanity tests of the accelerometer solution (one copy of the
 * float compare instead of one per test). */
static NOINLINE bool is_within(float v, float lim)
{
    return absf(v) < lim;
}

bool calp_accel_solve(const float mean[6][3], float offset[3], float m[3][3])
{
    /* Face j+ (body axis j down) sees f = -g e_j, face j- sees +g e_j. With raw = S f + b:
     * column j of S = (raw_j- - raw_j+) / 2g, and b = (raw_j+ + raw_j-) / 2 from every pair
     * (averaged). Eqs. 15-16 of the paper are the diagonal of this; the off-diagonal terms are
     * the cross-axis (misalignment) terms. Row i of S and offset i come from component i of
     * the faces: a pointer walk down that column of mean (face j+ at 6 j, j- at 6 j + 3). */
    float s[3][3];
    float *sr = &s[0][0];
    for (uint8_t i = 0u; i < 3u; i++) {
        const float *f = &mean[0][i];
        float b = 0.0f;
        for (uint8_t j = 0u; j < 3u; j++) {
            const float plus = f[0];
            const float minus = f[3];
            f += 6;
            const float v = (minus - plus) * (0.5f / IMU_G_MPS2);
            *sr++ = v;
            b += (plus + minus) * (0.5f / 3.0f);
            /* scale off by 20 %, or faces not square to each other */
            if (!((i == j) ? is_within(v - 1.0f, 0.2f) : is_within(v, 0.1f))) {
                return false;
            }
        }
        offset[i] = b;
        if (!is_within(b, 3.0f)) {
            return false;  /* 300 mg: no real accelerometer, or the faces were not still */
        }
    }
    /* M = S^-1 = adj S / det S; |det S| must exceed 0.5 (no accelerometer has scales that
     * small): is_within(0.5, |d|) is 0.5 < |d|, false for NaN */
    const float d = mag_fit_adj3((const float(*)[3])s, m);
    if (!is_within(0.5f, absf(d))) {
        return false;
    }
    mag_fit_scale(&m[0][0], 9u, 1.0f / d);
    return true;
}

/* Face of a still specific-force vector: 0..5, or -1 if no axis is within 10 degrees of
 * gravity; *off_deg = angle to the nearest axis. */
static int8_t face_of(const float f[3], float *off_deg)
{
    uint8_t k = 0u;
    for (uint8_t i = 1u; i < 3u; i++) {
        if (absf(f[i]) > absf(f[k])) {
            k = i;
        }
    }
    /* angle between the force and axis k: atan2(|f across k|, |f along k|) */
    const float across = (float)sqrtf(mag_fit_dot(f, f, 3u, 1u, 1u) - f[k] * f[k]);
    *off_deg = (float)atan2f(across, absf(f[k])) * 57.29578f;
    if (*off_deg > CALP_FACE_MAX_DEG) {
        return -1;
    }
    /* f is the reaction to gravity: pointing up. Axis k down means f_k < 0: face "k+". */
    return (int8_t)(2u * k + ((f[k] < 0.0f) ? 0u : 1u));
}

static NOINLINE calp_event_t accel_done(calp_t *p, const calib_t *cal, calib_t *out)
{
    *out = *cal;  /* solved in place: on a failure *out is not used */
    float *offset = out->accel_offset_mps2;
    if (!calp_accel_solve(p->u.accel.mean, offset, out->accel_m)) {
        say_P(PSTR("Faces not flat?"));
        return fail(p, PSTR("fit"));
    }
    out->flags |= CALIB_HAS_ACCEL;
    float v[6];
    event(CALP_ACCEL, PSTR("done offset="));
    vec(offset, 3u, 4u);
    for (uint8_t i = 0u; i < 3u; i++) {
        v[i] = 1.0f / out->accel_m[i][i];  /* the paper's scale factor of each axis */
    }
    term_puts_P(PSTR(" scale="));
    vec(v, 3u, 4u);
    v[0] = out->accel_m[0][1];
    v[1] = out->accel_m[0][2];
    v[2] = out->accel_m[1][2];
    term_puts_P(PSTR(" cross="));
    vec(v, 3u, 4u);
    for (uint8_t f = 0u; f < 6u; f++) {
        float c[3];
        calib_apply(offset, out->accel_m, p->u.accel.mean[f], c);
        v[f] = ((float)sqrtf(mag_fit_dot(c, c, 3u, 1u, 1u)) - IMU_G_MPS2) *
               (1000.0f / IMU_G_MPS2);
    }
    term_puts_P(PSTR(" residual_mg="));
    vec(v, 6u, 2u);
    term_eol();
    return finish(p);
}

static calp_event_t accel_block(calp_t *p, bool still, uint32_t now_ms, const calib_t *cal,
                                calib_t *out)
{
    if (!still) {
        sums_reset(p);
    } else if (!p->prompted && p->still_blocks * CALP_BLOCK_MS >= CALP_FACE_STILL_MS) {
        float f[3];
        float off_deg;
        for (uint8_t i = 0u; i < 3u; i++) {
            f[i] = p->acc_sum[i] / (float)p->sum_n;
        }
        const int8_t face = face_of(f, &off_deg);
        p->prompted = true;  /* one capture or prompt per still episode */
        if (face < 0) {
            term_puts_P(PSTR("# Not on a face: "));
            term_fixed(off_deg, 0u);
            term_puts_P(PSTR(" deg off"));
            term_eol();
        } else if ((p->u.accel.done & (1u << face)) != 0u) {
            term_puts_P(PSTR("# Face "));
            term_puts_P(calp_face_name_P((uint8_t)face));
            term_puts_P(PSTR(" done. Left:"));
            remaining_faces(p->u.accel.done);
            term_eol();
        } else {
            memcpy(p->u.accel.mean[face], f, sizeof f);
            p->u.accel.done |= (uint8_t)(1u << face);
            p->progress = p->u.accel.done;
            event(CALP_ACCEL, PSTR("face "));
            term_puts_P(calp_face_name_P((uint8_t)face));
            term_eol();
            if (p->u.accel.done == 0x3Fu) {
                return accel_done(p, cal, out);
            }
            term_puts_P(PSTR("# Face "));
            term_puts_P(calp_face_name_P((uint8_t)face));
            term_puts_P(PSTR(" ("));
            term_u32(popcount6(p->u.accel.done));
            term_puts_P(PSTR(" of 6). Left:"));
            remaining_faces(p->u.accel.done);
            term_eol();
        }
    }
    if (now_ms - p->start_ms >= CALP_ACCEL_TIMEOUT_MS) {
        return fail(p, PSTR("timeout"));
    }
    return CALP_RUNNING;
}

/* ------------------------------------------------------------------ magnetometer */

NOINLINE void calp_feed_mag(calp_t *p, const int16_t counts[3])
{
    if (p->sensor != CALP_MAG || p->u.mag.solving) {
        return;
    }
    PROFILE_MARK(PROFILE_MAG_ADD);
    (void)mag_fit_add(&p->u.mag.fit, counts);
    PROFILE_MARK(PROFILE_MAG_ADD | PROFILE_END);
    const uint8_t cov = mag_fit_coverage_pct(&p->u.mag.fit);
    const uint8_t tens = (uint8_t)(cov / 10u);
    if (tens > p->u.mag.reported) {
        p->u.mag.reported = tens;
        p->progress = tens;
        event(CALP_MAG, PSTR("progress "));
        term_u32((uint32_t)tens * 10u);
        term_eol();
    }
}

/* Units per count and the AK8963-to-body axes: body = (y, -x, z) (HARDWARE.md 3.4). */
static void mag_frame(const uint8_t asa[3], float t[3][3])
{
    float d[3];
    for (uint8_t i = 0u; i < 3u; i++) {
        d[i] = ((float)asa[i] + 128.0f) * (4912.0f / 32760.0f / 256.0f);
    }
    memset(t, 0, 9u * sizeof(float));
    t[0][1] = d[1];
    t[1][0] = -d[0];
    t[2][2] = d[2];
}

static NOINLINE calp_event_t mag_result(calp_t *p, mag_fit_status_t st, const calib_t *cal,
                                        calib_t *out)
{
    /* the solve ran in the body frame and uT (mag_poll's cfg.frame): on OK the figures are the
     * result */
    const mag_fit_result_t *body = mag_fit_solve_figures(&p->u.mag.sv);
    const mag_fit_result_t *fig = body;
    if (st != MAG_FIT_OK) {
        term_puts_P(PSTR("# Fit refused: "));
        term_puts_P(st == MAG_FIT_ERR_COVERAGE ? PSTR("one-sided") :
                    st == MAG_FIT_ERR_RESIDUAL ? PSTR("residual") :
                    st == MAG_FIT_ERR_FIELD ? PSTR("field") :
                    PSTR("no ellipsoid"));
        term_puts_P(PSTR(", residual % "));
        term_fixed(fig->residual_pct, 2u);
        term_eol();
        return fail(p, st == MAG_FIT_ERR_COVERAGE ? PSTR("coverage") : PSTR("fit"));
    }
    *out = *cal;
    /* centre, w, field lie in the same order in both (checked below at compile time) */
    memcpy(out->mag_offset_ut, body->centre, MAG_FLOATS * sizeof(float));
    out->flags |= CALIB_HAS_MAG;
    event(CALP_MAG, PSTR("done offset="));
    vec(body->centre, 3u, 2u);
    term_puts_P(PSTR(" field="));
    term_fixed(body->field, 2u);
    term_puts_P(PSTR(" residual="));
    term_fixed(body->residual_pct, 2u);
    term_puts_P(PSTR(" coverage="));
    term_u32(body->coverage_pct);
    term_puts_P(PSTR(" samples="));
    term_u32(body->n);
    term_eol();
    return finish(p);
}

/* Out of line: its locals (a config and the 3 x 3 frame) would else enlarge calp_feed's frame
 * past the reach of the short loads. */
static NOINLINE calp_event_t mag_poll(calp_t *p, uint32_t now_ms, const calib_t *cal,
                                      calib_t *out)
{
    if (p->u.mag.solving) {
        PROFILE_MARK(PROFILE_MAG_SOLVE);
        const mag_fit_status_t st = mag_fit_solve_step(&p->u.mag.sv);
        PROFILE_MARK(PROFILE_MAG_SOLVE | PROFILE_END);
        return (st == MAG_FIT_BUSY) ? CALP_RUNNING : mag_result(p, st, cal, out);
    }
    const uint8_t cov = mag_fit_coverage_pct(&p->u.mag.fit);
    mag_fit_config_t cfg;
    mag_fit_config_default(&cfg);
    if (cov >= CALP_MAG_COVERAGE_PCT && mag_fit_count(&p->u.mag.fit) >= cfg.min_samples) {
        /* the solve gives the result in the body frame and uT directly, so the field gate
         * (15..100 uT) applies as it is: field_scale stays 1 */
        float t[3][3];
        mag_frame(p->asa, t);
        cfg.frame = (const float(*)[3])t;
        p->u.mag.solving = true;
        mag_fit_solve_begin(&p->u.mag.sv, &p->u.mag.fit, &cfg);
        return CALP_RUNNING;
    }
    if (now_ms - p->start_ms >= CALP_MAG_TIMEOUT_MS) {
        if (mag_fit_count(&p->u.mag.fit) == 0u) {
            say_P(PSTR("No mag data"));
            return fail(p, PSTR("timeout"));
        }
        term_puts_P(PSTR("# Only "));
        term_u32(cov);
        term_puts_P(PSTR(" % covered"));
        term_eol();
        return fail(p, PSTR("coverage"));
    }
    return CALP_RUNNING;
}

/* ------------------------------------------------------------------ feeding */

/* sum[0..2] += v, sum[3..5] += v^2 (g_sum/g_sq and a_sum/a_sq are adjacent). A pointer walk:
 * avr-gcc 5.4 with -flto miscompiled the indexed form of such loops (r31 taken as a scratch
 * while Z still held a live address). */
static NOINLINE void vec_add(float *sum, const float *v)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        *sum++ += *v++;
    }
}

static NOINLINE void block_add(float *sum, const float *v)
{
    for (uint8_t i = 0u; i < 3u; i++) {
        const float x = *v++;
        sum[3] += x * x;
        *sum++ += x;
    }
}

KEEP_PTR calp_event_t calp_feed(calp_t *p, const float acc[3], const float gyr[3],
                                uint32_t now_ms, const calib_t *cal, calib_t *out)
{
    if (p->sensor == CALP_IDLE) {
        if (p->next != CALP_IDLE) {
            begin(p, p->next, now_ms);
            p->next = CALP_IDLE;
        }
        return CALP_RUNNING;
    }
    if (p->sensor == CALP_MAG) {
        return mag_poll(p, now_ms, cal, out);
    }
    calp_block_t *b = &p->blk;
    block_add(b->g_sum, gyr);
    block_add(b->a_sum, acc);
    b->n++;
    if (now_ms - b->start_ms < CALP_BLOCK_MS || b->n < 10u) {
        return CALP_RUNNING;
    }
    const bool still = block_is_still(b);
    if (still) {
        vec_add(p->acc_sum, b->a_sum);
        vec_add(p->gyr_sum, b->g_sum);
        p->sum_n += b->n;
        p->still_blocks++;
    }
    block_reset(b, now_ms);
    return (p->sensor == CALP_GYRO) ? gyro_block(p, still, now_ms, cal, out)
                                    : accel_block(p, still, now_ms, cal, out);
}
