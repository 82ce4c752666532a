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

/* A block ended: is it still? (std of each axis and drift of the mean below the thresholds) */
static bool block_is_still(calp_block_t *b)
{
    bool still = true;
    const float inv_n = 1.0f / (float)b->n;
    for (uint8_t i = 0u; i < 3u; i++) {
        const float gm = b->g_sum[i] * inv_n;
        const float am = b->a_sum[i] * inv_n;
        const float gv = b->g_sq[i] * inv_n - gm * gm;
        const float av = b->a_sq[i] * inv_n - am * am;
        if (gv > CALP_STILL_GYRO_DPS * CALP_STILL_GYRO_DPS ||
            av > CALP_STILL_ACC_MPS2 * CALP_STILL_ACC_MPS2) {
            still = false;
        }
        if (b->have_prev && (absf(gm - b->g_prev[i]) > CALP_DRIFT_GYRO_DPS ||
                             absf(am - b->a_prev[i]) > CALP_DRIFT_ACC_MPS2)) {
            still = false;
        }
        b->g_prev[i] = gm;
        b->a_prev[i] = am;
    }
    b->have_prev = true;
    return still;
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

/* 3x3 inverse: the adjugate by cyclic cofactors, over the determinant; false when the
 * determinant is below 0.5 (no accelerometer has scales that small). */
static bool inv3(float s[3][3], float m[3][3])
{
    for (uint8_t i = 0u; i < 3u; i++) {
        for (uint8_t j = 0u; j < 3u; j++) {
            const uint8_t r0 = (uint8_t)((j + 1u) % 3u);
            const uint8_t r1 = (uint8_t)((j + 2u) % 3u);
            const uint8_t c0 = (uint8_t)((i + 1u) % 3u);
            const uint8_t c1 = (uint8_t)((i + 2u) % 3u);
            m[i][j] = s[r0][c0] * s[r1][c1] - s[r0][c1] * s[r1][c0];
        }
    }
    const float d = s[0][0] * m[0][0] + s[0][1] * m[1][0] + s[0][2] * m[2][0];
    if (!(absf(d) > 0.5f)) {
        return false;
    }
    const float inv = 1.0f / d;
    for (uint8_t i = 0u; i < 9u; i++) {
        (&m[0][0])[i] *= inv;
    }
    return true;
}

bool calp_accel_solve(const float mean[6][3], float offset[3], float m[3][3])
{
    /* Face j+ (body axis j down) sees f = -g e_j, face j- sees +g e_j. With raw = S f + b:
     * column j of S = (raw_j- - raw_j+) / 2g, and b = (raw_j+ + raw_j-) / 2 from every pair
     * (averaged). Eqs. 15-16 of the paper are the diagonal of this; the off-diagonal terms are
     * the cross-axis (misalignment) terms. */
    float s[3][3];
    for (uint8_t i = 0u; i < 3u; i++) {
        offset[i] = 0.0f;
    }
    for (uint8_t j = 0u; j < 3u; j++) {
        const float *plus = mean[2u * j];
        const float *minus = mean[2u * j + 1u];
        for (uint8_t i = 0u; i < 3u; i++) {
            s[i][j] = (minus[i] - plus[i]) * (0.5f / IMU_G_MPS2);
            offset[i] += (plus[i] + minus[i]) * (0.5f / 3.0f);
        }
    }
    for (uint8_t i = 0u; i < 3u; i++) {
        if (!(absf(offset[i]) < 3.0f)) {
            return false;  /* 300 mg: no real accelerometer, or the faces were not still */
        }
        for (uint8_t j = 0u; j < 3u; j++) {
            const float lim = (i == j) ? 0.2f : 0.1f;
            const float v = (i == j) ? s[i][j] - 1.0f : s[i][j];
            if (!(absf(v) < lim)) {
                return false;  /* scale off by 20 %, or faces not square to each other */
            }
        }
    }
    return inv3(s, m);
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
    const float across = (float)sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2] - f[k] * f[k]);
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
        v[f] = ((float)sqrtf(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) - IMU_G_MPS2) *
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

void calp_feed_mag(calp_t *p, const int16_t counts[3])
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

static calp_event_t mag_poll(calp_t *p, uint32_t now_ms, const calib_t *cal, calib_t *out)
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

calp_event_t calp_feed(calp_t *p, const float acc[3], const float gyr[3], uint32_t now_ms,
                       const calib_t *cal, calib_t *out)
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
