/**
 * @file test_fault_sched.c
 * @brief Host tests of the random fault schedules of the simulated board (sim/fault_sched.c):
 * the seeded draw against the issue's bounds, and the judgement of `@fault` lines against
 * executed events, with lines made up for each rule.
 */
#include <stdint.h>
#include <string.h>

#include "fault_sched.h"
#include "unit.h"

#define MS 1000000ull
#define S 1000000000ull
#define EPS_S 1e-9

/* the seeds of sim/tests/fault_schedule.scn */
#define SCN_SEEDS 24u

static fs_plan_t draw(uint32_t seed)
{
    fs_plan_t p;
    char err[200];
    CHECK(fs_plan_draw(&p, 20.0, seed, true, true, err, sizeof err) == 0);
    return p;
}

static void check_bounds(const fs_event_t *e)
{
    switch (e->kind) {
    case FS_IMU_ABSENT:
    case FS_OLED_ABSENT:
        CHECK(e->dur_s >= 0.05 && e->dur_s <= 3.0);
        break;
    case FS_SDA_STUCK:
        CHECK(e->dur_s >= 0.005 && e->dur_s <= 2.0);
        break;
    case FS_SDA_CLOCKS:
        CHECK(e->dur_s >= 0.005 && e->dur_s <= 2.0);
        CHECK(e->clocks >= 1 && e->clocks <= 9);
        break;
    case FS_STORM:
        CHECK(e->dur_s >= 0.05 && e->dur_s <= 1.0);
        CHECK(e->p >= 0.7 && e->p <= 1.0);
        CHECK(e->addr == FS_ADDR_IMU || e->addr == FS_ADDR_OLED);
        break;
    case FS_GLITCH:
        if (e->addr == FS_ADDR_IMU) {
            CHECK(e->byte >= 3u && e->byte <= 24u);
        } else {
            CHECK(e->addr == FS_ADDR_OLED);
            CHECK(e->byte >= 2u && e->byte <= 17u);
        }
        CHECK(e->clocks >= 0 && e->clocks <= 9);
        break;
    default:
        CHECK(!"unknown kind");
        break;
    }
}

static void test_fault_sched_draw_is_repeatable_spaced_and_within_the_issue_bounds(void)
{
    bool differ = false;
    fs_plan_t first = draw(0);
    for (uint32_t seed = 0; seed < 500u; seed++) {
        fs_plan_t a = draw(seed);
        fs_plan_t b = draw(seed);
        CHECK(memcmp(&a, &b, sizeof a) == 0);
        differ = differ || memcmp(&a.ev, &first.ev, sizeof a.ev) != 0;
        CHECK(a.n >= FS_MIN_EVENTS && a.n <= FS_MAX_EVENTS);
        CHECK(a.ev[0].at_s >= FS_LEAD_S - EPS_S);
        for (int i = 0; i < a.n; i++) {
            check_bounds(&a.ev[i]);
            if (i + 1 < a.n) {
                /* each recovery judged alone: 1.5 s from an end to the next start */
                CHECK(a.ev[i + 1].at_s >= a.ev[i].at_s + a.ev[i].dur_s + FS_GAP_S - EPS_S);
            }
        }
        CHECK(a.ev[a.n - 1].at_s + a.ev[a.n - 1].dur_s + FS_TAIL_S <= 20.0 + EPS_S);
    }
    CHECK(differ);
}

static void test_fault_sched_draw_of_the_test_seeds_covers_every_kind(void)
{
    int kinds[FS_KINDS] = { 0 };
    int storm_at[2] = { 0, 0 };
    int glitch_at[2] = { 0, 0 };
    int glitch_held = 0;
    int storm_partial = 0;
    int events = 0;
    for (uint32_t seed = 1; seed <= SCN_SEEDS; seed++) {
        fs_plan_t p = draw(seed);
        for (int i = 0; i < p.n; i++) {
            const fs_event_t *e = &p.ev[i];
            kinds[e->kind]++;
            events++;
            if (e->kind == FS_STORM) {
                storm_at[e->addr == FS_ADDR_IMU]++;
                storm_partial += e->p < 1.0;
            } else if (e->kind == FS_GLITCH) {
                glitch_at[e->addr == FS_ADDR_IMU]++;
                glitch_held += e->clocks != 0;
            }
        }
    }
    CHECK(events >= 20);
    for (int k = 0; k < FS_KINDS; k++) {
        CHECK(kinds[k] >= 2);
    }
    CHECK(storm_at[0] >= 1 && storm_at[1] >= 1);
    CHECK(glitch_at[0] >= 1 && glitch_at[1] >= 1);
    CHECK(glitch_held >= 1 && glitch_held < kinds[FS_GLITCH]);
    CHECK(storm_partial >= 1 && storm_partial < kinds[FS_STORM]);
}

