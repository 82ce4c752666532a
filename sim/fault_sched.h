/**
 * @file fault_sched.h
 * @brief Random I2C fault schedules for the simulated board (the `fault_schedule` step,
 * sim/SCENARIOS.md): the seeded draw of the events and the judgement of the firmware's
 * `@fault` reports against them. No simavr in here: the scenario executor applies the events
 * to the bus and the devices, fills in what happened, and hands the output lines over; the
 * host tests (test/test_fault_sched.c) drive both halves directly.
 *
 * What is judged (times are those of the end of each output line):
 * - every event the firmware can observe (a device unplugged, SDA held low, a NACK storm of
 *   at least 20 ms, a hold that the firmware's SCL clocks did not end) gets a `@fault <dev>`
 *   line within FS_REPORT_NS of its start (dev: imu, oled, i2c for SDA, the device addressed
 *   for a storm);
 * - within FS_CLEAR_NS of its end every device reported in its window has its
 *   `@fault clear <dev>` (a glitch needs no report, but one made must be cleared the same way);
 * - a device that cannot answer at all while the fault lasts is not cleared before its end;
 * - no `@fault` outside the windows [start, end + FS_CLEAR_NS] (a false report), no `@boot`.
 */
#ifndef FAULT_SCHED_H
#define FAULT_SCHED_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FS_MAX_EVENTS 6
#define FS_MIN_EVENTS 3
#define FS_REPORT_NS 100000000ull     /**< a report within 100 ms of the start */
#define FS_CLEAR_NS 1000000000ull     /**< the clear within 1 s of the end */
#define FS_STORM_SEEN_NS 20000000ull  /**< storms this long or longer must be reported */
#define FS_GAP_S 1.5                  /**< at least this between an end and the next start */
#define FS_LEAD_S 0.2                 /**< the first event not before this */
#define FS_TAIL_S 1.5                 /**< the last end at least this before the schedule's end */
#define FS_GLITCH_FIRE_S 0.5          /**< a glitch must find its transfer within this */
#define FS_MIN_SECONDS 14.0           /**< room for three events of the longest kind */

#define FS_ADDR_IMU 0x68u
#define FS_ADDR_OLED 0x3Cu

typedef enum {
    FS_IMU_ABSENT = 0,   /**< the IMU breakout unplugged, 0.05..3 s */
    FS_OLED_ABSENT,      /**< the display unplugged, 0.05..3 s */
    FS_SDA_STUCK,        /**< SDA held low for 5 ms..2 s whatever the firmware does */
    FS_SDA_CLOCKS,       /**< a slave mid-byte holds SDA until k SCL clocks, at most 5 ms..2 s */
    FS_STORM,            /**< a NACK storm at the IMU or the display, 0.05..1 s, p 0.7..1 */
    FS_GLITCH,           /**< the slave lets go at the k-th byte of a burst (maybe holding SDA) */
    FS_KINDS
} fs_kind_t;

typedef enum { FS_DEV_I2C = 0, FS_DEV_IMU, FS_DEV_MAG, FS_DEV_OLED, FS_DEVS, FS_DEV_NONE = -1 }
    fs_dev_t;

typedef struct {
    /* drawn */
    fs_kind_t kind;
    double at_s;             /**< start, seconds after the schedule's start */
    double dur_s;            /**< how long the executor keeps it (glitch: fire + hold time) */
    uint8_t addr;            /**< storm, glitch: 7-bit address */
    double p;                /**< storm: NACK probability */
    int clocks;              /**< sda_clocks: k; glitch: SDA held until k clocks, 0 = not held */
    uint32_t byte;           /**< glitch: the k-th data byte of the transfer */
    /* what happened (the executor's) */
    uint64_t t_start_ns;
    uint64_t t_end_ns;       /**< replug, storm end, SDA release, glitch (or its SDA release) */
    bool released_by_clocks; /**< SDA holds: the firmware's SCL clocks ended it */
    bool fired;              /**< glitch: it found its transfer */
    uint64_t t_fired_ns;
    /* judged */
    fs_dev_t dev;            /**< the device word expected in the report */
    bool required;           /**< a report within FS_REPORT_NS is required */
    int64_t report_ns;       /**< first `@fault <dev>` in the window after the start, -1 none */
    int64_t clear_ns;        /**< its last `@fault clear <dev>` in the window after the end
                                  (negative: before the end), INT64_MIN none */
    uint8_t also;            /**< bit per fs_dev_t: other devices reported in the window */
} fs_event_t;

typedef struct {
    uint32_t seed;
    double secs;
    int n;
    fs_event_t ev[FS_MAX_EVENTS];
} fs_plan_t;

/** One output line the judgement looks at. */
typedef struct {
    uint64_t t_ns;
    enum { FS_LINE_FAULT, FS_LINE_CLEAR, FS_LINE_BOOT } what;
    fs_dev_t dev;
} fs_line_t;

/**
 * @brief Draw a schedule of FS_MIN_EVENTS..FS_MAX_EVENTS events over @p secs seconds from
 * @p seed (the same seed, the same schedule). Kinds are drawn evenly among those the board
 * allows (no unplugging, storm or glitch at a device that is not fitted).
 * @return 0, or -1 with @p err set (too short, nothing to draw).
 */
int fs_plan_draw(fs_plan_t *plan, double secs, uint32_t seed, bool have_imu, bool have_oled,
                 char *err, size_t err_len);

/** @brief "imu absent 0.730 s", "sda_low 0.012 s clocks=4", "glitch 0x68 byte 13", ... */
void fs_event_describe(const fs_event_t *e, char *buf, size_t len);

/**
 * @brief Classify an output line.
 * @return 1 and @p out filled for `@fault <dev> ...`, `@fault clear <dev>` and `@boot ...`;
 *         0 for any other line; -1 for a `@fault` line with no known device (i2c imu mag oled)
 */
int fs_line_parse(const char *text, uint64_t t_ns, fs_line_t *out);

/**
 * @brief Judge the lines (in time order) against the executed plan; fills each event's
 * report_ns, clear_ns and also. Lines outside [t_from, t_to] are not looked at.
 * @return true when everything holds; false with the first failure in @p why
 */
bool fs_judge(fs_plan_t *plan, const fs_line_t *lines, size_t n, uint64_t t_from,
              uint64_t t_to, char *why, size_t why_len);

/** @brief One line of figures for event @p i after fs_judge(): kind, start, duration, report
 *  and clear latencies. */
void fs_event_summary(const fs_plan_t *plan, int i, char *buf, size_t len);

/** @brief "i2c", "imu", "mag", "oled". */
const char *fs_dev_name(fs_dev_t d);

#endif /* FAULT_SCHED_H */
