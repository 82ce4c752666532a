/*
 * scenario_run.c - scenario executor and checks (format: sim/SCENARIOS.md).
 *
 * Output lines are read through a cursor: `expect` and `expect_line` look at the lines from
 * the cursor on and leave it AT the matching line (so the next expect may look at the same
 * line again, e.g. first wait for "@boot", then check its exact form); `send`, `sendraw`,
 * `power_cycle`, `reset` and `brownout` move it past every line received so far, so a reply
 * or a boot message is always a new one. `reject`, `check_cal` and `check_angles` only look
 * at lines that complete while they run; `check_truth` looks from the cursor on.
 */
#include "scenario_steps.h"

#include "fault_sched.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/sim_time.h>

#define MAX_LOOP_DEPTH 16
#define DIAG_LINES 20
#define KEEP_LINES 64

enum {
    EXEC_OK = 0,
    EXEC_FAIL,
    EXEC_QUIT,
    EXEC_ENDLESS_DONE   /* --max-time stopped an endless loop: the scenario passed */
};

static const char *const k_cal_labels[9] = { "ax", "ay", "az", "gx", "gy", "gz", "mx", "my",
                                             "mz" };
static const char *const k_sensor_names[3] = { "acc", "gyro", "mag" };
static const char *const k_sensor_units[3] = { "m/s^2", "dps", "uT" };

/* angle records: the `sensors` stream's single-sensor angles, else the `angles` stream's, in
 * the order ANG_ROLL, ANG_PITCH, ANG_HEADING, ANG_YAW (the sensors stream has no fused yaw) */
static const char *const k_sensors_labels[3] = { "acc_roll", "acc_pitch", "mag_heading" };
static const char *const k_angles_labels[SCN_NANG] = { "roll", "pitch", "heading", "yaw" };
static const char *const k_angle_names[SCN_NANG] = { "roll", "pitch", "heading", "yaw" };

/* above this |pitch| (true or measured) roll, yaw and heading are compared gimbal-free */
#define GIMBAL_PITCH_DEG 85.0

/* check_truth: the `cal show` replies (body frame) */
static const char *const k_truth_prefix[3] = { "= cal gyro ", "= cal accel ", "= cal mag " };
static const char *const k_truth_key[3] = { "bias=", "offset=", "offset=" };
static const char *const k_truth_names[3] = { "gyro bias", "accel offset", "mag offset" };
static const char *const k_truth_units[3] = { "dps", "m/s^2", "uT" };
static const char k_axes[3] = { 'x', 'y', 'z' };

typedef struct {
    scenario_t *s;
    board_t *b;
    const step_t *st;
    uint64_t cursor;         /* expect: first line to look at */
    uint64_t scan;           /* next line the running step has not looked at yet */
    uint64_t hit;            /* reject: the offending line */
    bool hit_found;
    /* check_cal */
    long cal_got;
    double cal_signed[9];    /* sum of signed errors per component */
    double cal_sum[3];
    long cal_terms[3];
    double cal_worst[3];
    int cal_worst_comp[3];
    double cal_worst_meas[3];
    double cal_worst_truth[3];
    uint64_t cal_worst_t[3];
    /* check_angles (index ANG_*) */
    long ang_got;
    long ang_gimbal;         /* records compared gimbal-free (near pitch +-90) */
    double ang_sum[SCN_NANG];    /* signed errors per angle */
    double ang_sq[SCN_NANG];
    double ang_worst[SCN_NANG];  /* |error| */
    double ang_worst_err[SCN_NANG];
    double ang_worst_meas[SCN_NANG];
    double ang_worst_truth[SCN_NANG];
    uint64_t ang_worst_t[SCN_NANG];
    const char *ang_worst_label[SCN_NANG];
    bool ang_worst_gimbal[SCN_NANG];
    bool ang_no_yaw;         /* yaw= asked, but a record without a yaw came */
    uint64_t ang_no_yaw_line;
    /* check_angles into= accumulators; yaw has its own count (only records asked for it) */
    double acc_sq[SCN_MAX_ACC][SCN_NANG];
    double acc_sum[SCN_MAX_ACC][SCN_NANG];  /* signed, for check_drift */
    long acc_n[SCN_MAX_ACC];
    long acc_n_yaw[SCN_MAX_ACC];
    /* check_truth */
    bool truth_found[3];
    double truth_meas[3][3];
    /* capture <name>: the lines it kept */
    struct {
        char **lines;
        size_t n;
        const step_t *st;    /* the capture step: its regex */
    } cap[SCN_MAX_CAP];
    /* loops */
    struct {
        size_t open;
        long left;           /* 0 = forever */
    } loop[MAX_LOOP_DEPTH];
    int depth;
    int fail_line;
    char fail[1024];
} exec_t;

static int exec_fail(exec_t *x, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static int exec_fail(exec_t *x, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(x->fail, sizeof(x->fail), fmt, ap);
    va_end(ap);
    x->fail_line = x->st != NULL ? x->st->line : 0;
    return EXEC_FAIL;
}

static bool in_endless_loop(const exec_t *x)
{
    for (int i = 0; i < x->depth; i++) {
        if (x->loop[i].left == 0) {
            return true;
        }
    }
    return false;
}

/* Run the board and turn the way it stopped into an executor result. */
static int exec_run(exec_t *x, uint64_t until_ns, board_cond_fn cond, board_run_t *how)
{
    board_run_t r = board_run(x->b, until_ns, cond, x);
    if (how != NULL) {
        *how = r;
    }
    switch (r) {
    case BOARD_RUN_TIME:
    case BOARD_RUN_COND:
        return EXEC_OK;
    case BOARD_RUN_CRASH:
        return exec_fail(x, "the CPU crashed (pc=0x%04x)", (unsigned)x->b->avr->pc);
    case BOARD_RUN_MAX_TIME:
        if (in_endless_loop(x)) {
            return EXEC_ENDLESS_DONE;
        }
        return exec_fail(x, "--max-time (%.1f s) reached", x->b->cfg.max_time_s);
    case BOARD_RUN_QUIT:
    default:
        return EXEC_QUIT;
    }
}

/* ------------------------------------------------------------------ line conditions */

static bool line_matches(const step_t *st, const char *text)
{
    if (st->has_re) {
        return regexec(&st->re, text, 0, NULL, 0) == 0;
    }
    return strstr(text, st->text) != NULL;
}

static bool cond_expect(void *ctx)
{
    exec_t *x = ctx;
    uint64_t end = uart_bridge_line_end(x->b->uart);
    for (; x->scan < end; x->scan++) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->scan);
        if (l != NULL && line_matches(x->st, l->text)) {
            x->cursor = x->scan;
            return true;
        }
    }
    return false;
}

static bool cond_reject(void *ctx)
{
    exec_t *x = ctx;
    uint64_t end = uart_bridge_line_end(x->b->uart);
    for (; x->scan < end; x->scan++) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->scan);
        if (l != NULL && line_matches(x->st, l->text)) {
            x->hit = x->scan;
            x->hit_found = true;
            return true;
        }
    }
    return false;
}

/* "ax:1.00,ay:-0.20,..." -> the values of those of @p labels the line holds (bit i of the
 * result: labels[i] found, its value in out[i]); 0 unless the line is a record (label:value pairs
 * separated by commas) */
static unsigned parse_fields(const char *text, const char *const *labels, int n, double *out)
{
    unsigned have = 0;
    const char *p = text;
    while (*p != '\0') {
        const char *colon = strchr(p, ':');
        if (colon == NULL) {
            break;
        }
        size_t klen = (size_t)(colon - p);
        char *end = NULL;
        double v = strtod(colon + 1, &end);
        if (end == colon + 1) {
            return 0;
        }
        for (int i = 0; i < n; i++) {
            if (klen == strlen(labels[i]) && strncmp(p, labels[i], klen) == 0) {
                out[i] = v;
                have |= 1u << i;
            }
        }
        p = end;
        if (*p == ',') {
            p++;
        } else if (*p != '\0') {
            return 0;
        }
    }
    return have;
}