static void test_fault_sched_draw_leaves_out_devices_not_fitted(void)
{
    char err[200];
    for (uint32_t seed = 0; seed < 200u; seed++) {
        fs_plan_t p;
        CHECK(fs_plan_draw(&p, 20.0, seed, true, false, err, sizeof err) == 0);
        for (int i = 0; i < p.n; i++) {
            CHECK(p.ev[i].kind != FS_OLED_ABSENT);
            CHECK(!((p.ev[i].kind == FS_STORM || p.ev[i].kind == FS_GLITCH)
                    && p.ev[i].addr == FS_ADDR_OLED));
        }
        CHECK(fs_plan_draw(&p, 20.0, seed, false, true, err, sizeof err) == 0);
        for (int i = 0; i < p.n; i++) {
            CHECK(p.ev[i].kind != FS_IMU_ABSENT);
            CHECK(!((p.ev[i].kind == FS_STORM || p.ev[i].kind == FS_GLITCH)
                    && p.ev[i].addr == FS_ADDR_IMU));
        }
    }
}

static void test_fault_sched_draw_refuses_a_schedule_too_short(void)
{
    fs_plan_t p;
    char err[200] = "";
    CHECK(fs_plan_draw(&p, FS_MIN_SECONDS - 0.5, 1u, true, true, err, sizeof err) != 0);
    CHECK(strstr(err, "at least") != NULL);
    CHECK(fs_plan_draw(&p, FS_MIN_SECONDS, 1u, true, true, err, sizeof err) == 0);
}

static void test_fault_sched_line_parse_knows_faults_clears_and_boots(void)
{
    fs_line_t l;
    CHECK(fs_line_parse("@fault imu no-answer", 5u, &l) == 1);
    CHECK(l.what == FS_LINE_FAULT && l.dev == FS_DEV_IMU && l.t_ns == 5u);
    CHECK(fs_line_parse("@fault i2c sda-low", 0u, &l) == 1);
    CHECK(l.what == FS_LINE_FAULT && l.dev == FS_DEV_I2C);
    CHECK(fs_line_parse("@fault mag", 0u, &l) == 1);
    CHECK(l.what == FS_LINE_FAULT && l.dev == FS_DEV_MAG);
    CHECK(fs_line_parse("@fault clear oled", 0u, &l) == 1);
    CHECK(l.what == FS_LINE_CLEAR && l.dev == FS_DEV_OLED);
    CHECK(fs_line_parse("@boot fw=0.1.0 imu=mpu9250", 0u, &l) == 1);
    CHECK(l.what == FS_LINE_BOOT);
    CHECK(fs_line_parse("@fault clear oled now", 0u, &l) == -1);
    CHECK(fs_line_parse("@fault disk full", 0u, &l) == -1);
    CHECK(fs_line_parse("@fault imux stopped", 0u, &l) == -1);
    CHECK(fs_line_parse("@cal gyro done", 0u, &l) == 0);
    CHECK(fs_line_parse("@bootloader", 0u, &l) == 0);
    CHECK(fs_line_parse("roll:1.00,pitch:2.00", 0u, &l) == 0);
    CHECK(fs_line_parse("# @fault imu", 0u, &l) == 0);
}

/* ------------------------------------------------------------------ the judgement */

static fs_plan_t g_plan;
static fs_line_t g_lines[32];
static size_t g_n;
static char g_why[600];

