/*
 * scenario.c - scenario file parser (format: sim/SCENARIOS.md).
 *
 * A line is a step: a keyword, then arguments separated by blanks. Text arguments (send,
 * expect, reject, note) run to the end of the line after one blank, so they may contain '#'
 * and repeated spaces; a '#' starts a comment only as the first non-blank character.
 */
#include "scenario_steps.h"

#include "fault_sched.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_LOOP_DEPTH 16

typedef struct {
    const char *p;       /* parse position */
} cursor_t;

static void set_err(char *err, size_t len, int line, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void set_err(char *err, size_t len, int line, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    snprintf(err, len, "line %d: %s", line, msg);
}

static bool word(cursor_t *c, char *out, size_t len)
{
    while (*c->p == ' ' || *c->p == '\t') {
        c->p++;
    }
    if (*c->p == '\0') {
        return false;
    }
    size_t n = 0;
    while (*c->p != '\0' && *c->p != ' ' && *c->p != '\t') {
        if (n + 1 < len) {
            out[n++] = *c->p;
        }
        c->p++;
    }
    out[n] = '\0';
    return true;
}

/* the rest of the line after one separating blank (may be empty) */
static const char *rest(cursor_t *c)
{
    if (*c->p == ' ' || *c->p == '\t') {
        c->p++;
    }
    return c->p;
}

static bool to_double(const char *s, double *out)
{
    char *end = NULL;
    errno = 0;
    double d = strtod(s, &end);
    if (end == s || *end != '\0' || errno != 0 || !isfinite(d)) {
        return false;
    }
    *out = d;
    return true;
}

static bool to_long(const char *s, long *out)
{
    char *end = NULL;
    errno = 0;
    long v = strtol(s, &end, 0);
    if (end == s || *end != '\0' || errno != 0) {
        return false;
    }
    *out = v;
    return true;
}

static bool num_word(cursor_t *c, double *out)
{
    char w[64];
    return word(c, w, sizeof(w)) && to_double(w, out);
}

static bool on_off(const char *w, bool *on)
{
    if (strcmp(w, "on") == 0) {
        *on = true;
        return true;
    }
    if (strcmp(w, "off") == 0) {
        *on = false;
        return true;
    }
    return false;
}

static bool no_more(cursor_t *c)
{
    char w[8];
    return !word(c, w, sizeof(w));
}

static bool parse_addr(const char *w, uint8_t *addr)
{
    long v;
    if (!to_long(w, &v) || v < 0 || v > 0x7F) {
        return false;
    }
    *addr = (uint8_t)v;
    return true;
}

/* ------------------------------------------------------------------ step parsers */

static int parse_board(scenario_t *s, cursor_t *c, int line, char *err, size_t el)
{
    char w[64];
    bool any = false;
    scenario_board_t *bd = &s->board;
    while (word(c, w, sizeof(w))) {
        any = true;
        char *eq = strchr(w, '=');
        if (eq == NULL) {
            set_err(err, el, line, "board: expected key=value, got '%s'", w);
            return -1;
        }
        *eq = '\0';
        const char *k = w;
        const char *v = eq + 1;
        if (strcmp(k, "imu") == 0) {
            if (strcmp(v, "mpu9250") == 0) {
                bd->cfg.imu = BOARD_IMU_MPU9250;
            } else if (strcmp(v, "mpu9255") == 0) {
                bd->cfg.imu = BOARD_IMU_MPU9255;
            } else if (strcmp(v, "mpu6500") == 0) {
                bd->cfg.imu = BOARD_IMU_MPU6500;
            } else if (strcmp(v, "none") == 0) {
                bd->cfg.imu = BOARD_IMU_NONE;
            } else {
                set_err(err, el, line, "board: imu=%s (mpu9250|mpu9255|mpu6500|none)", v);
                return -1;
            }
            bd->has_imu = true;
        } else if (strcmp(k, "oled") == 0) {
            if (!on_off(v, &bd->cfg.oled)) {
                set_err(err, el, line, "board: oled=%s (on|off)", v);
                return -1;
            }
            bd->has_oled = true;
        } else if (strcmp(k, "int") == 0) {
            if (strcmp(v, "wired") == 0) {
                bd->cfg.int_wired = true;
            } else if (strcmp(v, "unwired") == 0) {
                bd->cfg.int_wired = false;
            } else {
                set_err(err, el, line, "board: int=%s (wired|unwired)", v);
                return -1;
            }
            bd->has_int = true;
        } else if (strcmp(k, "errors") == 0) {
            bd->cfg.errors_realistic = false;
            bd->cfg.errors_noise = false;
            if (strcmp(v, "ideal") == 0) {
                /* nothing: no errors, no noise */
            } else if (strcmp(v, "noise") == 0) {
                bd->cfg.errors_noise = true;
            } else if (strcmp(v, "realistic") == 0) {
                bd->cfg.errors_realistic = true;
            } else {
                set_err(err, el, line, "board: errors=%s (ideal|noise|realistic)", v);
                return -1;
            }
            bd->has_errors = true;
        } else if (strcmp(k, "seed") == 0) {
            long n;
            if (!to_long(v, &n) || n < 0 || n > 0xFFFFFFFFL) {
                set_err(err, el, line, "board: seed=%s (0..4294967295)", v);
                return -1;
            }
            bd->cfg.seed = (uint32_t)n;
            bd->has_seed = true;
        } else if (strcmp(k, "max_time") == 0) {
            double d;
            if (!to_double(v, &d) || d < 0.0) {
                set_err(err, el, line, "board: max_time=%s (seconds)", v);
                return -1;
            }
            bd->cfg.max_time_s = d;
            bd->has_max_time = true;
        } else {
            set_err(err, el, line, "board: unknown key '%s'", k);
            return -1;
        }
    }
    if (!any) {
        set_err(err, el, line, "board: nothing to set");
        return -1;
    }
    return 0;
}

static int parse_fault(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    char a[32];
    char b[32];
    char d[32];
    if (!word(c, a, sizeof(a))) {
        set_err(err, el, line, "fault: what?");
        return -1;
    }
    if ((strcmp(a, "imu") == 0 || strcmp(a, "oled") == 0) && word(c, b, sizeof(b))) {
        snprintf(st->port, sizeof(st->port), "%.7s", a);
        if (strcmp(b, "absent") == 0 || strcmp(b, "stuck") == 0) {
            if (!word(c, d, sizeof(d)) || !on_off(d, &st->on) || !no_more(c)) {
                set_err(err, el, line, "fault %s %s on|off", a, b);
                return -1;
            }
            if (strcmp(b, "absent") == 0) {
                st->fault = FAULT_PORT_ABSENT;
                return 0;
            }
            if (strcmp(a, "imu") == 0) {
                st->fault = FAULT_IMU_STUCK;
                return 0;
            }
        } else if (strcmp(a, "imu") == 0 && strcmp(b, "nack_after") == 0) {
            if (!word(c, d, sizeof(d)) || !to_long(d, &st->n) || st->n < -1 || !no_more(c)) {
                set_err(err, el, line, "fault imu nack_after <n> (-1 = off)");
                return -1;
            }
            st->fault = FAULT_IMU_NACK_AFTER;
            return 0;
        }
        set_err(err, el, line, "fault %s %s: unknown", a, b);
        return -1;
    }
    if (strcmp(a, "mag") == 0) {
        if (!word(c, b, sizeof(b)) || strcmp(b, "frozen") != 0 || !word(c, d, sizeof(d))
            || !on_off(d, &st->on) || !no_more(c)) {
            set_err(err, el, line, "fault mag frozen on|off");
            return -1;
        }
        st->fault = FAULT_MAG_FROZEN;
        return 0;
    }
    if (strcmp(a, "absent") == 0) {
        if (!word(c, b, sizeof(b)) || !parse_addr(b, &st->addr) || !word(c, d, sizeof(d))
            || !on_off(d, &st->on) || !no_more(c)) {
            set_err(err, el, line, "fault absent <addr> on|off");
            return -1;
        }
        st->fault = FAULT_ADDR_ABSENT;
        return 0;
    }
    if (strcmp(a, "nack") == 0) {
        if (!word(c, b, sizeof(b)) || !parse_addr(b, &st->addr) || !word(c, d, sizeof(d))
            || !to_long(d, &st->n) || st->n < 0 || !no_more(c)) {
            set_err(err, el, line, "fault nack <addr> <n> (n >= 1; 0 disarms)");
            return -1;
        }
        st->fault = FAULT_NACK;
        return 0;
    }
    if (strcmp(a, "nack_storm") == 0) {
        static const char usage[] = "fault nack_storm <addr> <seconds> [p=<probability>]";
        st->v[0] = 1.0;
        if (!word(c, b, sizeof(b)) || !parse_addr(b, &st->addr) || !num_word(c, &st->secs)
            || st->secs < 0.0) {
            set_err(err, el, line, "%s", usage);
            return -1;
        }
        if (word(c, b, sizeof(b)) && (strncmp(b, "p=", 2) != 0 || !to_double(b + 2, &st->v[0])
                                      || st->v[0] <= 0.0 || st->v[0] > 1.0 || !no_more(c))) {
            set_err(err, el, line, "%s (0 < p <= 1)", usage);
            return -1;
        }
        st->fault = FAULT_NACK_STORM;
        return 0;
    }
    if (strcmp(a, "glitch") == 0) {
        static const char usage[] = "fault glitch <addr> <k> [sda_low=<clocks|random>] "
                                    "(k >= 1; 0 disarms)";
        if (!word(c, b, sizeof(b)) || !parse_addr(b, &st->addr) || !word(c, d, sizeof(d))
            || !to_long(d, &st->n) || st->n < 0 || st->n > 100000) {
            set_err(err, el, line, "%s", usage);
            return -1;
        }
        st->clocks = 0;
        if (word(c, b, sizeof(b))) {
            long k = 0;
            if (strcmp(b, "sda_low=random") == 0) {
                st->clocks = -1;
            } else if (strncmp(b, "sda_low=", 8) != 0 || !to_long(b + 8, &k) || k < 1
                       || k > 1000) {
                set_err(err, el, line, "fault glitch: sda_low=<1..1000|random>");
                return -1;
            } else {
                st->clocks = (int)k;
            }
        }
        if (!no_more(c)) {
            set_err(err, el, line, "%s", usage);
            return -1;
        }
        st->fault = FAULT_GLITCH;
        return 0;
    }
    if (strcmp(a, "sda_low") == 0) {
        if (!num_word(c, &st->secs) || st->secs <= 0.0) {
            set_err(err, el, line, "fault sda_low <seconds> [clocks=<k|random>]");
            return -1;
        }
        st->fault = FAULT_SDA_LOW;
        st->n = 0;
        if (word(c, b, sizeof(b))) {
            if (strcmp(b, "clocks=random") == 0) {
                st->n = -1;
            } else if (strncmp(b, "clocks=", 7) != 0 || !to_long(b + 7, &st->n) || st->n < 1
                       || st->n > 1000) {
                set_err(err, el, line, "fault sda_low: clocks=<1..1000|random>");
                return -1;
            }
        }
        if (!no_more(c)) {
            set_err(err, el, line, "fault sda_low: too many arguments");
            return -1;
        }
        return 0;
    }
    set_err(err, el, line, "fault: unknown target '%s'", a);
    return -1;
}

static int parse_check_cal(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    char w[64];
    bool have[3] = { false, false, false };
    st->n = 10;
    st->mean_tol[0] = st->mean_tol[1] = st->mean_tol[2] = -1.0;  /* off */
    if (!num_word(c, &st->secs) || st->secs <= 0.0) {
        set_err(err, el, line, "check_cal <seconds> acc=<tol> gyro=<tol> mag=<tol> [records=<n>]");
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        char *eq = strchr(w, '=');
        double d = 0.0;
        if (eq == NULL) {
            set_err(err, el, line, "check_cal: expected key=value, got '%s'", w);
            return -1;
        }
        *eq = '\0';
        if (strcmp(w, "records") == 0) {
            if (!to_long(eq + 1, &st->n) || st->n < 1) {
                set_err(err, el, line, "check_cal: records=<n >= 1>");
                return -1;
            }
            continue;
        }
        /* acc=/gyro=/mag= bound every single error; mean_acc=/mean_gyro=/mean_mag= bound the
         * signed mean error of each component over the records (a bias, below the noise) */
        const bool mean = strncmp(w, "mean_", 5) == 0;
        const char *k = mean ? w + 5 : w;
        int i = strcmp(k, "acc") == 0 ? 0 : strcmp(k, "gyro") == 0 ? 1 : strcmp(k, "mag") == 0 ? 2
                                                                                             : -1;
        if (i < 0 || !to_double(eq + 1, &d) || d < 0.0) {
            set_err(err, el, line, "check_cal: bad '%s=%s'", w, eq + 1);
            return -1;
        }
        if (mean) {
            st->mean_tol[i] = d;
        } else {
            st->tol[i] = d;
            have[i] = true;
        }
    }
    if (!have[0] || !have[1] || !have[2]) {
        set_err(err, el, line, "check_cal needs acc=, gyro= and mag=");
        return -1;
    }
    return 0;
}

/* the accumulator called @p name: an existing one, or a new one if @p create */
static int acc_index(scenario_t *s, const char *name, bool create)
{
    for (int i = 0; i < s->nacc; i++) {
        if (strcmp(s->acc_name[i], name) == 0) {
            return i;
        }
    }
    if (!create || s->nacc == SCN_MAX_ACC) {
        return -1;
    }
    snprintf(s->acc_name[s->nacc], SCN_ACC_NAME, "%s", name);
    return s->nacc++;
}

static bool acc_name_ok(const char *name)
{
    size_t n = strlen(name);
    if (n == 0 || n >= SCN_ACC_NAME) {
        return false;
    }
    for (size_t i = 0; i < n; i++) {
        if (!isalnum((unsigned char)name[i]) && name[i] != '_' && name[i] != '-' && name[i] != '.') {
            return false;
        }
    }
    return true;
}

/* roll= pitch= heading= yaw= -> ANG_ROLL ANG_PITCH ANG_HEADING ANG_YAW */
static int angle_key(const char *k)
{
    return strcmp(k, "roll") == 0 ? ANG_ROLL : strcmp(k, "pitch") == 0 ? ANG_PITCH
           : strcmp(k, "heading") == 0 ? ANG_HEADING : strcmp(k, "yaw") == 0 ? ANG_YAW : -1;
}

static int parse_check_angles(scenario_t *s, step_t *st, cursor_t *c, int line, char *err,
                              size_t el)
{
    static const char usage[] =
        "check_angles <seconds> roll=<tol> pitch=<tol> heading=<tol> [yaw=<tol>] [records=<n>] "
        "[into=<name>]";
    char w[80];
    bool have[SCN_NANG] = { false, false, false, false };
    st->n = 10;
    st->acc = -1;
    st->tol[ANG_YAW] = -1.0;
    if (!num_word(c, &st->secs) || st->secs <= 0.0) {
        set_err(err, el, line, "%s", usage);
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        char *eq = strchr(w, '=');
        if (eq == NULL) {
            set_err(err, el, line, "check_angles: expected key=value, got '%s'", w);
            return -1;
        }
        *eq = '\0';
        const char *v = eq + 1;
        if (strcmp(w, "records") == 0) {
            if (!to_long(v, &st->n) || st->n < 1) {
                set_err(err, el, line, "check_angles: records=<n >= 1>");
                return -1;
            }
            continue;
        }
        if (strcmp(w, "into") == 0) {
            if (!acc_name_ok(v)) {
                set_err(err, el, line, "check_angles: into=<name> (1..%d letters, digits, _-.)",
                        SCN_ACC_NAME - 1);
                return -1;
            }
            st->acc = acc_index(s, v, true);
            if (st->acc < 0) {
                set_err(err, el, line, "check_angles: more than %d into= names", SCN_MAX_ACC);
                return -1;
            }
            continue;
        }
        int i = angle_key(w);
        if (i < 0 || !to_double(v, &st->tol[i])) {
            set_err(err, el, line, "check_angles: bad '%s=%s' (%s)", w, v, usage);
            return -1;
        }
        have[i] = true;
    }
    if (!have[ANG_ROLL] || !have[ANG_PITCH] || !have[ANG_HEADING]) {
        set_err(err, el, line, "check_angles needs roll=, pitch= and heading= (-1: not checked)");
        return -1;
    }
    /* yaw= (even -1) measures the fused yaw: only `angles` records have it */
    st->yaw = have[ANG_YAW];
    return 0;
}

/* The "[roll=<max>] [pitch=<max>] [heading=<max>] [yaw=<max>] [report]" tail shared by
 * check_rms and check_drift; @p step names the step in the messages. */
static int parse_limits(const char *step, step_t *st, cursor_t *c, int line, char *err,
                        size_t el)
{
    char w[80];
    while (word(c, w, sizeof(w))) {
        if (strcmp(w, "report") == 0) {
            st->report = true;
            continue;
        }
        char *eq = strchr(w, '=');
        if (eq == NULL) {
            set_err(err, el, line, "%s: expected key=value or report, got '%s'", step, w);
            return -1;
        }
        *eq = '\0';
        int i = angle_key(w);
        if (i < 0 || !to_double(eq + 1, &st->tol[i])) {
            set_err(err, el, line, "%s: bad '%s=%s' (roll=, pitch=, heading=, yaw=; -1: "
                    "not checked)", step, w, eq + 1);
            return -1;
        }
        if (i == ANG_YAW) {
            st->yaw = true;
        }
    }
    return 0;
}

static int parse_check_rms(scenario_t *s, step_t *st, cursor_t *c, int line, char *err,
                           size_t el)
{
    char w[80];
    st->tol[ANG_ROLL] = st->tol[ANG_PITCH] = st->tol[ANG_HEADING] = st->tol[ANG_YAW] = -1.0;
    if (!word(c, w, sizeof(w)) || strchr(w, '=') != NULL) {
        set_err(err, el, line, "check_rms <name> [roll=<max>] [pitch=<max>] [heading=<max>] "
                "[yaw=<max>] [report]");
        return -1;
    }
    st->acc = acc_index(s, w, false);
    if (st->acc < 0) {
        set_err(err, el, line, "check_rms: no earlier check_angles ... into=%s", w);
        return -1;
    }
    return parse_limits("check_rms", st, c, line, err, el);
}

/* check_drift <from> <to> [roll=<max>] [pitch=<max>] [heading=<max>] [yaw=<max>] [report] */
static int parse_check_drift(scenario_t *s, step_t *st, cursor_t *c, int line, char *err,
                             size_t el)
{
    static const char usage[] = "check_drift <from> <to> [roll=<max>] [pitch=<max>] "
                                "[heading=<max>] [yaw=<max>] [report]";
    char w[80];
    int *acc[2] = { &st->acc_from, &st->acc };
    st->tol[ANG_ROLL] = st->tol[ANG_PITCH] = st->tol[ANG_HEADING] = st->tol[ANG_YAW] = -1.0;
    for (int k = 0; k < 2; k++) {
        if (!word(c, w, sizeof(w)) || strchr(w, '=') != NULL) {
            set_err(err, el, line, "%s", usage);
            return -1;
        }
        *acc[k] = acc_index(s, w, false);
        if (*acc[k] < 0) {
            set_err(err, el, line, "check_drift: no earlier check_angles ... into=%s", w);
            return -1;
        }
    }
    if (st->acc == st->acc_from) {
        set_err(err, el, line, "check_drift needs two different accumulators (%s)", usage);
        return -1;
    }
    return parse_limits("check_drift", st, c, line, err, el);
}

static int parse_check_truth(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    static const char usage[] = "check_truth <seconds> [gyro_bias=<dps>] [accel_offset=<m/s^2>] "
                                "[mag_offset=<uT>]";
    char w[80];
    bool any = false;
    st->tol[0] = st->tol[1] = st->tol[2] = -1.0;
    if (!num_word(c, &st->secs) || st->secs <= 0.0) {
        set_err(err, el, line, "%s", usage);
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        char *eq = strchr(w, '=');
        double d = 0.0;
        if (eq == NULL) {
            set_err(err, el, line, "check_truth: expected key=value, got '%s'", w);
            return -1;
        }
        *eq = '\0';
        int i = strcmp(w, "gyro_bias") == 0 ? TRUTH_GYRO
                : strcmp(w, "accel_offset") == 0 ? TRUTH_ACCEL
                : strcmp(w, "mag_offset") == 0 ? TRUTH_MAG : -1;
        if (i < 0 || !to_double(eq + 1, &d) || d < 0.0) {
            set_err(err, el, line, "check_truth: bad '%s=%s' (%s)", w, eq + 1, usage);
            return -1;
        }
        st->tol[i] = d;
        any = true;
    }
    if (!any) {
        set_err(err, el, line, "check_truth: nothing to check (%s)", usage);
        return -1;
    }
    return 0;
}

/* fault_schedule <seconds> [seed=<n>] */
static int parse_fault_schedule(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    static const char usage[] = "fault_schedule <seconds> [seed=<n>]";
    char w[64];
    if (!num_word(c, &st->secs) || st->secs < FS_MIN_SECONDS || st->secs > 1e5) {
        set_err(err, el, line, "%s (%.0f..1e5 s)", usage, FS_MIN_SECONDS);
        return -1;
    }
    if (word(c, w, sizeof(w))) {
        if (strncmp(w, "seed=", 5) != 0 || !to_long(w + 5, &st->n) || st->n < 0
            || st->n > 0xFFFFFFFFL || !no_more(c)) {
            set_err(err, el, line, "%s", usage);
            return -1;
        }
        st->has_seed = true;
    }
    return 0;
}

/* capture <name> <seconds> <regex> | expect_same <name> <seconds> */
static int parse_capture(scenario_t *s, step_t *st, cursor_t *c, int line, char *err,
                         size_t el)
{
    const bool same = st->kind == STEP_EXPECT_SAME;
    const char *usage = same ? "expect_same <name> <seconds>"
                             : "capture <name> <seconds> <regex>";
    char w[80];
    if (!word(c, w, sizeof(w)) || !acc_name_ok(w) || !num_word(c, &st->secs)
        || st->secs < 0.0) {
        set_err(err, el, line, "%s (name: letters, digits, _ - .)", usage);
        return -1;
    }
    st->cap = -1;
    for (int i = 0; i < s->ncap; i++) {
        if (strcmp(s->cap_name[i], w) == 0) {
            st->cap = i;
        }
    }
    if (same) {
        if (st->cap < 0 || !no_more(c)) {
            set_err(err, el, line, st->cap < 0 ? "expect_same: no earlier capture %s"
                                               : "expect_same: extra text after %s", w);
            return -1;
        }
        return 0;
    }
    if (st->cap >= 0) {
        set_err(err, el, line, "capture %s: the name is taken (compare with expect_same)", w);
        return -1;
    }
    if (s->ncap == SCN_MAX_CAP) {
        set_err(err, el, line, "capture: at most %d names", SCN_MAX_CAP);
        return -1;
    }
    snprintf(s->cap_name[s->ncap], SCN_ACC_NAME, "%.31s", w);
    st->cap = s->ncap++;
    st->text = strdup(rest(c));
    if (st->text == NULL || st->text[0] == '\0') {
        set_err(err, el, line, "%s", usage);
        return -1;
    }
    int rc = regcomp(&st->re, st->text, REG_EXTENDED | REG_NOSUB);
    if (rc != 0) {
        char m[128];
        regerror(rc, &st->re, m, sizeof(m));
        set_err(err, el, line, "capture: bad regex: %s", m);
        return -1;
    }
    st->has_re = true;
    return 0;
}

/* check_reg imu|mag <reg> <value> [mask=<m>] */
static int parse_check_reg(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    static const char usage[] = "check_reg imu|mag <reg> <value> [mask=<m>]";
    char a[16];
    char b[16];
    char d[32];
    long reg;
    long v;
    long m = 0xFF;
    if (!word(c, a, sizeof(a)) || (strcmp(a, "imu") != 0 && strcmp(a, "mag") != 0)
        || !word(c, b, sizeof(b)) || !to_long(b, &reg) || reg < 0 || reg > 0x7F
        || !word(c, d, sizeof(d)) || !to_long(d, &v) || v < 0 || v > 0xFF) {
        set_err(err, el, line, "%s", usage);
        return -1;
    }
    if (word(c, d, sizeof(d)) && (strncmp(d, "mask=", 5) != 0 || !to_long(d + 5, &m) || m < 0
                                  || m > 0xFF || !no_more(c))) {
        set_err(err, el, line, "%s", usage);
        return -1;
    }
    snprintf(st->port, sizeof(st->port), "%.3s", a);
    st->addr = (uint8_t)reg;
    st->value = (uint8_t)v;
    st->mask = (uint8_t)m;
    return 0;
}

static int parse_tumble(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    static const char usage[] = "tumble <seconds> [rate=<deg/s>] [seed=<n>] [nowait]";
    char w[64];
    st->v[0] = SCN_TUMBLE_RATE_DPS;
    st->n = 1;
    if (!num_word(c, &st->secs) || st->secs < 0.0 || st->secs > 1e6) {
        set_err(err, el, line, "%s (0..1e6 s)", usage);
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        if (strcmp(w, "nowait") == 0) {
            st->nowait = true;
        } else if (strncmp(w, "rate=", 5) == 0) {
            if (!to_double(w + 5, &st->v[0]) || st->v[0] <= 0.0 || st->v[0] > 2000.0) {
                set_err(err, el, line, "tumble: rate=<deg/s> (0 < rate <= 2000)");
                return -1;
            }
        } else if (strncmp(w, "seed=", 5) == 0) {
            if (!to_long(w + 5, &st->n) || st->n < 0 || st->n > 0xFFFFFFFFL) {
                set_err(err, el, line, "tumble: seed=<0..4294967295>");
                return -1;
            }
        } else {
            set_err(err, el, line, "tumble: unexpected '%s' (%s)", w, usage);
            return -1;
        }
    }
    return 0;
}

static int parse_send_random(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    static const char usage[] = "send_random <seconds> [seed=<n>]";
    char w[64];
    st->n = 1;
    if (!num_word(c, &st->secs) || st->secs <= 0.0 || st->secs > 1e5) {
        set_err(err, el, line, "%s (0 < seconds <= 1e5)", usage);
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        if (strncmp(w, "seed=", 5) != 0 || !to_long(w + 5, &st->n) || st->n < 0
            || st->n > 0xFFFFFFFFL) {
            set_err(err, el, line, "send_random: unexpected '%s' (%s, seed 0..4294967295)", w,
                    usage);
            return -1;
        }
    }
    return 0;
}

static int parse_sendraw(step_t *st, cursor_t *c, int line, char *err, size_t el)
{
    char w[16];
    size_t cap = 16;
    st->bytes = malloc(cap);
    if (st->bytes == NULL) {
        set_err(err, el, line, "out of memory");
        return -1;
    }
    while (word(c, w, sizeof(w))) {
        const char *h = w;
        if (h[0] == '0' && (h[1] == 'x' || h[1] == 'X')) {
            h += 2;
        }
        char *end = NULL;
        unsigned long v = strtoul(h, &end, 16);
        if (end == h || *end != '\0' || strlen(h) > 2 || v > 0xFF) {
            set_err(err, el, line, "sendraw: '%s' is not a hex byte", w);
            return -1;
        }
        if (st->nbytes == cap) {
            cap *= 2;
            uint8_t *g = realloc(st->bytes, cap);
            if (g == NULL) {
                set_err(err, el, line, "out of memory");
                return -1;
            }
            st->bytes = g;
        }
        st->bytes[st->nbytes++] = (uint8_t)v;
    }
    if (st->nbytes == 0) {
        set_err(err, el, line, "sendraw: no bytes");
        return -1;
    }
    return 0;
}

static int parse_axis(const char *w, step_t *st)
{
    static const char axes[] = "xyzned";
    const char *p = strchr(axes, w[0]);
    if (w[0] == '\0' || w[1] != '\0' || p == NULL) {
        return -1;
    }
    int i = (int)(p - axes);
    st->axis = i % 3;
    st->frame = i < 3 ? PHYS_FRAME_BODY : PHYS_FRAME_NED;
    return 0;
}

/* Parse one non-empty, non-comment line into @p st. */
static int parse_step(scenario_t *s, step_t *st, const char *text, int line, char *err,
                      size_t el)
{
    cursor_t c = { text };
    char kw[48];
    char w[64];
    word(&c, kw, sizeof(kw));
    st->line = line;

    if (strcmp(kw, "board") == 0) {
        st->kind = STEP_BOARD;
        return parse_board(s, &c, line, err, el);
    }
    if (strcmp(kw, "field") == 0) {
        /* field <uT> dip <deg> decl <deg>; dip and decl may be left out (60, 0) */
        st->kind = STEP_FIELD;
        st->v[1] = 60.0;
        st->v[2] = 0.0;
        if (!num_word(&c, &st->v[0]) || st->v[0] < 0.0) {
            set_err(err, el, line, "field <uT> dip <deg> decl <deg>");
            return -1;
        }
        while (word(&c, w, sizeof(w))) {
            int i = strcmp(w, "dip") == 0 ? 1 : strcmp(w, "decl") == 0 ? 2 : -1;
            if (i < 0 || !num_word(&c, &st->v[i])) {
                set_err(err, el, line, "field <uT> dip <deg> decl <deg>");
                return -1;
            }
        }
        return 0;
    }
    if (strcmp(kw, "orient") == 0) {
        st->kind = STEP_ORIENT;
        if (!num_word(&c, &st->v[0]) || !num_word(&c, &st->v[1]) || !num_word(&c, &st->v[2])
            || !no_more(&c)) {
            set_err(err, el, line, "orient <roll> <pitch> <yaw>");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "hold") == 0 || strcmp(kw, "wait") == 0) {
        st->kind = STEP_HOLD;
        if (!num_word(&c, &st->secs) || st->secs < 0.0 || !no_more(&c)) {
            set_err(err, el, line, "hold <seconds>");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "rotate") == 0 || strcmp(kw, "spin") == 0) {
        bool rot = kw[0] == 'r';
        st->kind = rot ? STEP_ROTATE : STEP_SPIN;
        if (!num_word(&c, &st->secs) || st->secs < 0.0 || !num_word(&c, &st->v[0])
            || !num_word(&c, &st->v[1]) || !num_word(&c, &st->v[2])) {
            set_err(err, el, line, rot ? "rotate <seconds> <roll> <pitch> <yaw> [nowait]"
                                       : "spin <seconds> <wx> <wy> <wz> [nowait]");
            return -1;
        }
        if (word(&c, w, sizeof(w))) {
            if (strcmp(w, "nowait") != 0 || !no_more(&c)) {
                set_err(err, el, line, "%s: unexpected '%s'", kw, w);
                return -1;
            }
            st->nowait = true;
        }
        return 0;
    }
    if (strcmp(kw, "vibrate") == 0) {
        st->kind = STEP_VIBRATE;
        st->axis = 2;
        st->frame = PHYS_FRAME_BODY;
        if (!word(&c, w, sizeof(w))) {
            set_err(err, el, line, "vibrate <hz> <g> [x|y|z|n|e|d] | vibrate off");
            return -1;
        }
        if (strcmp(w, "off") == 0) {
            st->v[0] = 0.0;
            st->v[1] = 0.0;
            return no_more(&c) ? 0 : (set_err(err, el, line, "vibrate off: extra text"), -1);
        }
        if (!to_double(w, &st->v[0]) || st->v[0] <= 0.0 || !num_word(&c, &st->v[1])) {
            set_err(err, el, line, "vibrate <hz> <g> [x|y|z|n|e|d] | vibrate off");
            return -1;
        }
        if (word(&c, w, sizeof(w)) && (parse_axis(w, st) != 0 || !no_more(&c))) {
            set_err(err, el, line, "vibrate: axis x|y|z (body) or n|e|d (NED)");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "accel") == 0) {
        st->kind = STEP_ACCEL;
        st->frame = PHYS_FRAME_NED;
        if (!word(&c, w, sizeof(w))) {
            set_err(err, el, line, "accel <a1> <a2> <a3> [ned|body] (m/s^2) | accel off");
            return -1;
        }
        if (strcmp(w, "off") == 0) {
            return no_more(&c) ? 0 : (set_err(err, el, line, "accel off: extra text"), -1);
        }
        if (!to_double(w, &st->v[0]) || !num_word(&c, &st->v[1]) || !num_word(&c, &st->v[2])) {
            set_err(err, el, line, "accel <a1> <a2> <a3> [ned|body] (m/s^2) | accel off");
            return -1;
        }
        if (word(&c, w, sizeof(w))) {
            if (strcmp(w, "body") == 0) {
                st->frame = PHYS_FRAME_BODY;
            } else if (strcmp(w, "ned") != 0 || !no_more(&c)) {
                set_err(err, el, line, "accel: frame ned|body");
                return -1;
            }
        }
        return 0;
    }
    if (strcmp(kw, "send") == 0 || strcmp(kw, "note") == 0 || strcmp(kw, "png") == 0
        || strcmp(kw, "oled_text") == 0) {
        st->kind = kw[0] == 's' ? STEP_SEND : kw[0] == 'n' ? STEP_NOTE
                   : kw[0] == 'p' ? STEP_PNG : STEP_OLED_TEXT;
        st->text = strdup(rest(&c));
        if (st->text == NULL) {
            set_err(err, el, line, "out of memory");
            return -1;
        }
        if (st->kind == STEP_OLED_TEXT && st->text[0] == '\0') {
            set_err(err, el, line, "%s <file>", kw);
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "sendraw") == 0 || strcmp(kw, "sendraw_wire") == 0) {
        st->kind = STEP_SENDRAW;
        st->on = kw[7] != '\0';   /* _wire: at the wire rate, back to back */
        return parse_sendraw(st, &c, line, err, el);
    }
    if (strcmp(kw, "send_random") == 0) {
        st->kind = STEP_SEND_RANDOM;
        return parse_send_random(st, &c, line, err, el);
    }
    if (strcmp(kw, "expect") == 0 || strcmp(kw, "expect_line") == 0
        || strcmp(kw, "reject") == 0) {
        st->kind = kw[0] == 'r' ? STEP_REJECT : kw[6] == '_' ? STEP_EXPECT_LINE : STEP_EXPECT;
        if (!num_word(&c, &st->secs) || st->secs < 0.0) {
            set_err(err, el, line, "%s <seconds> <%s>", kw,
                    st->kind == STEP_EXPECT_LINE ? "regex" : "text");
            return -1;
        }
        st->text = strdup(rest(&c));
        if (st->text == NULL || st->text[0] == '\0') {
            set_err(err, el, line, "%s: nothing to look for", kw);
            return -1;
        }
        if (st->kind == STEP_EXPECT_LINE) {
            int rc = regcomp(&st->re, st->text, REG_EXTENDED | REG_NOSUB);
            if (rc != 0) {
                char m[128];
                regerror(rc, &st->re, m, sizeof(m));
                set_err(err, el, line, "expect_line: bad regex: %s", m);
                return -1;
            }
            st->has_re = true;
        }
        return 0;
    }
    if (strcmp(kw, "check_cal") == 0) {
        st->kind = STEP_CHECK_CAL;
        return parse_check_cal(st, &c, line, err, el);
    }
    if (strcmp(kw, "check_angles") == 0) {
        st->kind = STEP_CHECK_ANGLES;
        return parse_check_angles(s, st, &c, line, err, el);
    }
    if (strcmp(kw, "check_rms") == 0) {
        st->kind = STEP_CHECK_RMS;
        return parse_check_rms(s, st, &c, line, err, el);
    }
    if (strcmp(kw, "check_drift") == 0) {
        st->kind = STEP_CHECK_DRIFT;
        return parse_check_drift(s, st, &c, line, err, el);
    }
    if (strcmp(kw, "check_truth") == 0) {
        st->kind = STEP_CHECK_TRUTH;
        return parse_check_truth(st, &c, line, err, el);
    }
    if (strcmp(kw, "tumble") == 0) {
        st->kind = STEP_TUMBLE;
        return parse_tumble(st, &c, line, err, el);
    }
    if (strcmp(kw, "fault") == 0) {
        st->kind = STEP_FAULT;
        return parse_fault(st, &c, line, err, el);
    }
    if (strcmp(kw, "fault_schedule") == 0) {
        st->kind = STEP_FAULT_SCHEDULE;
        return parse_fault_schedule(st, &c, line, err, el);
    }
    if (strcmp(kw, "capture") == 0 || strcmp(kw, "expect_same") == 0) {
        st->kind = kw[0] == 'c' ? STEP_CAPTURE : STEP_EXPECT_SAME;
        return parse_capture(s, st, &c, line, err, el);
    }
    if (strcmp(kw, "check_reg") == 0) {
        st->kind = STEP_CHECK_REG;
        return parse_check_reg(st, &c, line, err, el);
    }
    if (strcmp(kw, "check_oled") == 0) {
        st->kind = STEP_CHECK_OLED;
        if (!word(&c, w, sizeof(w)) || (strcmp(w, "dark") != 0 && strcmp(w, "lit") != 0)
            || !no_more(&c)) {
            set_err(err, el, line, "check_oled dark|lit");
            return -1;
        }
        st->on = w[0] == 'l';
        return 0;
    }
    if (strcmp(kw, "power_cycle") == 0) {
        st->kind = STEP_POWER_CYCLE;
        st->secs = 0.0;
        if (word(&c, w, sizeof(w)) && (!to_double(w, &st->secs) || st->secs < 0.0
                                       || !no_more(&c))) {
            set_err(err, el, line, "power_cycle [off_seconds]");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "reset") == 0 || strcmp(kw, "brownout") == 0) {
        st->kind = kw[0] == 'r' ? STEP_RESET : STEP_BROWNOUT;
        if (!no_more(&c)) {
            set_err(err, el, line, "%s takes no arguments", kw);
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "cut_power_after_eeprom_writes") == 0) {
        st->kind = STEP_CUT_POWER;
        if (!word(&c, w, sizeof(w)) || !to_long(w, &st->n) || st->n < 0 || !no_more(&c)) {
            set_err(err, el, line, "cut_power_after_eeprom_writes <n> (0 disarms)");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "loop") == 0) {
        st->kind = STEP_LOOP;
        st->n = 0;  /* forever */
        if (word(&c, w, sizeof(w)) && (!to_long(w, &st->n) || st->n < 1 || !no_more(&c))) {
            set_err(err, el, line, "loop [count >= 1]");
            return -1;
        }
        return 0;
    }
    if (strcmp(kw, "end") == 0) {
        st->kind = STEP_END;
        if (!no_more(&c)) {
            set_err(err, el, line, "end takes no arguments");
            return -1;
        }
        return 0;
    }
    set_err(err, el, line, "unknown step '%s'", kw);
    return -1;
}

static void step_release(step_t *st)
{
    free(st->text);
    free(st->bytes);
    if (st->has_re) {
        regfree(&st->re);
    }
}

void scenario_free(scenario_t *s)
{
    if (s == NULL) {
        return;
    }
    for (size_t i = 0; i < s->count; i++) {
        step_release(&s->steps[i]);
    }
    free(s->steps);
    free(s->path);
    free(s->name);
    free(s);
}

static bool step_allows_board_after(step_kind_t k)
{
    return k == STEP_BOARD || k == STEP_FIELD || k == STEP_ORIENT || k == STEP_NOTE;
}

scenario_t *scenario_load(const char *path, char *err, size_t err_len)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(err, err_len, "cannot open: %s", strerror(errno));
        return NULL;
    }
    scenario_t *s = calloc(1, sizeof(*s));
    if (s == NULL) {
        fclose(f);
        snprintf(err, err_len, "out of memory");
        return NULL;
    }
    board_config_default(&s->board.cfg);
    s->path = strdup(path);
    const char *slash = strrchr(path, '/');
    s->name = strdup(slash != NULL ? slash + 1 : path);
    size_t cap = 0;
    size_t loop_stack[MAX_LOOP_DEPTH];
    int depth = 0;
    bool board_closed = false;
    char *buf = NULL;
    size_t buf_len = 0;
    int line = 0;
    int rc = 0;
    while (rc == 0 && getline(&buf, &buf_len, f) >= 0) {
        line++;
        size_t n = strlen(buf);
        while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r')) {
            buf[--n] = '\0';
        }
        const char *p = buf;
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == '\0' || *p == '#') {
            continue;
        }
        if (s->count == cap) {
            cap = cap != 0 ? cap * 2 : 64;
            step_t *g = realloc(s->steps, cap * sizeof(*g));
            if (g == NULL) {
                snprintf(err, err_len, "out of memory");
                rc = -1;
                break;
            }
            s->steps = g;
        }
        step_t *st = &s->steps[s->count];
        memset(st, 0, sizeof(*st));
        s->count++;
        if (parse_step(s, st, p, line, err, err_len) != 0) {
            rc = -1;
            break;
        }
        if (st->kind == STEP_BOARD && board_closed) {
            set_err(err, err_len, line, "board must come before the first step that takes "
                    "time or talks to the board");
            rc = -1;
            break;
        }
        if (!step_allows_board_after(st->kind)) {
            board_closed = true;
        }
        if (st->kind == STEP_LOOP) {
            if (depth == MAX_LOOP_DEPTH) {
                set_err(err, err_len, line, "loops nested too deep");
                rc = -1;
                break;
            }
            loop_stack[depth++] = s->count - 1;
        } else if (st->kind == STEP_END) {
            if (depth == 0) {
                set_err(err, err_len, line, "end without loop");
                rc = -1;
                break;
            }
            size_t open = loop_stack[--depth];
            s->steps[open].match = s->count - 1;
            st->match = open;
        }
    }
    free(buf);
    fclose(f);
    if (rc == 0 && depth != 0) {
        set_err(err, err_len, s->steps[loop_stack[depth - 1]].line, "loop without end");
        rc = -1;
    }
    if (rc != 0) {
        scenario_free(s);
        return NULL;
    }
    return s;
}

const char *scenario_name(const scenario_t *s)
{
    return s->name;
}

const scenario_board_t *scenario_board(const scenario_t *s)
{
    return &s->board;
}