/* the values of @p labels in their order; false unless the line is a record holding all */
static bool parse_record(const char *text, const char *const *labels, int n, double *out)
{
    const unsigned all = (1u << n) - 1u;
    return (parse_fields(text, labels, n, out) & all) == all;
}

static bool parse_cal_record(const char *text, double out[9])
{
    return parse_record(text, k_cal_labels, 9, out);
}

/* an angle error wrapped into (-180, 180] */
static double wrap180(double d)
{
    d = fmod(d, 360.0);
    if (d > 180.0) {
        d -= 360.0;
    } else if (d <= -180.0) {
        d += 360.0;
    }
    return d;
}

/*
 * Near pitch +-90 the Euler angles roll and yaw (or heading) are not separately defined: at
 * pitch +90 the attitude depends only on yaw - roll, at -90 only on yaw + roll, and near it a
 * small tilt error moves them by up to 1/cos(pitch) times as much. There the attitude the
 * record describes, q_m = q(roll, pitch, third) with third = its yaw or heading, is compared
 * with the truth q_t as a rotation: the error rotation E = q_t^-1 q_m (body frame), its rotation
 * vector e (deg). roll's error is e's component about the body x axis (the nose), the third
 * angle's the component of R(q_t) e about the NED vertical (down). An error in roll alone gives
 * exactly that roll error (and -sin(pitch) times it as yaw error: near the vertical a turn about
 * the nose is a turn about the vertical), an error in yaw alone exactly that yaw error; both stay
 * within |e|, and they are 0 for any split of roll and yaw that describes the right attitude.
 */
static void gimbal_free_errors(quat_t q_t, double roll_m, double pitch_m, double third_m,
                               double *roll_err, double *third_err)
{
    quat_t q_m = quat_from_euler_deg(roll_m, pitch_m, third_m);
    double e_body[3];
    double e_ned[3];
    quat_to_rotvec(quat_mul(quat_conj(q_t), q_m), e_body);
    for (int i = 0; i < 3; i++) {
        e_body[i] *= 180.0 / M_PI;
    }
    quat_rotate(q_t, e_body, e_ned);
    if (roll_err != NULL) {
        *roll_err = e_body[0];
    }
    *third_err = e_ned[2];
}

/*
 * One record: meas[] by ANG_* (ANG_YAW valid only if @p has_yaw). The truth: roll and pitch of
 * the orientation, its yaw from true north (0..360) for both heading and yaw (the firmware
 * corrects both by its declination). Errors record minus truth, wrapped into (-180, 180];
 * gimbal-free near pitch +-90 (above).
 */
static void angles_account(exec_t *x, const uart_line_t *l, const double meas[SCN_NANG],
                           bool has_yaw, const char *const *labels)
{
    phys_truth_t t;
    double truth[SCN_NANG];
    double err[SCN_NANG];
    physics_truth(x->b->phys, l->t_ns, &t);
    quat_to_euler_deg(t.q, &truth[ANG_ROLL], &truth[ANG_PITCH], &truth[ANG_HEADING]);
    truth[ANG_YAW] = truth[ANG_HEADING];
    const bool use_yaw = x->st->yaw;  /* has_yaw is sure then (cond_check_angles) */
    const int nang = use_yaw ? SCN_NANG : ANG_YAW;
    bool finite = true;
    for (int i = 0; i < SCN_NANG; i++) {
        if (i == ANG_YAW && !has_yaw) {
            err[i] = 0.0;
            continue;
        }
        finite = finite && isfinite(meas[i]);
        err[i] = isfinite(meas[i]) ? wrap180(meas[i] - truth[i]) : HUGE_VAL;
    }
    const bool gimbal = finite && (fabs(truth[ANG_PITCH]) > GIMBAL_PITCH_DEG
                                   || fabs(meas[ANG_PITCH]) > GIMBAL_PITCH_DEG);
    if (gimbal) {
        /* roll from the record's full attitude: with its yaw if it has one, else its heading
         * (the sensors stream: mag_heading is computed from acc_roll and acc_pitch) */
        if (has_yaw) {
            gimbal_free_errors(t.q, meas[ANG_ROLL], meas[ANG_PITCH], meas[ANG_YAW],
                               &err[ANG_ROLL], &err[ANG_YAW]);
            gimbal_free_errors(t.q, meas[ANG_ROLL], meas[ANG_PITCH], meas[ANG_HEADING], NULL,
                               &err[ANG_HEADING]);
        } else {
            gimbal_free_errors(t.q, meas[ANG_ROLL], meas[ANG_PITCH], meas[ANG_HEADING],
                               &err[ANG_ROLL], &err[ANG_HEADING]);
        }
        x->ang_gimbal++;
    }
    for (int i = 0; i < nang; i++) {
        const double e = err[i];
        x->ang_sum[i] += e;
        x->ang_sq[i] += e * e;
        if (x->st->acc >= 0) {
            x->acc_sq[x->st->acc][i] += e * e;
            x->acc_sum[x->st->acc][i] += e;
        }
        if (fabs(e) > x->ang_worst[i] || x->ang_got == 0) {
            x->ang_worst[i] = fabs(e);
            x->ang_worst_err[i] = e;
            x->ang_worst_meas[i] = meas[i];
            x->ang_worst_truth[i] = truth[i];
            x->ang_worst_t[i] = l->t_ns;
            x->ang_worst_label[i] = labels[i];
            x->ang_worst_gimbal[i] = gimbal;
        }
    }
    if (x->st->acc >= 0) {
        x->acc_n[x->st->acc]++;
        if (use_yaw) {
            x->acc_n_yaw[x->st->acc]++;
        }
    }
    x->ang_got++;
}

static bool cond_check_angles(void *ctx)
{
    exec_t *x = ctx;
    uint64_t end = uart_bridge_line_end(x->b->uart);
    for (; x->scan < end && x->ang_got < x->st->n; x->scan++) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->scan);
        double meas[SCN_NANG];
        unsigned have;
        if (l == NULL) {
            continue;
        }
        if (parse_record(l->text, k_sensors_labels, 3, meas)) {
            if (x->st->yaw) {
                x->ang_no_yaw = true;  /* a sensors record has no fused yaw to check */
                x->ang_no_yaw_line = x->scan;
                return true;
            }
            angles_account(x, l, meas, false, k_sensors_labels);
        } else if (((have = parse_fields(l->text, k_angles_labels, SCN_NANG, meas)) & 7u) == 7u) {
            const bool has_yaw = (have & (1u << ANG_YAW)) != 0;
            if (x->st->yaw && !has_yaw) {
                x->ang_no_yaw = true;
                x->ang_no_yaw_line = x->scan;
                return true;
            }
            angles_account(x, l, meas, has_yaw, k_angles_labels);
        }
    }
    return x->ang_got >= x->st->n;
}

/* "= cal gyro bias=0.120,-0.030,0.004 source=measured" -> the three numbers after the key */
static bool parse_truth_line(const char *text, int which, double out[3])
{
    size_t plen = strlen(k_truth_prefix[which]);
    if (strncmp(text, k_truth_prefix[which], plen) != 0) {
        return false;
    }
    const char *p = strstr(text + plen, k_truth_key[which]);
    if (p == NULL || (p != text + plen && p[-1] != ' ')) {
        return false;
    }
    p += strlen(k_truth_key[which]);
    for (int i = 0; i < 3; i++) {
        char *end = NULL;
        out[i] = strtod(p, &end);
        if (end == p || (i < 2 && *end != ',') || (i == 2 && *end != '\0' && *end != ' ')) {
            return false;
        }
        p = end + 1;
    }
    return true;
}