/* one event of @p kind, applied at 2 s, over after @p dur_ms */
static fs_event_t *plan_one(fs_kind_t kind, double dur_ms)
{
    memset(&g_plan, 0, sizeof g_plan);
    g_plan.seed = 7u;
    g_plan.secs = 20.0;
    g_plan.n = 1;
    fs_event_t *e = &g_plan.ev[0];
    e->kind = kind;
    e->dur_s = dur_ms / 1e3;
    e->t_start_ns = 2u * S;
    e->t_end_ns = e->t_start_ns + (uint64_t)(dur_ms * 1e6);
    e->p = 1.0;
    e->addr = FS_ADDR_IMU;
    g_n = 0;
    return e;
}

static void line(fs_dev_t dev, bool clear, uint64_t t_ns)
{
    g_lines[g_n].t_ns = t_ns;
    g_lines[g_n].what = clear ? FS_LINE_CLEAR : FS_LINE_FAULT;
    g_lines[g_n].dev = dev;
    g_n++;
}

static bool judge(void)
{
    return fs_judge(&g_plan, g_lines, g_n, 0u, 30u * S, g_why, sizeof g_why);
}

static void test_fault_sched_judge_passes_a_report_and_a_clear_in_time(void)
{
    fs_event_t *e = plan_one(FS_IMU_ABSENT, 500.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 50u * MS);
    CHECK(judge());
    CHECK_EQ_INT(e->report_ns, 5 * (int64_t)MS);
    CHECK_EQ_INT(e->clear_ns, 50 * (int64_t)MS);
    char sum[400];
    fs_event_summary(&g_plan, 0, sum, sizeof sum);
    CHECK(strstr(sum, "@fault imu +5.0 ms") != NULL);
    CHECK(strstr(sum, "clear +50.0 ms") != NULL);
}

static void test_fault_sched_judge_fails_a_report_later_than_100_ms(void)
{
    fs_event_t *e = plan_one(FS_OLED_ABSENT, 800.0);
    line(FS_DEV_OLED, false, e->t_start_ns + 101u * MS);
    line(FS_DEV_OLED, true, e->t_end_ns + 10u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault oled within 100 ms") != NULL);
    CHECK(strstr(g_why, "after 101.0 ms") != NULL);
    plan_one(FS_OLED_ABSENT, 800.0);
    CHECK(!judge());
    CHECK(strstr(g_why, "none at all") != NULL);
}

static void test_fault_sched_judge_fails_the_wrong_device(void)
{
    fs_event_t *e = plan_one(FS_SDA_STUCK, 300.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 10u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault i2c") != NULL);
}

static void test_fault_sched_judge_fails_a_clear_later_than_1_s_or_none(void)
{
    fs_event_t *e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 1001u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault clear imu within 1000 ms") != NULL);
    e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault clear imu") != NULL);
}

static void test_fault_sched_judge_fails_a_clear_while_the_device_is_gone(void)
{
    fs_event_t *e = plan_one(FS_IMU_ABSENT, 900.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_start_ns + 400u * MS);
    line(FS_DEV_IMU, false, e->t_start_ns + 420u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "while the fault lasted") != NULL);
    /* a storm that lets some bytes through may come and go while it lasts */
    e = plan_one(FS_STORM, 900.0);
    e->p = 0.8;
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_start_ns + 400u * MS);
    line(FS_DEV_IMU, false, e->t_start_ns + 420u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    CHECK(judge());
    CHECK_EQ_INT(e->clear_ns, 20 * (int64_t)MS);
}

static void test_fault_sched_judge_fails_a_false_report_and_a_reset(void)
{
    fs_event_t *e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    line(FS_DEV_MAG, false, e->t_end_ns + 1100u * MS);   /* after the window */
    line(FS_DEV_MAG, true, e->t_end_ns + 1200u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "false report") != NULL);
    e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_MAG, false, e->t_start_ns - 10u * MS);   /* before it */
    CHECK(!judge());
    CHECK(strstr(g_why, "false report") != NULL);
    e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    g_lines[g_n].t_ns = e->t_end_ns + 30u * MS;
    g_lines[g_n].what = FS_LINE_BOOT;
    g_lines[g_n].dev = FS_DEV_NONE;
    g_n++;
    CHECK(!judge());
    CHECK(strstr(g_why, "@boot") != NULL);
    /* lines before the schedule began are not its business */
    e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    CHECK(fs_judge(&g_plan, g_lines, g_n, 0u, 30u * S, g_why, sizeof g_why));
    g_lines[g_n].t_ns = 1u * S;
    g_lines[g_n].what = FS_LINE_BOOT;
    g_lines[g_n].dev = FS_DEV_NONE;
    g_n++;
    CHECK(fs_judge(&g_plan, g_lines, g_n, 1u * S + 1u, 30u * S, g_why, sizeof g_why));
}

