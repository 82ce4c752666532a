/*
 * fault_sched.c - random I2C fault schedules: the draw and the judgement (see fault_sched.h).
 */
#include "fault_sched.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static const char *const k_dev_names[FS_DEVS] = { "i2c", "imu", "mag", "oled" };

const char *fs_dev_name(fs_dev_t d)
{
    return d >= 0 && d < FS_DEVS ? k_dev_names[d] : "?";
}

/* ------------------------------------------------------------------ the draw */

/* splitmix64: every seed, 0 included, gives its own well-mixed sequence */
static uint64_t fs_rand(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double fs_unit(uint64_t *s)
{
    return (double)(fs_rand(s) >> 11) * (1.0 / 9007199254740992.0);  /* [0, 1) */
}

static double fs_uniform(uint64_t *s, double lo, double hi)
{
    return lo + (hi - lo) * fs_unit(s);
}

/* log-uniform: as many short faults (5-50 ms) as long ones (0.5-2 s) */
static double fs_loguniform(uint64_t *s, double lo, double hi)
{
    return lo * exp(fs_unit(s) * log(hi / lo));
}

static uint32_t fs_below(uint64_t *s, uint32_t n)
{
    return (uint32_t)(fs_rand(s) % n);
}

static void fs_draw_event(fs_event_t *e, fs_kind_t kind, uint64_t *s, bool have_imu,
                          bool have_oled)
{
    memset(e, 0, sizeof(*e));
    e->kind = kind;
    /* the device a storm or a glitch hits: either fitted one */
    const bool at_imu = have_imu && (!have_oled || fs_below(s, 2) == 0);
    switch (kind) {
    case FS_IMU_ABSENT:
    case FS_OLED_ABSENT:
        e->dur_s = fs_loguniform(s, 0.05, 3.0);
        break;
    case FS_SDA_STUCK:
        e->dur_s = fs_loguniform(s, 0.005, 2.0);
        break;
    case FS_SDA_CLOCKS:
        e->dur_s = fs_loguniform(s, 0.005, 2.0);
        e->clocks = 1 + (int)fs_below(s, 9);
        break;
    case FS_STORM:
        e->addr = at_imu ? FS_ADDR_IMU : FS_ADDR_OLED;
        e->dur_s = fs_loguniform(s, 0.05, 1.0);
        e->p = fs_below(s, 2) == 0 ? 1.0 : fs_uniform(s, 0.7, 1.0);
        break;
    case FS_GLITCH:
    default:
        e->kind = FS_GLITCH;
        e->addr = at_imu ? FS_ADDR_IMU : FS_ADDR_OLED;
        /* the IMU's long reads: the field (8 bytes) and the FIFO (24); the display's writes:
         * a control byte and 16 data bytes. Byte 1 would be the start of a transfer. */
        e->byte = at_imu ? 3u + fs_below(s, 22) : 2u + fs_below(s, 16);
        e->clocks = fs_below(s, 3) == 0 ? 1 + (int)fs_below(s, 9) : 0;
        e->dur_s = FS_GLITCH_FIRE_S + (e->clocks != 0 ? 2.0 : 0.0);
        break;
    }
}

static double fs_need(const fs_plan_t *p, int n)
{
    double need = FS_LEAD_S + FS_TAIL_S + FS_GAP_S * (n - 1);
    for (int i = 0; i < n; i++) {
        need += p->ev[i].dur_s;
    }
    return need;
}

int fs_plan_draw(fs_plan_t *plan, double secs, uint32_t seed, bool have_imu, bool have_oled,
                 char *err, size_t err_len)
{
    memset(plan, 0, sizeof(*plan));
    plan->seed = seed;
    plan->secs = secs;
    if (!(secs >= FS_MIN_SECONDS)) {
        snprintf(err, err_len, "fault_schedule: at least %.0f s (three events, their gaps)",
                 FS_MIN_SECONDS);
        return -1;
    }
    fs_kind_t avail[FS_KINDS];
    int navail = 0;
    if (have_imu) {
        avail[navail++] = FS_IMU_ABSENT;
    }
    if (have_oled) {
        avail[navail++] = FS_OLED_ABSENT;
    }
    avail[navail++] = FS_SDA_STUCK;
    avail[navail++] = FS_SDA_CLOCKS;
    if (have_imu || have_oled) {
        avail[navail++] = FS_STORM;
        avail[navail++] = FS_GLITCH;
    }
    uint64_t s = ((uint64_t)seed << 32) ^ 0x66617574ull;
    int n = FS_MIN_EVENTS + (int)fs_below(&s, FS_MAX_EVENTS - FS_MIN_EVENTS + 1);
    for (int i = 0; i < n; i++) {
        fs_draw_event(&plan->ev[i], avail[fs_below(&s, (uint32_t)navail)], &s, have_imu,
                      have_oled);
    }
    while (n > FS_MIN_EVENTS && fs_need(plan, n) > secs) {
        n--;
    }
    if (fs_need(plan, n) > secs) {
        snprintf(err, err_len, "fault_schedule: %d events need %.1f s, more than %.1f s", n,
                 fs_need(plan, n), secs);
        return -1;
    }
    /* the time left over, spread at random over the lead and the gaps */
    const double slack = secs - fs_need(plan, n);
    double w[FS_MAX_EVENTS + 1];
    double wsum = 0.0;
    for (int i = 0; i <= n; i++) {
        w[i] = fs_unit(&s);
        wsum += w[i];
    }
    double t = FS_LEAD_S + slack * w[0] / wsum;
    for (int i = 0; i < n; i++) {
        plan->ev[i].at_s = t;
        t += plan->ev[i].dur_s + FS_GAP_S + slack * w[i + 1] / wsum;
    }
    plan->n = n;
    return 0;
}

void fs_event_describe(const fs_event_t *e, char *buf, size_t len)
{
    switch (e->kind) {
    case FS_IMU_ABSENT:
    case FS_OLED_ABSENT:
        snprintf(buf, len, "%s absent %.3f s", e->kind == FS_IMU_ABSENT ? "imu" : "oled",
                 e->dur_s);
        break;
    case FS_SDA_STUCK:
        snprintf(buf, len, "sda_low %.3f s", e->dur_s);
        break;
    case FS_SDA_CLOCKS:
        snprintf(buf, len, "sda_low %.3f s clocks=%d", e->dur_s, e->clocks);
        break;
    case FS_STORM:
        snprintf(buf, len, "nack_storm 0x%02x %.3f s p=%.2f", e->addr, e->dur_s, e->p);
        break;
    case FS_GLITCH:
    default:
        if (e->clocks != 0) {
            snprintf(buf, len, "glitch 0x%02x byte %u sda_low=%d", e->addr, (unsigned)e->byte,
                     e->clocks);
        } else {
            snprintf(buf, len, "glitch 0x%02x byte %u", e->addr, (unsigned)e->byte);
        }
        break;
    }
}

/* ------------------------------------------------------------------ the lines */

static fs_dev_t fs_dev_word(const char *p, const char **end)
{
    for (int d = 0; d < FS_DEVS; d++) {
        size_t n = strlen(k_dev_names[d]);
        if (strncmp(p, k_dev_names[d], n) == 0 && (p[n] == '\0' || p[n] == ' ')) {
            *end = p + n;
            return (fs_dev_t)d;
        }
    }
    return FS_DEV_NONE;
}

int fs_line_parse(const char *text, uint64_t t_ns, fs_line_t *out)
{
    memset(out, 0, sizeof(*out));
    out->t_ns = t_ns;
    if (strncmp(text, "@boot", 5) == 0 && (text[5] == '\0' || text[5] == ' ')) {
        out->what = FS_LINE_BOOT;
        out->dev = FS_DEV_NONE;
        return 1;
    }
    if (strncmp(text, "@fault ", 7) != 0) {
        return 0;
    }
    const char *p = text + 7;
    const char *end = NULL;
    out->what = FS_LINE_FAULT;
    if (strncmp(p, "clear ", 6) == 0) {
        out->what = FS_LINE_CLEAR;
        p += 6;
    }
    out->dev = fs_dev_word(p, &end);
    if (out->dev == FS_DEV_NONE || (out->what == FS_LINE_CLEAR && *end != '\0')) {
        return -1;
    }
    return 1;
}

/* ------------------------------------------------------------------ the judgement */

static void fs_why(char *why, size_t len, const fs_plan_t *p, int i, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

static void fs_why(char *why, size_t len, const fs_plan_t *p, int i, const char *fmt, ...)
{
    char what[96];
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    if (i < 0) {
        snprintf(why, len, "fault_schedule seed %u: %s", (unsigned)p->seed, msg);
        return;
    }
    fs_event_describe(&p->ev[i], what, sizeof(what));
    snprintf(why, len, "fault_schedule seed %u: event %d/%d (%s at %.3f s): %s",
             (unsigned)p->seed, i + 1, p->n, what, (double)p->ev[i].t_start_ns / 1e9, msg);
}

static double fs_ms(int64_t ns)
{
    return (double)ns / 1e6;
}

/* When the fault began on the bus: a glitch when it fired, the others when applied. */
static uint64_t fs_t_on(const fs_event_t *e)
{
    return e->kind == FS_GLITCH && e->fired ? e->t_fired_ns : e->t_start_ns;
}

/* What the firmware is to say about event @p e, from what happened. @return strict: the
 * device cannot answer at all while it lasts, so a clear before its end is false. */
static bool fs_expect(fs_event_t *e)
{
    const fs_dev_t at = e->addr == FS_ADDR_IMU ? FS_DEV_IMU
                        : e->addr == FS_ADDR_OLED ? FS_DEV_OLED : FS_DEV_NONE;
    switch (e->kind) {
    case FS_IMU_ABSENT:
        e->dev = FS_DEV_IMU;
        e->required = true;
        return true;
    case FS_OLED_ABSENT:
        e->dev = FS_DEV_OLED;
        e->required = true;
        return true;
    case FS_SDA_STUCK:
        e->dev = FS_DEV_I2C;
        e->required = true;
        return true;
    case FS_SDA_CLOCKS:
        /* a hold that the firmware's bus clear ended at once needs no report; one it did not
         * end is a stuck bus */
        e->dev = FS_DEV_I2C;
        e->required = !e->released_by_clocks;
        return e->required;
    case FS_STORM:
        e->dev = at;
        e->required = at != FS_DEV_NONE && e->t_end_ns - e->t_start_ns >= FS_STORM_SEEN_NS;
        return e->required && e->p >= 1.0;
    case FS_GLITCH:
    default:
        if (e->clocks != 0 && !e->released_by_clocks) {
            e->dev = FS_DEV_I2C;   /* the slave's hold outlived the firmware's bus clear */
            e->required = true;
            return true;
        }
        e->dev = at;
        e->required = false;
        return false;
    }
}

bool fs_judge(fs_plan_t *plan, const fs_line_t *lines, size_t n, uint64_t t_from,
              uint64_t t_to, char *why, size_t why_len)
{
    why[0] = '\0';
    for (int i = 0; i < plan->n; i++) {
        fs_event_t *e = &plan->ev[i];
        e->report_ns = -1;
        e->clear_ns = INT64_MIN;
        e->also = 0;
        (void)fs_expect(e);
    }
    /* the MCU's resets, reports outside every window */
    for (size_t k = 0; k < n; k++) {
        const fs_line_t *l = &lines[k];
        if (l->t_ns < t_from || l->t_ns > t_to) {
            continue;
        }
        if (l->what == FS_LINE_BOOT) {
            fs_why(why, why_len, plan, -1, "@boot at %.3f s: the MCU was reset during the "
                   "schedule", (double)l->t_ns / 1e9);
            return false;
        }
        if (l->what != FS_LINE_FAULT) {
            continue;
        }
        bool inside = false;
        for (int i = 0; i < plan->n && !inside; i++) {
            const fs_event_t *e = &plan->ev[i];
            inside = l->t_ns >= fs_t_on(e) && l->t_ns <= e->t_end_ns + FS_CLEAR_NS;
        }
        if (!inside) {
            fs_why(why, why_len, plan, -1, "@fault %s at %.3f s, when no fault was injected "
                   "(a false report)", fs_dev_name(l->dev), (double)l->t_ns / 1e9);
            return false;
        }
    }
    bool ok = true;
    for (int i = 0; i < plan->n; i++) {
        fs_event_t *e = &plan->ev[i];
        const bool strict = fs_expect(e);
        if (e->kind == FS_GLITCH
            && (!e->fired || (double)(e->t_fired_ns - e->t_start_ns) / 1e9 > FS_GLITCH_FIRE_S)) {
            if (ok) {
                fs_why(why, why_len, plan, i, "no transfer of %u bytes or more at 0x%02x "
                       "within %.1f s: the glitch did not fire", (unsigned)e->byte, e->addr,
                       FS_GLITCH_FIRE_S);
            }
            ok = false;
            continue;
        }
        const uint64_t t_on = fs_t_on(e);
        const uint64_t w_end = e->t_end_ns + FS_CLEAR_NS;
        bool on[FS_DEVS] = { false, false, false, false };
        uint64_t premature = 0;
        for (size_t k = 0; k < n; k++) {
            const fs_line_t *l = &lines[k];
            if (l->t_ns < t_on || l->t_ns > w_end || l->t_ns < t_from || l->t_ns > t_to
                || l->what == FS_LINE_BOOT) {
                continue;
            }
            if (l->what == FS_LINE_FAULT) {
                on[l->dev] = true;
                if (l->dev == e->dev && e->report_ns < 0) {
                    e->report_ns = (int64_t)(l->t_ns - t_on);
                } else if (l->dev != e->dev) {
                    e->also |= (uint8_t)(1u << l->dev);
                }
            } else {
                on[l->dev] = false;
                if (l->dev == e->dev && e->report_ns >= 0) {
                    e->clear_ns = (int64_t)l->t_ns - (int64_t)e->t_end_ns;
                    if (strict && l->t_ns < e->t_end_ns && premature == 0) {
                        premature = l->t_ns;
                    }
                }
            }
        }
        if (!ok) {
            continue;   /* the figures of the rest, the first failure's reason */
        }
        if (e->required && (e->report_ns < 0 || (uint64_t)e->report_ns > FS_REPORT_NS)) {
            if (e->report_ns < 0) {
                fs_why(why, why_len, plan, i, "no @fault %s within %.0f ms of the start (none "
                       "at all before %.3f s)", fs_dev_name(e->dev), FS_REPORT_NS / 1e6,
                       (double)w_end / 1e9);
            } else {
                fs_why(why, why_len, plan, i, "no @fault %s within %.0f ms of the start (it "
                       "came after %.1f ms)", fs_dev_name(e->dev), FS_REPORT_NS / 1e6,
                       fs_ms(e->report_ns));
            }
            ok = false;
            continue;
        }
        if (premature != 0) {
            fs_why(why, why_len, plan, i, "@fault clear %s at %.3f s, while the fault lasted "
                   "(until %.3f s)", fs_dev_name(e->dev), (double)premature / 1e9,
                   (double)e->t_end_ns / 1e9);
            ok = false;
            continue;
        }
        for (int d = 0; d < FS_DEVS && ok; d++) {
            if (on[d]) {
                fs_why(why, why_len, plan, i, "no @fault clear %s within %.0f ms of the end "
                       "(%.3f s)", fs_dev_name((fs_dev_t)d), FS_CLEAR_NS / 1e6,
                       (double)e->t_end_ns / 1e9);
                ok = false;
            }
        }
    }
    return ok;
}

void fs_event_summary(const fs_plan_t *plan, int i, char *buf, size_t len)
{
    const fs_event_t *e = &plan->ev[i];
    char what[96];
    char rep[64];
    char clr[64];
    char also[64] = "";
    fs_event_describe(e, what, sizeof(what));
    const char *dev = e->dev != FS_DEV_NONE ? fs_dev_name(e->dev) : "-";
    if (e->report_ns >= 0) {
        snprintf(rep, sizeof(rep), "@fault %s +%.1f ms", dev, fs_ms(e->report_ns));
    } else {
        snprintf(rep, sizeof(rep), "@fault %s none%s", dev, e->required ? "" : " (not required)");
    }
    if (e->clear_ns != INT64_MIN) {
        snprintf(clr, sizeof(clr), "clear %+.1f ms after the end", fs_ms(e->clear_ns));
    } else {
        snprintf(clr, sizeof(clr), "clear -");
    }
    size_t used = 0;
    for (int d = 0; d < FS_DEVS; d++) {
        if (e->also & (1u << d)) {
            used += (size_t)snprintf(also + used, sizeof(also) - used, "%s%s",
                                     used == 0 ? "; also @fault " : ",", fs_dev_name((fs_dev_t)d));
        }
    }
    const char *how = "";
    if ((e->kind == FS_SDA_CLOCKS || (e->kind == FS_GLITCH && e->clocks != 0))
        && e->t_end_ns != 0) {
        how = e->released_by_clocks ? " (SDA released by SCL clocks)" : " (SDA released by "
              "its time-out)";
    }
    const uint64_t t_on = fs_t_on(e);
    snprintf(buf, len, "event %d/%d %s: start %.3f s, lasted %.1f ms%s; %s; %s%s", i + 1,
             plan->n, what, (double)t_on / 1e9,
             e->t_end_ns >= t_on ? (double)(e->t_end_ns - t_on) / 1e6 : 0.0, how, rep, clr,
             also);
}