static bool cond_check_truth(void *ctx)
{
    exec_t *x = ctx;
    uint64_t end = uart_bridge_line_end(x->b->uart);
    for (; x->scan < end; x->scan++) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->scan);
        for (int k = 0; k < 3 && l != NULL; k++) {
            if (!x->truth_found[k] && parse_truth_line(l->text, k, x->truth_meas[k])) {
                x->truth_found[k] = true;
            }
        }
    }
    for (int k = 0; k < 3; k++) {
        if (x->st->tol[k] >= 0.0 && !x->truth_found[k]) {
            return false;
        }
    }
    return true;
}

static void cal_account(exec_t *x, const uart_line_t *l, const double meas[9])
{
    phys_truth_t t;
    physics_truth(x->b->phys, l->t_ns, &t);
    const double truth[9] = { t.accel_mps2[0], t.accel_mps2[1], t.accel_mps2[2],
                              t.gyro_dps[0], t.gyro_dps[1], t.gyro_dps[2],
                              t.mag_ut[0], t.mag_ut[1], t.mag_ut[2] };
    for (int i = 0; i < 9; i++) {
        int s = i / 3;
        double e = isfinite(meas[i]) ? fabs(meas[i] - truth[i]) : HUGE_VAL;
        x->cal_signed[i] += isfinite(meas[i]) ? meas[i] - truth[i] : HUGE_VAL;
        x->cal_sum[s] += e;
        x->cal_terms[s]++;
        if (e > x->cal_worst[s] || x->cal_terms[s] == 1) {
            x->cal_worst[s] = e;
            x->cal_worst_comp[s] = i;
            x->cal_worst_meas[s] = meas[i];
            x->cal_worst_truth[s] = truth[i];
            x->cal_worst_t[s] = l->t_ns;
        }
    }
    x->cal_got++;
}

static bool cond_check_cal(void *ctx)
{
    exec_t *x = ctx;
    uint64_t end = uart_bridge_line_end(x->b->uart);
    for (; x->scan < end && x->cal_got < x->st->n; x->scan++) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->scan);
        double meas[9];
        if (l != NULL && parse_cal_record(l->text, meas)) {
            cal_account(x, l, meas);
        }
    }
    return x->cal_got >= x->st->n;
}

/* ------------------------------------------------------------------ steps */

static int exec_check_cal(exec_t *x, const step_t *st, uint64_t t0)
{
    x->scan = uart_bridge_line_end(x->b->uart);
    x->cal_got = 0;
    memset(x->cal_sum, 0, sizeof(x->cal_sum));
    memset(x->cal_signed, 0, sizeof(x->cal_signed));
    memset(x->cal_terms, 0, sizeof(x->cal_terms));
    memset(x->cal_worst, 0, sizeof(x->cal_worst));
    int rc = exec_run(x, t0 + (uint64_t)(st->secs * 1e9), cond_check_cal, NULL);
    if (rc != EXEC_OK) {
        return rc;
    }
    if (x->cal_got < st->n) {
        return exec_fail(x, "check_cal: %ld of %ld cal records within %.3g s", x->cal_got,
                         st->n, st->secs);
    }
    char summary[256];
    snprintf(summary, sizeof(summary),
             "check_cal: %ld records, mean |error| acc %.4f m/s^2, gyro %.4f dps, mag %.4f uT",
             x->cal_got, x->cal_sum[0] / (double)x->cal_terms[0],
             x->cal_sum[1] / (double)x->cal_terms[1], x->cal_sum[2] / (double)x->cal_terms[2]);
    board_note(x->b, "%s", summary);
    char why[400] = "";
    size_t used = 0;
    for (int s = 0; s < 3; s++) {
        if (x->cal_worst[s] > st->tol[s]) {
            used += (size_t)snprintf(why + used, sizeof(why) - used,
                                     "%s%s error %.4f %s > %g (%s=%.4f, truth %.4f at %.6f s)",
                                     used != 0 ? "; " : "", k_sensor_names[s],
                                     x->cal_worst[s], k_sensor_units[s], st->tol[s],
                                     k_cal_labels[x->cal_worst_comp[s]], x->cal_worst_meas[s],
                                     x->cal_worst_truth[s], (double)x->cal_worst_t[s] / 1e9);
            if (used >= sizeof(why)) {
                break;
            }
        }
    }
    for (int i = 0; i < 9 && used < sizeof(why); i++) {
        const double tol = st->mean_tol[i / 3];
        const double m = x->cal_signed[i] / (double)x->cal_got;
        if (tol >= 0.0 && !(fabs(m) <= tol)) {
            used += (size_t)snprintf(why + used, sizeof(why) - used,
                                     "%smean %s error %.4f %s > %g", used != 0 ? "; " : "",
                                     k_cal_labels[i], m, k_sensor_units[i / 3], tol);
        }
    }
    if (used != 0) {
        return exec_fail(x, "check_cal: worst %s", why);
    }
    return EXEC_OK;
}

static int exec_check_angles(exec_t *x, const step_t *st, uint64_t t0)
{
    x->scan = uart_bridge_line_end(x->b->uart);
    x->ang_got = 0;
    x->ang_gimbal = 0;
    x->ang_no_yaw = false;
    memset(x->ang_sum, 0, sizeof(x->ang_sum));
    memset(x->ang_sq, 0, sizeof(x->ang_sq));
    memset(x->ang_worst, 0, sizeof(x->ang_worst));
    int rc = exec_run(x, t0 + (uint64_t)(st->secs * 1e9), cond_check_angles, NULL);
    if (rc != EXEC_OK) {
        return rc;
    }
    if (x->ang_no_yaw) {
        const uart_line_t *l = uart_bridge_line(x->b->uart, x->ang_no_yaw_line);
        return exec_fail(x, "check_angles: yaw= asked, but the record at %.6f s has no fused "
                         "yaw (only `angles` records roll,pitch,yaw,heading have one; this is "
                         "%s): %s", l != NULL ? (double)l->t_ns / 1e9 : 0.0,
                         l != NULL && strstr(l->text, "acc_roll") != NULL
                             ? "a `sensors` record: use `stream angles`" : "an angles record "
                             "without yaw", l != NULL ? l->text : "?");
    }
    if (x->ang_got < st->n) {
        return exec_fail(x, "check_angles: %ld of %ld angle records (angles or sensors stream) "
                         "within %.3g s", x->ang_got, st->n, st->secs);
    }
    const double n = (double)x->ang_got;
    char yaw_part[80] = "";
    char gimbal_part[96] = "";
    if (st->yaw) {
        snprintf(yaw_part, sizeof(yaw_part), "yaw %.3f/%.3f/%.2f, ", x->ang_sum[ANG_YAW] / n,
                 sqrt(x->ang_sq[ANG_YAW] / n), x->ang_worst[ANG_YAW]);
    }
    if (x->ang_gimbal != 0) {
        snprintf(gimbal_part, sizeof(gimbal_part), " (%ld near pitch +-90: roll, %sheading "
                 "gimbal-free)", x->ang_gimbal, st->yaw ? "yaw, " : "");
    }
    board_note(x->b, "check_angles: %ld records, error mean/rms/max roll %.3f/%.3f/%.2f, "
               "pitch %.3f/%.3f/%.2f, %sheading %.3f/%.3f/%.2f deg%s", x->ang_got,
               x->ang_sum[0] / n, sqrt(x->ang_sq[0] / n), x->ang_worst[0],
               x->ang_sum[1] / n, sqrt(x->ang_sq[1] / n), x->ang_worst[1], yaw_part,
               x->ang_sum[2] / n, sqrt(x->ang_sq[2] / n), x->ang_worst[2], gimbal_part);
    static const int order[SCN_NANG] = { ANG_ROLL, ANG_PITCH, ANG_YAW, ANG_HEADING };
    char why[800] = "";
    size_t used = 0;
    for (int k = 0; k < SCN_NANG && used < sizeof(why); k++) {
        const int i = order[k];
        if (i == ANG_YAW && !st->yaw) {
            continue;
        }
        if (st->tol[i] >= 0.0 && !(x->ang_worst[i] <= st->tol[i])) {
            used += (size_t)snprintf(why + used, sizeof(why) - used,
                                     "%s%s error %.3f deg > %g (%s=%.2f, truth %.3f at %.6f s%s)",
                                     used != 0 ? "; " : "", k_angle_names[i],
                                     x->ang_worst_err[i], st->tol[i], x->ang_worst_label[i],
                                     x->ang_worst_meas[i], x->ang_worst_truth[i],
                                     (double)x->ang_worst_t[i] / 1e9,
                                     x->ang_worst_gimbal[i] ? ", gimbal-free" : "");
        }
    }
    if (used != 0) {
        return exec_fail(x, "check_angles: worst %s", why);
    }
    return EXEC_OK;
}