static void test_fault_sched_judge_wants_other_devices_cleared_too(void)
{
    fs_event_t *e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_MAG, false, e->t_start_ns + 6u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    line(FS_DEV_MAG, true, e->t_end_ns + 30u * MS);
    CHECK(judge());
    CHECK(e->also == (1u << FS_DEV_MAG));
    e = plan_one(FS_IMU_ABSENT, 200.0);
    line(FS_DEV_IMU, false, e->t_start_ns + 5u * MS);
    line(FS_DEV_MAG, false, e->t_start_ns + 6u * MS);
    line(FS_DEV_IMU, true, e->t_end_ns + 20u * MS);
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault clear mag") != NULL);
}

static void test_fault_sched_judge_needs_no_report_of_what_the_firmware_cleared_itself(void)
{
    /* a mid-byte hold that the firmware's bus clear released at once */
    fs_event_t *e = plan_one(FS_SDA_CLOCKS, 0.2);
    e->released_by_clocks = true;
    CHECK(judge());
    /* the same hold outliving the bus clear is a stuck bus */
    e = plan_one(FS_SDA_CLOCKS, 300.0);
    e->released_by_clocks = false;
    CHECK(!judge());
    CHECK(strstr(g_why, "no @fault i2c") != NULL);
    /* a glitch: none needed, but one made must be cleared */
    e = plan_one(FS_GLITCH, 0.0);
    e->fired = true;
    e->t_fired_ns = e->t_start_ns + 3u * MS;
    e->t_end_ns = e->t_fired_ns;
    CHECK(judge());
    line(FS_DEV_IMU, false, e->t_fired_ns + 1u * MS);
    CHECK(!judge());
    line(FS_DEV_IMU, true, e->t_fired_ns + 9u * MS);
    CHECK(judge());
    CHECK_EQ_INT(e->report_ns, 1 * (int64_t)MS);
    /* a storm shorter than 20 ms need not be seen */
    plan_one(FS_STORM, 19.0);
    CHECK(judge());
    plan_one(FS_STORM, 20.0);
    CHECK(!judge());
}

static void test_fault_sched_judge_fails_a_glitch_that_never_fired(void)
{
    fs_event_t *e = plan_one(FS_GLITCH, 500.0);
    e->byte = 13u;
    e->fired = false;
    CHECK(!judge());
    CHECK(strstr(g_why, "did not fire") != NULL);
}

int main(void)
{
    RUN(test_fault_sched_draw_is_repeatable_spaced_and_within_the_issue_bounds);
    RUN(test_fault_sched_draw_of_the_test_seeds_covers_every_kind);
    RUN(test_fault_sched_draw_leaves_out_devices_not_fitted);
    RUN(test_fault_sched_draw_refuses_a_schedule_too_short);
    RUN(test_fault_sched_line_parse_knows_faults_clears_and_boots);
    RUN(test_fault_sched_judge_passes_a_report_and_a_clear_in_time);
    RUN(test_fault_sched_judge_fails_a_report_later_than_100_ms);
    RUN(test_fault_sched_judge_fails_the_wrong_device);
    RUN(test_fault_sched_judge_fails_a_clear_later_than_1_s_or_none);
    RUN(test_fault_sched_judge_fails_a_clear_while_the_device_is_gone);
    RUN(test_fault_sched_judge_fails_a_false_report_and_a_reset);
    RUN(test_fault_sched_judge_wants_other_devices_cleared_too);
    RUN(test_fault_sched_judge_needs_no_report_of_what_the_firmware_cleared_itself);
    RUN(test_fault_sched_judge_fails_a_glitch_that_never_fired);
    return unit_summary();
}