static int exec_check_rms(exec_t *x, const step_t *st)
{
    const int a = st->acc;
    const char *name = x->s->acc_name[a];
    const long n = x->acc_n[a];
    if (n == 0) {
        return exec_fail(x, "check_rms %s: no records accumulated yet", name);
    }
    const long n_yaw = x->acc_n_yaw[a];
    double rms[SCN_NANG];
    for (int i = 0; i < SCN_NANG; i++) {
        const long ni = i == ANG_YAW ? n_yaw : n;
        rms[i] = ni > 0 ? sqrt(x->acc_sq[a][i] / (double)ni) : 0.0;
    }
    if (n_yaw == 0) {
        board_note(x->b, "rms %s: roll %.3f pitch %.3f heading %.3f deg over %ld records", name,
                   rms[0], rms[1], rms[2], n);
    } else {
        char yaw_n[48] = "";
        if (n_yaw != n) {
            snprintf(yaw_n, sizeof(yaw_n), " (yaw over %ld)", n_yaw);
        }
        board_note(x->b, "rms %s: roll %.3f pitch %.3f yaw %.3f heading %.3f deg over %ld "
                   "records%s", name, rms[ANG_ROLL], rms[ANG_PITCH], rms[ANG_YAW],
                   rms[ANG_HEADING], n, yaw_n);
    }
    if (st->report) {
        return EXEC_OK;
    }
    if (st->tol[ANG_YAW] >= 0.0 && n_yaw == 0) {
        return exec_fail(x, "check_rms %s: yaw= asked, but no yaw was accumulated into %s (only "
                         "check_angles ... yaw= on the `angles` stream measures it)", name, name);
    }
    char why[300] = "";
    size_t used = 0;
    for (int i = 0; i < SCN_NANG && used < sizeof(why); i++) {
        if (st->tol[i] >= 0.0 && !(rms[i] <= st->tol[i])) {
            used += (size_t)snprintf(why + used, sizeof(why) - used, "%s%s rms %.3f deg > %g",
                                     used != 0 ? "; " : "", k_angle_names[i], rms[i],
                                     st->tol[i]);
        }
    }
    if (used != 0) {
        return exec_fail(x, "check_rms %s: %s over %ld records", name, why, n);
    }
    return EXEC_OK;
}

/* the change of the mean error from one accumulated window to a later one: a drift */
static int exec_check_drift(exec_t *x, const step_t *st)
{
    const int a = st->acc_from;
    const int b = st->acc;
    const char *na = x->s->acc_name[a];
    const char *nb = x->s->acc_name[b];
    if (x->acc_n[a] == 0 || x->acc_n[b] == 0) {
        return exec_fail(x, "check_drift %s -> %s: nothing accumulated yet into %s", na, nb,
                         x->acc_n[a] == 0 ? na : nb);
    }
    const bool have_yaw = x->acc_n_yaw[a] > 0 && x->acc_n_yaw[b] > 0;
    if (st->tol[ANG_YAW] >= 0.0 && !have_yaw) {
        return exec_fail(x, "check_drift %s -> %s: yaw= asked, but no yaw was accumulated into "
                         "%s (only check_angles ... yaw= on the `angles` stream measures it)", na,
                         nb, x->acc_n_yaw[a] == 0 ? na : nb);
    }
    double d[SCN_NANG];
    for (int i = 0; i < SCN_NANG; i++) {
        const long n_a = i == ANG_YAW ? x->acc_n_yaw[a] : x->acc_n[a];
        const long n_b = i == ANG_YAW ? x->acc_n_yaw[b] : x->acc_n[b];
        d[i] = n_a > 0 && n_b > 0
               ? wrap180(x->acc_sum[b][i] / (double)n_b - x->acc_sum[a][i] / (double)n_a) : 0.0;
    }
    char yaw_part[32] = "";
    if (have_yaw) {
        snprintf(yaw_part, sizeof(yaw_part), " yaw %+.3f", d[ANG_YAW]);
    }
    board_note(x->b, "drift %s -> %s: roll %+.3f pitch %+.3f%s heading %+.3f deg (mean error "
               "over %ld records minus that over %ld)", na, nb, d[ANG_ROLL], d[ANG_PITCH],
               yaw_part, d[ANG_HEADING], x->acc_n[b], x->acc_n[a]);
    if (st->report) {
        return EXEC_OK;
    }
    static const int order[SCN_NANG] = { ANG_ROLL, ANG_PITCH, ANG_YAW, ANG_HEADING };
    char why[300] = "";
    size_t used = 0;
    for (int k = 0; k < SCN_NANG && used < sizeof(why); k++) {
        const int i = order[k];
        if (st->tol[i] >= 0.0 && !(fabs(d[i]) <= st->tol[i])) {
            used += (size_t)snprintf(why + used, sizeof(why) - used, "%s%s drift %+.3f deg > %g",
                                     used != 0 ? "; " : "", k_angle_names[i], d[i], st->tol[i]);
        }
    }
    if (used != 0) {
        return exec_fail(x, "check_drift %s -> %s: %s", na, nb, why);
    }
    return EXEC_OK;
}

/* the model's true errors in the body frame, as the firmware's calibration should find them */
static void truth_errors(const mpu_model_config_t *c, int which, double out[3])
{
    double chip[3];
    for (int i = 0; i < 3; i++) {
        chip[i] = which == TRUTH_GYRO ? (double)c->gyro_bias_dps[i]
                  : which == TRUTH_ACCEL ? (double)c->accel_bias_mps2[i]
                                         : (double)c->mag_hard_ut[i];
    }
    if (which == TRUTH_MAG) {
        physics_chip_mag_to_body(chip, out);
    } else {
        physics_chip_imu_to_body(chip, out);
    }
    for (int i = 0; i < 3; i++) {
        out[i] += 0.0;  /* -0 -> 0 */
    }
}

static int exec_check_truth(exec_t *x, const step_t *st, uint64_t t0)
{
    board_t *b = x->b;
    if (b->mpu == NULL) {
        return exec_fail(x, "check_truth: no IMU fitted on this board");
    }
    if (st->tol[TRUTH_MAG] >= 0.0 && !b->mpu_cfg.has_mag) {
        return exec_fail(x, "check_truth: mag_offset asked, but this IMU has no magnetometer");
    }
    x->scan = x->cursor;
    memset(x->truth_found, 0, sizeof(x->truth_found));
    int rc = exec_run(x, t0 + (uint64_t)(st->secs * 1e9), cond_check_truth, NULL);
    if (rc != EXEC_OK) {
        return rc;
    }
    char why[900] = "";
    size_t used = 0;
    for (int k = 0; k < 3 && used < sizeof(why); k++) {
        if (st->tol[k] < 0.0) {
            continue;
        }
        if (!x->truth_found[k]) {
            used += (size_t)snprintf(why + used, sizeof(why) - used,
                                     "%sno '%s%s<x>,<y>,<z>' line within %.3g s",
                                     used != 0 ? "; " : "", k_truth_prefix[k], k_truth_key[k],
                                     st->secs);
            continue;
        }
        double truth[3];
        double err[3];
        truth_errors(&b->mpu_cfg, k, truth);
        for (int i = 0; i < 3; i++) {
            err[i] = x->truth_meas[k][i] - truth[i];
        }
        board_note(b, "check_truth %s: measured %.4f,%.4f,%.4f truth %.4f,%.4f,%.4f "
                   "error %.4f,%.4f,%.4f %s (tol %g)", k_truth_names[k], x->truth_meas[k][0],
                   x->truth_meas[k][1], x->truth_meas[k][2], truth[0], truth[1], truth[2],
                   err[0], err[1], err[2], k_truth_units[k], st->tol[k]);
        char axes[8] = "";
        size_t na = 0;
        for (int i = 0; i < 3; i++) {
            if (!(fabs(err[i]) <= st->tol[k])) {
                axes[na++] = k_axes[i];
                axes[na] = '\0';
            }
        }
        if (na != 0) {
            used += (size_t)snprintf(why + used, sizeof(why) - used,
                                     "%s%s error %.4f,%.4f,%.4f %s exceeds %g in %s (measured "
                                     "%.4f,%.4f,%.4f, truth %.4f,%.4f,%.4f)",
                                     used != 0 ? "; " : "", k_truth_names[k], err[0], err[1],
                                     err[2], k_truth_units[k], st->tol[k], axes,
                                     x->truth_meas[k][0], x->truth_meas[k][1],
                                     x->truth_meas[k][2], truth[0], truth[1], truth[2]);
        }
    }
    if (used != 0) {
        return exec_fail(x, "check_truth: %s", why);
    }
    return EXEC_OK;
}

static int exec_fault(exec_t *x, const step_t *st)
{
    board_t *b = x->b;
    switch (st->fault) {
    case FAULT_PORT_ABSENT:
        /* a real unplug: the device loses power, and comes back in its power-on state */
        board_plug(b, bus_hub_port_find(b->hub, st->port), !st->on);
        return EXEC_OK;
    case FAULT_ADDR_ABSENT:
        bus_hub_set_addr_absent(b->hub, st->addr, st->on);
        board_log(b, "fault: address 0x%02x %s", st->addr, st->on ? "absent" : "present");
        return EXEC_OK;
    case FAULT_NACK:
        bus_hub_nack_nth(b->hub, st->addr, (uint32_t)st->n);
        board_log(b, "fault: NACK byte %ld to 0x%02x", st->n, st->addr);
        return EXEC_OK;
    case FAULT_NACK_STORM:
        bus_hub_nack_storm(b->hub, st->addr, (uint64_t)(st->secs * 1e9), st->v[0]);
        board_log(b, "fault: NACK storm at 0x%02x for %.3f s, p=%.3f", st->addr, st->secs,
                  st->v[0]);
        return EXEC_OK;
    case FAULT_GLITCH:
        bus_hub_glitch(b->hub, st->addr, (uint32_t)st->n, st->clocks);
        board_log(b, "fault: glitch at byte %ld of the next transfer at 0x%02x%s", st->n,
                  st->addr, st->clocks != 0 ? ", SDA held" : "");
        return EXEC_OK;
    case FAULT_SDA_LOW: {
        int k = bus_hub_sda_hold(b->hub, (uint64_t)(st->secs * 1e9), (int)st->n);
        if (k == 0) {
            board_log(b, "fault: SDA stuck low for %.3f s", st->secs);
        } else {
            board_log(b, "fault: SDA low for up to %.3f s or %d SCL clocks", st->secs, k);
        }
        return EXEC_OK;
    }
    case FAULT_IMU_STUCK:
    case FAULT_MAG_FROZEN:
    case FAULT_IMU_NACK_AFTER:
        if (b->mpu == NULL) {
            return exec_fail(x, "fault: no IMU fitted on this board");
        }
        if (st->fault == FAULT_IMU_STUCK) {
            mpu_model_set_stuck(b->mpu, st->on);
        } else if (st->fault == FAULT_MAG_FROZEN) {
            mpu_model_set_mag_frozen(b->mpu, st->on);
        } else {
            mpu_model_nack_after(b->mpu, (int32_t)st->n);
        }
        return EXEC_OK;
    default:
        return exec_fail(x, "fault: not implemented");
    }
}

/* ------------------------------------------------------------------ fault_schedule */

/* Put event @p e on the board (start) or take it off (end), noting what happened. */
static void sched_apply(board_t *b, fs_event_t *e, bool start)
{
    const uint64_t now = board_now_ns(b);
    bool by_clocks = false;
    switch (e->kind) {
    case FS_IMU_ABSENT:
    case FS_OLED_ABSENT:
        board_plug(b, e->kind == FS_IMU_ABSENT ? b->port_imu : b->port_oled, !start);
        if (!start) {
            e->t_end_ns = now;
        }
        break;
    case FS_SDA_STUCK:
    case FS_SDA_CLOCKS:
        if (start) {
            (void)bus_hub_sda_hold(b->hub, (uint64_t)(e->dur_s * 1e9),
                                   e->kind == FS_SDA_CLOCKS ? e->clocks : 0);
        } else {
            const uint64_t t = bus_hub_sda_released_ns(b->hub, &by_clocks);
            e->t_end_ns = t >= e->t_start_ns && t <= now ? t : now;
            e->released_by_clocks = by_clocks;
        }
        break;
    case FS_STORM:
        bus_hub_nack_storm(b->hub, e->addr, start ? (uint64_t)(e->dur_s * 1e9) : 0u, e->p);
        if (!start) {
            e->t_end_ns = now;
        }
        break;
    case FS_GLITCH:
    default:
        if (start) {
            bus_hub_glitch(b->hub, e->addr, e->byte, e->clocks);
            break;
        }
        e->t_fired_ns = bus_hub_glitch_fired_ns(b->hub);
        e->fired = e->t_fired_ns != UINT64_MAX;
        e->t_end_ns = e->fired ? e->t_fired_ns : now;
        if (!e->fired) {
            bus_hub_glitch(b->hub, e->addr, 0u, 0);
        } else if (e->clocks != 0) {
            const uint64_t t = bus_hub_sda_released_ns(b->hub, &by_clocks);
            e->t_end_ns = t >= e->t_fired_ns && t <= now ? t : now;
            e->released_by_clocks = by_clocks && t >= e->t_fired_ns;
        }
        break;
    }
    if (start) {
        e->t_start_ns = now;
    }
}

static uint64_t secs_to_ns(double s)
{
    return (uint64_t)(s * 1e9 + 0.5);
}

static int exec_fault_schedule(exec_t *x, const step_t *st, uint64_t t0)
{
    board_t *b = x->b;
    fs_plan_t plan;
    char why[900];
    const uint32_t seed = st->has_seed ? (uint32_t)st->n : b->cfg.seed;
    if (fs_plan_draw(&plan, st->secs, seed, b->mpu != NULL, b->ssd_live, why,
                     sizeof(why)) != 0) {
        return exec_fail(x, "%s", why);
    }
    board_note(b, "fault_schedule: seed %u, %d events in %.1f s", (unsigned)seed, plan.n,
               st->secs);
    for (int i = 0; i < plan.n; i++) {
        char d[96];
        fs_event_describe(&plan.ev[i], d, sizeof(d));
        board_note(b, "fault_schedule: %d/%d at +%.3f s: %s", i + 1, plan.n, plan.ev[i].at_s, d);
    }
    const uint64_t line0 = uart_bridge_line_end(b->uart);
    const uint32_t resets0 = b->mcu_resets;
    const uint32_t cycles0 = b->power_cycles;
    bool oled_hit = false;
    for (int i = 0; i < plan.n; i++) {
        fs_event_t *e = &plan.ev[i];
        int rc = exec_run(x, t0 + secs_to_ns(e->at_s), NULL, NULL);
        if (rc != EXEC_OK) {
            return rc;
        }
        sched_apply(b, e, true);
        rc = exec_run(x, e->t_start_ns + secs_to_ns(e->dur_s), NULL, NULL);
        while (rc == EXEC_OK && bus_hub_sda_is_held(b->hub)) {
            /* a glitch's hold that began late: until its own time-out at most */
            const uint64_t t = bus_hub_next_event_ns(b->hub);
            if (t <= board_now_ns(b)) {
                bus_hub_poll(b->hub);
            } else {
                rc = exec_run(x, t, NULL, NULL);
            }
        }
        if (rc != EXEC_OK) {
            return rc;
        }
        sched_apply(b, e, false);
        oled_hit = oled_hit || e->kind == FS_OLED_ABSENT
                   || ((e->kind == FS_STORM || e->kind == FS_GLITCH) && e->addr == FS_ADDR_OLED);
    }
    int rc = exec_run(x, t0 + secs_to_ns(st->secs), NULL, NULL);
    if (rc != EXEC_OK) {
        return rc;
    }
    const uint64_t t_end = board_now_ns(b);

    /* the lines of the schedule's time: @fault, @boot; and how the records flowed */
    const uint64_t line_end = uart_bridge_line_end(b->uart);
    fs_line_t *lines = calloc((size_t)(line_end - line0) + 1u, sizeof(*lines));
    if (lines == NULL) {
        return exec_fail(x, "out of memory");
    }
    size_t nl = 0;
    long records = 0;
    uint64_t last_rec = t0;
    uint64_t gap_max = 0;
    for (uint64_t k = line0; k < line_end; k++) {
        const uart_line_t *l = uart_bridge_line(b->uart, k);
        if (l == NULL) {
            continue;
        }
        const int r = fs_line_parse(l->text, l->t_ns, &lines[nl]);
        if (r < 0) {
            free(lines);
            return exec_fail(x, "fault_schedule: a @fault line without a known device (i2c imu "
                             "mag oled) at %.3f s: %s", (double)l->t_ns / 1e9, l->text);
        }
        nl += (size_t)r;
        if (strchr("#!@=", l->text[0]) == NULL && strchr(l->text, ':') != NULL) {
            records++;
            if (l->t_ns - last_rec > gap_max) {
                gap_max = l->t_ns - last_rec;
            }
            last_rec = l->t_ns;
        }
    }
    if (t_end - last_rec > gap_max) {
        gap_max = t_end - last_rec;
    }
    const bool ok = fs_judge(&plan, lines, nl, t0, t_end, why, sizeof(why));
    free(lines);
    for (int i = 0; i < plan.n; i++) {
        char sum[400];
        fs_event_summary(&plan, i, sum, sizeof(sum));
        board_note(b, "fault_schedule: %s", sum);
    }
    board_note(b, "fault_schedule: %ld data records, longest gap between them %.1f ms", records,
               (double)gap_max / 1e6);
    if (!ok) {
        return exec_fail(x, "%s", why);
    }
    if (b->mcu_resets != resets0 || b->power_cycles != cycles0) {
        return exec_fail(x, "fault_schedule seed %u: the MCU was reset %u times (watchdog)",
                         (unsigned)seed, (unsigned)(b->mcu_resets - resets0));
    }
    if (oled_hit) {
        oled_view_t v;
        board_oled_view(b, &v);
        if (!v.on || oled_view_lit(&v) == 0) {
            return exec_fail(x, "fault_schedule seed %u: the display is %s after the schedule "
                             "(not set up again after its fault)", (unsigned)seed,
                             !v.on ? "off" : "blank");
        }
    }
    return EXEC_OK;
}

/* ------------------------------------------------------------------ capture, expect_same */

/* The lines from the cursor on that match @p re, during @p secs. */
static int collect_lines(exec_t *x, const step_t *st, const regex_t *re, uint64_t t0,
                         char ***out, size_t *nout)
{
    int rc = exec_run(x, t0 + secs_to_ns(st->secs), NULL, NULL);
    if (rc != EXEC_OK) {
        return rc;
    }
    uart_bridge_t *ub = x->b->uart;
    const uint64_t end = uart_bridge_line_end(ub);
    char **v = calloc((size_t)(end - x->cursor) + 1u, sizeof(*v));
    size_t n = 0;
    if (v == NULL) {
        return exec_fail(x, "out of memory");
    }
    for (uint64_t k = x->cursor; k < end; k++) {
        const uart_line_t *l = uart_bridge_line(ub, k);
        if (l != NULL && regexec(re, l->text, 0, NULL, 0) == 0) {
            v[n] = strdup(l->text);
            if (v[n++] == NULL) {
                return exec_fail(x, "out of memory");
            }
        }
    }
    *out = v;
    *nout = n;
    return EXEC_OK;
}

static void free_lines(char **v, size_t n)
{
    for (size_t i = 0; i < n && v != NULL; i++) {
        free(v[i]);
    }
    free(v);
}

static int exec_capture(exec_t *x, const step_t *st, uint64_t t0)
{
    char **v = NULL;
    size_t n = 0;
    int rc = collect_lines(x, st, &st->re, t0, &v, &n);
    if (rc != EXEC_OK) {
        return rc;
    }
    if (n == 0) {
        free_lines(v, n);
        return exec_fail(x, "capture %s: no line matches '%s' within %.3g s",
                         x->s->cap_name[st->cap], st->text, st->secs);
    }
    free_lines(x->cap[st->cap].lines, x->cap[st->cap].n);
    x->cap[st->cap].lines = v;
    x->cap[st->cap].n = n;
    x->cap[st->cap].st = st;
    board_note(x->b, "capture %s: %zu lines", x->s->cap_name[st->cap], n);
    return EXEC_OK;
}

static int exec_expect_same(exec_t *x, const step_t *st, uint64_t t0)
{
    const char *name = x->s->cap_name[st->cap];
    const step_t *cs = x->cap[st->cap].st;
    if (cs == NULL) {
        return exec_fail(x, "expect_same %s: nothing captured yet", name);
    }
    char **v = NULL;
    size_t n = 0;
    int rc = collect_lines(x, st, &cs->re, t0, &v, &n);
    if (rc != EXEC_OK) {
        return rc;
    }
    char **was = x->cap[st->cap].lines;
    const size_t nwas = x->cap[st->cap].n;
    for (size_t i = 0; i < n || i < nwas; i++) {
        if (i >= n || i >= nwas || strcmp(v[i], was[i]) != 0) {
            rc = exec_fail(x, "expect_same %s: line %zu of %zu is '%s', captured: '%s' "
                           "(%zu lines)", name, i + 1, n, i < n ? v[i] : "(none)",
                           i < nwas ? was[i] : "(none)", nwas);
            free_lines(v, n);
            return rc;
        }
    }
    free_lines(v, n);
    board_note(x->b, "expect_same %s: the same %zu lines", name, n);
    return EXEC_OK;
}

static int exec_check_reg(exec_t *x, const step_t *st)
{
    board_t *b = x->b;
    if (b->mpu == NULL) {
        return exec_fail(x, "check_reg: no IMU fitted on this board");
    }
    const bool mag = st->port[0] == 'm';
    const uint8_t v = mag ? mpu_model_ak_peek(b->mpu, st->addr) : mpu_model_peek(b->mpu,
                                                                                 st->addr);
    if ((v & st->mask) != (st->value & st->mask)) {
        return exec_fail(x, "check_reg %s 0x%02x: 0x%02x, expected 0x%02x (mask 0x%02x)",
                         st->port, st->addr, v, st->value, st->mask);
    }
    return EXEC_OK;
}

static int exec_check_oled(exec_t *x, const step_t *st)
{
    oled_view_t v;
    board_oled_view(x->b, &v);
    const unsigned lit = v.on ? (unsigned)oled_view_lit(&v) : 0u;
    if (st->on != (lit != 0u)) {
        return exec_fail(x, "check_oled %s: the display is %s with %u pixels lit",
                         st->on ? "lit" : "dark", v.on ? "on" : "off",
                         (unsigned)oled_view_lit(&v));
    }
    return EXEC_OK;
}

static int exec_send(exec_t *x, const step_t *st)
{
    uart_bridge_t *ub = x->b->uart;
    x->cursor = uart_bridge_line_end(ub);
    if (st->kind == STEP_SENDRAW) {
        if (st->on) {
            /* sendraw_wire: the bytes go back to back at the receiver's own rate, as a PC
             * sends a block (send_random's path with no random bytes: queued after it has
             * started, so none goes at simavr's own pace), once earlier input is taken */
            int rc = EXEC_OK;
            const uint64_t t0 = board_now_ns(x->b);
            while (rc == EXEC_OK && !uart_bridge_rx_idle(ub) &&
                   board_now_ns(x->b) - t0 < 2000000000u) {
                rc = exec_run(x, board_now_ns(x->b) + 1000000u, NULL, NULL);
            }
            uart_frame_t f;
            if (rc != EXEC_OK) {
                return rc;
            }
            if (!uart_bridge_rx_idle(ub) || uart_bridge_frame_format(ub, &f) != 0 ||
                uart_bridge_noise_start(ub, 0, 0, f.frame_cycles) != 0) {
                return exec_fail(x, "sendraw_wire: the receiver is off or busy");
            }
            uart_bridge_send(ub, st->bytes, st->nbytes);
            while (rc == EXEC_OK && uart_bridge_noise_active(ub)) {
                rc = exec_run(x, board_now_ns(x->b) + 100000u, NULL, NULL);
            }
            const uart_noise_stats_t *n = uart_bridge_noise_stats(ub);
            if (rc == EXEC_OK) {
                board_note(x->b, "sendraw_wire: %llu of %llu bytes lost (%llu overrun, %llu "
                         "receiver off)",
                         (unsigned long long)(n->lost_overrun + n->lost_rx_off),
                         (unsigned long long)n->queued, (unsigned long long)n->lost_overrun,
                         (unsigned long long)n->lost_rx_off);
            }
            return rc;
        }
        uart_bridge_send(ub, st->bytes, st->nbytes);
    } else {
        size_t n = strlen(st->text);
        char *line = malloc(n + 2);
        if (line == NULL) {
            return exec_fail(x, "out of memory");
        }
        memcpy(line, st->text, n);
        line[n] = '\r';
        line[n + 1] = '\n';
        uart_bridge_send(ub, line, n + 2);
        free(line);
    }
    return EXEC_OK;
}

/* Random bytes on the wire at the full rate of the receiver's own setting, for <seconds>. */
static int exec_send_random(exec_t *x, const step_t *st, uint64_t t0)
{
    board_t *b = x->b;
    uart_bridge_t *ub = b->uart;
    uart_frame_t f;
    /* what earlier steps sent is on the line first: the firmware takes it (simavr's pace),
     * then the noise starts */
    int rc = EXEC_OK;
    while (rc == EXEC_OK && !uart_bridge_rx_idle(ub) && board_now_ns(b) - t0 < 2000000000u) {
        rc = exec_run(x, board_now_ns(b) + 1000000u, NULL, NULL);
    }
    if (rc != EXEC_OK) {
        return rc;
    }
    if (!uart_bridge_rx_idle(ub)) {
        return exec_fail(x, "send_random: input sent before is not taken after 2 s");
    }
    if (uart_bridge_frame_format(ub, &f) != 0) {
        return exec_fail(x, "send_random: the firmware's receiver is off (RXEN0 = 0) or not "
                         "asynchronous: no baud rate to send at");
    }
    const uint64_t frames =
        (uint64_t)floor(st->secs * (double)b->avr->frequency / (double)f.frame_cycles);
    if (frames == 0) {
        return exec_fail(x, "send_random: %g s is shorter than one frame", st->secs);
    }
    x->cursor = uart_bridge_line_end(ub);
    if (uart_bridge_noise_start(ub, frames, (uint32_t)st->n, f.frame_cycles) != 0) {
        return exec_fail(x, "send_random: cannot start");
    }
    /* the last frame ends frames * frame_cycles from now (later if typed bytes go between) */
    rc = exec_run(x, board_now_ns(b) + avr_cycles_to_nsec(b->avr, frames * f.frame_cycles),
                  NULL, NULL);
    while (rc == EXEC_OK && uart_bridge_noise_active(ub)) {
        rc = exec_run(x, board_now_ns(b) + 1000000u, NULL, NULL);
    }
    if (rc != EXEC_OK) {
        return rc;
    }
    const uart_noise_stats_t *n = uart_bridge_noise_stats(ub);
    const double span_s = (double)(n->end_cycle - n->start_cycle) / (double)b->avr->frequency;
    char queued[48] = "";
    if (n->queued != 0) {
        snprintf(queued, sizeof(queued), " (and %llu queued bytes)",
                 (unsigned long long)n->queued);
    }
    board_note(b, "send_random: %llu bytes%s in %.3f s, seed %ld: %.0f baud, %u-bit frames, "
               "%.0f bytes/s; %llu lost by overrun, %llu with the receiver off; at most %u "
               "unread when a frame ended", (unsigned long long)n->random, queued, span_s,
               st->n, f.baud, f.bits, f.baud / (double)f.bits,
               (unsigned long long)n->lost_overrun, (unsigned long long)n->lost_rx_off,
               (unsigned)n->max_waiting);
    return EXEC_OK;
}

static int exec_step(exec_t *x, const step_t *st, size_t *next)
{
    board_t *b = x->b;
    uint64_t t0 = board_now_ns(b);
    x->st = st;
    switch (st->kind) {
    case STEP_BOARD:
        return EXEC_OK;  /* applied before the board was built */
    case STEP_FIELD:
        physics_set_field(b->phys, t0, st->v[0], st->v[1], st->v[2]);
        return EXEC_OK;
    case STEP_ORIENT:
        physics_orient(b->phys, t0, st->v[0], st->v[1], st->v[2]);
        return EXEC_OK;
    case STEP_HOLD:
        return exec_run(x, t0 + (uint64_t)(st->secs * 1e9), NULL, NULL);
    case STEP_ROTATE:
    case STEP_SPIN:
        if (st->kind == STEP_ROTATE) {
            physics_rotate_to(b->phys, t0, st->secs, st->v[0], st->v[1], st->v[2]);
        } else {
            physics_spin(b->phys, t0, st->secs, st->v);
        }
        if (st->nowait) {
            return EXEC_OK;
        }
        return exec_run(x, t0 + (uint64_t)(st->secs * 1e9), NULL, NULL);
    case STEP_TUMBLE:
        if (physics_tumble(b->phys, t0, st->secs, st->v[0], (uint32_t)st->n) != 0) {
            return exec_fail(x, "tumble: out of memory");
        }
        if (st->nowait) {
            return EXEC_OK;
        }
        return exec_run(x, t0 + (uint64_t)(st->secs * 1e9), NULL, NULL);
    case STEP_VIBRATE:
        physics_vibrate(b->phys, t0, st->v[0], st->v[1], st->axis, st->frame);
        return EXEC_OK;
    case STEP_ACCEL:
        physics_linear_accel(b->phys, t0, st->v, st->frame);
        return EXEC_OK;
    case STEP_SEND:
    case STEP_SENDRAW:
        return exec_send(x, st);
    case STEP_SEND_RANDOM:
        return exec_send_random(x, st, t0);
    case STEP_EXPECT:
    case STEP_EXPECT_LINE: {
        board_run_t how = BOARD_RUN_TIME;
        x->scan = x->cursor;
        int rc = exec_run(x, t0 + (uint64_t)(st->secs * 1e9), cond_expect, &how);
        if (rc != EXEC_OK) {
            return rc;
        }
        if (how != BOARD_RUN_COND) {
            return exec_fail(x, "%s: no line %s '%s' within %.3g s",
                             st->kind == STEP_EXPECT ? "expect" : "expect_line",
                             st->kind == STEP_EXPECT ? "contains" : "matches", st->text,
                             st->secs);
        }
        return EXEC_OK;
    }
    case STEP_REJECT: {
        x->scan = uart_bridge_line_end(b->uart);
        x->hit_found = false;
        int rc = exec_run(x, t0 + (uint64_t)(st->secs * 1e9), cond_reject, NULL);
        if (rc != EXEC_OK) {
            return rc;
        }
        if (x->hit_found) {
            const uart_line_t *l = uart_bridge_line(b->uart, x->hit);
            return exec_fail(x, "reject: '%s' appeared: %s", st->text,
                             l != NULL ? l->text : "?");
        }
        return EXEC_OK;
    }
    case STEP_CHECK_CAL:
        return exec_check_cal(x, st, t0);
    case STEP_CHECK_ANGLES:
        return exec_check_angles(x, st, t0);
    case STEP_CHECK_RMS:
        return exec_check_rms(x, st);
    case STEP_CHECK_DRIFT:
        return exec_check_drift(x, st);
    case STEP_CHECK_TRUTH:
        return exec_check_truth(x, st, t0);
    case STEP_FAULT:
        return exec_fault(x, st);
    case STEP_FAULT_SCHEDULE:
        return exec_fault_schedule(x, st, t0);
    case STEP_CAPTURE:
        return exec_capture(x, st, t0);
    case STEP_EXPECT_SAME:
        return exec_expect_same(x, st, t0);
    case STEP_CHECK_REG:
        return exec_check_reg(x, st);
    case STEP_CHECK_OLED:
        return exec_check_oled(x, st);
    case STEP_POWER_CYCLE:
        board_power_cycle(b, st->secs);
        x->cursor = uart_bridge_line_end(b->uart);
        return EXEC_OK;
    case STEP_RESET:
    case STEP_BROWNOUT:
        board_reset(b, st->kind == STEP_RESET ? BOARD_RESET_EXTERNAL : BOARD_RESET_BROWNOUT);
        x->cursor = uart_bridge_line_end(b->uart);
        return EXEC_OK;
    case STEP_PNG:
    case STEP_OLED_TEXT: {
        const char *path = st->text[0] != '\0' ? st->text : b->host.png_path;
        if (path == NULL) {
            return exec_fail(x, "png: no file given and no --png");
        }
        oled_view_t v;
        board_oled_view(b, &v);
        int rc = st->kind == STEP_PNG ? png_out_write(path, &v) : png_out_write_text(path, &v);
        if (rc != 0) {
            return exec_fail(x, "cannot write %s", path);
        }
        board_log(b, "OLED picture (%u lit pixels) written to %s", (unsigned)oled_view_lit(&v),
                  path);
        return EXEC_OK;
    }
    case STEP_NOTE:
        board_note(b, "note: %s", st->text);
        return EXEC_OK;
    case STEP_CUT_POWER:
        eeprom_store_arm_cut(&b->eeprom, (uint32_t)st->n);
        board_log(b, "power cut armed after %ld EEPROM byte writes", st->n);
        return EXEC_OK;
    case STEP_LOOP:
        if (x->depth == MAX_LOOP_DEPTH) {
            return exec_fail(x, "loops nested too deep");
        }
        x->loop[x->depth].open = (size_t)(st - x->s->steps);
        x->loop[x->depth].left = st->n;
        x->depth++;
        return EXEC_OK;
    case STEP_END:
        if (x->depth > 0) {
            long *left = &x->loop[x->depth - 1].left;
            if (*left == 0 || --(*left) > 0) {
                *next = x->loop[x->depth - 1].open + 1;
            } else {
                x->depth--;
            }
        }
        return EXEC_OK;
    default:
        return exec_fail(x, "step not implemented");
    }
}

static void print_diagnosis(const exec_t *x)
{
    uart_bridge_t *ub = x->b->uart;
    uint64_t end = uart_bridge_line_end(ub);
    uint64_t from = end > DIAG_LINES ? end - DIAG_LINES : 0;
    printf("  last output lines (simulated time %.6f s):\n",
           (double)board_now_ns(x->b) / 1e9);
    for (uint64_t i = from; i < end; i++) {
        const uart_line_t *l = uart_bridge_line(ub, i);
        if (l != NULL) {
            printf("  | [%10.6f] %s\n", (double)l->t_ns / 1e9, l->text);
        }
    }
    const char *partial = uart_bridge_partial(ub);
    if (partial[0] != '\0') {
        printf("  | (no newline yet) %s\n", partial);
    }
}

int scenario_run(scenario_t *s, board_t *b)
{
    exec_t x;
    memset(&x, 0, sizeof(x));
    x.s = s;
    x.b = b;
    size_t pc = 0;
    int rc = EXEC_OK;
    while (pc < s->count) {
        size_t next = pc + 1;
        rc = exec_step(&x, &s->steps[pc], &next);
        if (rc != EXEC_OK) {
            break;
        }
        pc = next;
        uint64_t end = uart_bridge_line_end(b->uart);
        uint64_t keep = end > KEEP_LINES ? end - KEEP_LINES : 0;
        if (x.cursor < keep) {
            keep = x.cursor;
        }
        uart_bridge_trim(b->uart, keep);
        uint64_t now = board_now_ns(b);
        physics_trim(b->phys, now > 5000000000u ? now - 5000000000u : 0);
    }
    for (int i = 0; i < SCN_MAX_CAP; i++) {
        free_lines(x.cap[i].lines, x.cap[i].n);
    }
    uart_bridge_flush(b->uart);
    fflush(stdout);
    if (rc == EXEC_QUIT) {
        board_log(b, "scenario stopped by the user");
        return 2;
    }
    if (rc == EXEC_FAIL) {
        printf("FAIL %s: line %d: %s\n", s->name, x.fail_line, x.fail);
        print_diagnosis(&x);
        board_log(b, "FAIL %s: line %d: %s", s->name, x.fail_line, x.fail);
        fflush(stdout);
        return 1;
    }
    if (rc == EXEC_ENDLESS_DONE) {
        board_log(b, "endless scenario stopped by --max-time");
    }
    printf("PASS %s\n", s->name);
    board_log(b, "PASS %s", s->name);
    fflush(stdout);
    return 0;
}
