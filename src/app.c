/**
 * @file app.c
 * @brief Commands, boot report and data records (PROTOCOL.md).
 */
#include <math.h>
#include <stdint.h>
#include <stddef.h>
#include <string.h>
#include "app.h"
#include "cmd_parse.h"
#include "fvm.h"
#include "imu_units.h"
#include "pgm.h"
#include "profile.h"
#include "sensor_angles.h"
#include "term.h"
#include "status.h"

#ifndef FW_VERSION
#define FW_VERSION "0.0.0"
#endif

/* The command words (app_run_line) in one flash list; stream, rate, decl and cal are also keys
 * of info and @boot: W_* point into the list (each word stored once). */
#define CMDW_HELP "help\0"
#define CMDW_INFO "info\0"
#define CMDW_STREAM "stream\0"
#define CMDW_RATE_DECL_GYRO "rate\0decl\0gyro\0"
#define CMDW_CAL "cal\0"
static const char COMMANDS[] PROGMEM =
    CMDW_HELP CMDW_INFO CMDW_STREAM CMDW_RATE_DECL_GYRO CMDW_CAL;
#define COMMAND_COUNT 7u
#define W_INFO (COMMANDS + sizeof(CMDW_HELP) - 1u)
#define W_STREAM (W_INFO + sizeof(CMDW_INFO) - 1u)
#define W_RATE (W_STREAM + sizeof(CMDW_STREAM) - 1u)
#define W_DECL (W_RATE + sizeof("rate"))
#define W_CAL (W_STREAM + sizeof(CMDW_STREAM CMDW_RATE_DECL_GYRO) - 1u)

/* cal's second words; its first four start procedures */
#define CALW_GYRO_ACCEL "gyro\0accel\0"
static const char CAL_WORDS[] PROGMEM = CALW_GYRO_ACCEL "mag\0all\0abort\0show\0clear\0";
#define W_MAG (CAL_WORDS + sizeof(CALW_GYRO_ACCEL) - 1u)
#define CAL_ALL 3u
#define CAL_ABORT 4u
#define CAL_SHOW 5u
#define CAL_CLEAR 6u

/* gyro reset: also the command's usage and reply; its second word is also @boot's key reset and the
 * list of gyro's one word (ended by an empty word) */
static const char USAGE_GYRO[] PROGMEM = "gyro reset\0";
#define W_RESET (USAGE_GYRO + 5)

static const char STREAM_USAGE[] PROGMEM = "stream angles|sensors|cal|raw|motioncal|off";
static const char STREAM_NAMES[] PROGMEM = "off\0angles\0sensors\0cal\0raw\0motioncal\0";
#define STREAM_COUNT 6u

/* cal=... by cal_status_t; its first word is also mag=none */
static const char CAL_NAMES[] PROGMEM = "none\0loaded\0invalid\0";

const char *app_cal_name_P(cal_status_t cal)
{
    return cmd_list_word_P(CAL_NAMES, (uint8_t)cal);
}

const char *app_mag_name_P(bool fitted)
{
    return fitted ? PSTR("ak8963") : CAL_NAMES;
}

/* A flash string and the end of the line. */
static NOINLINE void line_P(const char *text_P)
{
    term_puts_P(text_P);
    term_eol();
}

/* A head and a text in flash, and the end of the line. The error lines ("! <code> <text>")
 * with a fixed text are stored whole and printed by line_P(); this joins a shared head. */
static NOINLINE void line2_P(const char *head_P, const char *text_P)
{
    term_puts_P(head_P);
    line_P(text_P);
}

static const char BAD_PACKET[] PROGMEM = "! bad-packet ";

static NOINLINE void bad_argument(const char *text_P)
{
    line2_P(PSTR("! bad-argument "), text_P);
}

static cal_status_t status_of(cal_store_status_t st, const calib_t *c)
{
    if (st == CAL_STORE_INVALID) {
        return CAL_INVALID;
    }
    /* a record holding only the declination is no calibration */
    return (st == CAL_STORE_LOADED && c->flags != 0u) ? CAL_LOADED : CAL_NONE;
}

/* rec_n, rec_mag_n and rec[]: one run of app_t (see app.h) */
static NOINLINE void rec_clear(app_t *app)
{
    memset(&app->rec_n, 0, offsetof(app_t, rec) + sizeof app->rec - offsetof(app_t, rec_n));
}

/* The prediction's half angle is (sum of APP_PREDICT_N raw samples) * k + o per body axis: the
 * gyro's scale and chip-to-body signs, the calibrated bias, pi / 180 and half the sample
 * period folded into one multiply-add (recomputed after every correction, so a new
 * calibration takes effect). */
static void gyro_constants(app_t *app)
{
    static const int16_t ONES[3] = { 1, 1, 1 };
    const float half = 0.5f * 0.01745329252f / (float)APP_SAMPLE_HZ;
    imu_gyro_body_dps(ONES, app->dev->cfg.gyro_fs, app->gyr_k);
    for (uint8_t i = 0u; i < 3u; i++) {
        app->gyr_k[i] *= half;
        /* (the sign on the constant: the same product, bit for bit) */
        app->gyr_o[i] = app->calib.gyro_bias_dps[i] * (-half * (float)APP_PREDICT_N);
    }
}

/* app_init()'s memset leaves the calibration procedure idle */
typedef char calp_idle_is_zero[(CALP_IDLE == 0) ? 1 : -1];

void app_init(app_t *app, const mpu9250_t *dev, const nvm_if_t *nvm)
{
    /* everything not set below starts at zero: no samples, windows, sums or records yet. The
     * zeros are also all that line_reader_init() (empty line, no \r, not too long),
     * calp_init() (its own memset; CALP_IDLE is 0) and motioncal_init() (n = 0) would write:
     * they are not called. */
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    memset(app, 0, sizeof *app);
    a->dev = dev;
    a->mag_fitted = dev->has_mag;
    a->nvm = nvm;
    a->cal = status_of(cal_store_load(nvm, &app->calib), &app->calib);
    a->stream = STREAM_ANGLES;
    a->rate_hz = APP_RATE_DEFAULT_HZ;
    fusion_init(&app->fus);
    gyro_constants(app);
    /* no reading at the end of a range, no overflow: both long ago */
    a->saturated_ms = a->overflow_ms = (uint32_t)0u - 2u * APP_FAULT_HOLD_MS;
}

/* A fault's verdict: it ends while its condition is off; while the condition is on, it is
 * raised if alive (a data check: the other sensor's data shows that the board's is alive);
 * neither: it stays as it is. */
static NOINLINE void judge(app_t *app, fault_dev_t dev, fault_reason_t why, bool on, bool alive)
{
    if (!on) {
        fault_end(&app->fault, dev, why);
    } else if (alive) {
        fault_raise(&app->fault, dev, why);
    }
}

void app_sensors_restarted(app_t *app)
{
    app_t *a = app;
    OPAQUE(a);
    const bool had_mag = a->mag_fitted;
    const bool mag = app->dev->has_mag;
    a->mag_fitted = mag;
    /* a magnetometer that answers again ends its fault; one that stopped answering has it */
    judge(app, FAULT_MAG, FAULT_NO_ANSWER, !mag, had_mag);
    /* the windows, the prediction's sums and the record's, from the next sample on: the
     * flags, counts and sums from have_sample to the end of win[] (app.h) */
    memset(&a->have_sample, 0,
           offsetof(app_t, win) + sizeof app->win - offsetof(app_t, have_sample));
    fusion_reset(&app->fus);
    a->imu_changed_ms = a->mag_changed_ms = a->last_ms;
}

/* " <key>=" and (key_P) a value in flash: the keys of info and @boot */
static NOINLINE void key(const char *key_P)
{
    term_putc(' ');
    term_puts_P(key_P);
    term_putc('=');
}

static NOINLINE void key_P(const char *key_P, const char *value_P)
{
    key(key_P);
    term_puts_P(value_P);
}

/* "<event> fw=... imu=... mag=... cal=...": shared by @boot and info */
static void identity(const app_t *app, const char *event_P)
{
    term_puts_P(event_P);
    term_puts_P(PSTR(" fw=" FW_VERSION));
    key_P(FAULT_NAME_IMU_P, mpu9250_imu_name_P(app->dev->imu));
    key_P(W_MAG, app_mag_name_P(app->mag_fitted));
    key_P(W_CAL, app_cal_name_P(app->cal));
}

void app_report_boot(const app_t *app, const char *reset_P)
{
    identity(app, PSTR("@boot"));
    key_P(W_RESET, reset_P);
    term_eol();
}

/* three lines; the second is the stream usage (the same words as its bad-argument message):
 * the line ends around it are in the two texts */
static void cmd_help(void)
{
    term_puts_P(PSTR("# help info rate decl gyro reset\r\n# "));
    line2_P(STREAM_USAGE, PSTR("\r\n# cal gyro|accel|mag|all|abort|show|clear"));
}

static void cmd_info(const app_t *app)
{
    identity(app, PSTR("= info"));
    key(W_DECL);
    term_fixed(app->calib.decl_deg, 2u);
    key_P(W_STREAM, cmd_list_word_P(STREAM_NAMES, (uint8_t)app->stream));
    key(W_RATE);
    term_u32(app->rate_hz);
    term_eol();
}

/* `! no-imu` / `! no-mag` (and true) when a sensor the command needs is not fitted. */
static NOINLINE bool missing(const app_t *app, bool mag)
{
    if (app->dev->imu == IMU_NONE) {
        line_P(PSTR("! no-imu no IMU"));
        return true;
    }
    if (mag && !app->mag_fitted) {
        line_P(PSTR("! no-mag no magnetometer"));
        return true;
    }
    return false;
}

/* The handlers of one-argument commands return false for a bad argument (app_run_line then
 * prints the command's usage). */
static bool cmd_stream(app_t *app, char **argv)
{
    const uint8_t i = cmd_word_index(STREAM_NAMES, argv[1]);
    if (i >= STREAM_COUNT) {
        return false;
    }
    if (i == (uint8_t)STREAM_OFF || !missing(app, false)) {
        app->stream = (stream_t)i;
        line2_P(PSTR("= stream "), cmd_list_word_P(STREAM_NAMES, i));
    }
    return true;
}

static bool cmd_rate(app_t *app, char **argv)
{
    uint8_t hz;   /* (set when the parse succeeds) */
    if (!cmd_parse_u8(argv[1], APP_RATE_MIN_HZ, APP_RATE_MAX_HZ, &hz)) {
        return false;
    }
    app->rate_hz = hz;
    term_puts_P(PSTR("= rate "));
    term_u32((uint32_t)hz);
    term_eol();
    return true;
}

/* Commands that store something wait for a running calibration: `! busy`. */
static bool busy(app_t *app)
{
    if (calp_is_running(&app->calp)) {
        line_P(PSTR("! busy calibrating (cal abort stops it)"));
        return true;
    }
    return false;
}

/* A copy of the calibration in force to change and save(), in the procedures' work area (idle
 * when nothing runs; save() uses only its first 124 bytes): no 117 bytes of stack. NULL (and
 * `! busy`) while a procedure runs. */
static NOINLINE calib_t *draft(app_t *app)
{
    if (busy(app)) {
        return 0;
    }
    calib_t *next = calp_result(&app->calp);
    *next = app->calib;
    return next;
}

/* Store a new calibration record and put it in force with the status @p st (cal=...); false
 * (and a message) if refused. */
static bool save(app_t *app, const calib_t *next, cal_status_t st)
{
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    /* the calibration work area is idle whenever something is saved: calibrating refuses the
     * other commands, and a finished procedure hands its area over before the next begins */
    cal_store_buf_t *scratch = (cal_store_buf_t *)calp_scratch(&app->calp);
    if (scratch == 0 || cal_store_save_with(a->nvm, next, scratch) != STATUS_OK) {
        bad_argument(PSTR("implausible value: not stored"));
        return false;
    }
    /* A new sensor calibration (anything before the declination) makes the old estimates
     * wrong by a constant the filter would take many seconds to find (a tilt or heading error
     * above its rejection limits is even held off for its 10 s recovery): start both over
     * from the calibrated sensors (the fast start, under 2 s). */
    if (memcmp(next, &app->calib, offsetof(calib_t, decl_deg)) != 0) {
        fusion_reset(&app->fus);
        a->gyr_started = false;
    }
    app->calib = *next;
    a->cal = st;
    return true;
}

/* save() of a new magnetometer calibration */
static NOINLINE bool save_mag(app_t *app, calib_t *next)
{
    next->flags |= CALIB_HAS_MAG;
    return save(app, next, CAL_LOADED);
}

static void floats(const float *v, uint8_t n, uint8_t decimals)
{
    for (uint8_t i = 0u; i < n; i++) {
        if (i > 0u) {
            term_putc(',');
        }
        term_fixed(v[i], decimals);
    }
}

/* The lines of `cal show` after its status: per step a label, calib_t's floats from its byte
 * `first` (its floats are one array: cal_store.c checks the layout), and how the step ends (a
 * source and the end of the line, the end of the line, or nothing). The last is also decl's
 * answer. */
#define SHOW_EOL 0x80u
typedef struct {
    const char *label_P;
    uint8_t first;
    uint8_t n;
    uint8_t decimals;
    uint8_t end;
} show_step_t;

static const char SHOW_GYRO[] PROGMEM = "= cal gyro bias=";
static const char SHOW_ACCEL[] PROGMEM = "= cal accel offset=";
static const char SHOW_MATRIX[] PROGMEM = " matrix=";
static const char SHOW_MAG[] PROGMEM = "= cal mag offset=";
static const char SHOW_FIELD[] PROGMEM = " field=";
static const char SHOW_DECL[] PROGMEM = "= decl ";
#define CF(m) ((uint8_t)(offsetof(calib_t, m) / sizeof(float)))
#define CB(m) ((uint8_t)offsetof(calib_t, m))
static const show_step_t SHOW[] PROGMEM = {
    { SHOW_GYRO, CB(gyro_bias_dps), 3u, 3u, CALIB_HAS_GYRO },
    { SHOW_ACCEL, CB(accel_offset_mps2), 3u, 4u, 0u },
    { SHOW_MATRIX, CB(accel_m), 9u, 4u, CALIB_HAS_ACCEL },
    { SHOW_MAG, CB(mag_offset_ut), 3u, 3u, 0u },
    { SHOW_MATRIX, CB(mag_m), 9u, 4u, 0u },
    { SHOW_FIELD, CB(mag_field_ut), 1u, 2u, CALIB_HAS_MAG },
    { SHOW_DECL, CB(decl_deg), 1u, 2u, SHOW_EOL },
};
#define SHOW_STEPS 7u
#define SHOW_DECL_STEP 6u

static NOINLINE void show(const calib_t *c, uint8_t step)
{
    for (; step < SHOW_STEPS; step++) {
        show_step_t s;
        memcpy_P(&s, &SHOW[step], sizeof s);
        term_puts_P(s.label_P);
        floats((const float *)(const void *)((const uint8_t *)c + s.first), s.n, s.decimals);
        if (s.end != 0u) {
            if (s.end != SHOW_EOL) {
                term_puts_P(PSTR(" source="));
                term_puts_P((c->flags & s.end) ? PSTR("measured") : PSTR("default"));
            }
            term_eol();
        }
    }
}

static void cmd_cal_show(const app_t *app)
{
    line2_P(PSTR("= cal status="), app_cal_name_P(app->cal));
    show(&app->calib, 0u);
}

/* the words after cal mag set; the end of the first, "set", with the rest is a list whose
 * first word is "set" (cmd_cal) */
static const char WHICH[] PROGMEM = "offset\0row1\0row2\0row3\0";
#define W_SET (WHICH + 3)

/* cal mag set offset|row1|row2|row3 <a> <b> <c>: results of MagMaster, Magneto, MotionCal ...
 * entered by hand, body frame, uT; calibrated = M (raw - offset). Each line is stored at once. */
static void cmd_cal_mag_set(app_t *app, calib_t *next, char **argv)
{
    const uint8_t which = cmd_word_index(WHICH, argv[3]);
    /* offset, then the rows: 12 floats one after the other */
    float *dst = (float *)(void *)next + CF(mag_offset_ut) + 3u * which;
    uint8_t i = 0u;
    if (which < 4u) {
        while (i < 3u && cmd_parse_float(argv[4u + i], 1000.0f, &dst[i])) {
            i++;
        }
    }
    if (i != 3u) {
        bad_argument(PSTR("offset|row1|row2|row3 a b c"));
        return;
    }
    if (save_mag(app, next)) {
        term_puts_P(PSTR("= cal mag "));
        term_puts_P(cmd_list_word_P(WHICH, which));
        term_putc(' ');
        floats(dst, 3u, 4u);
        term_eol();
    }
}

/* false for words that are no cal command (after the busy check: `! busy` first) */
static bool cmd_cal(app_t *app, uint8_t argc, char **argv)
{
    const uint8_t w = (argc >= 2u) ? cmd_word_index(CAL_WORDS, argv[1]) : 0xFFu;
    /* a second word alone: the word; "mag set a b c d": 2; else none */
    const uint8_t what = (argc == 2u) ? w : 0xFFu;
    if (what == CAL_ABORT) {
        if (!calp_is_running(&app->calp)) {
            bad_argument(PSTR("nothing running"));
        } else {
            calp_abort(&app->calp);
        }
        return true;
    }
    /* the busy check for the rest, and the copy that mag set and clear change (harmless for
     * the others: a procedure starts over in the work area) */
    calib_t *next = draft(app);
    if (next == 0) {
        return true;
    }
    if (what <= CAL_ALL) {
        if (!missing(app, what >= 2u)) {
            calp_start(&app->calp, (calp_sensor_t)(what + 1u), what == CAL_ALL, app->dev->asa,
                       app->last_ms);
        }
    } else if (argc == 7u && w == 2u && cmd_word_index(W_SET, argv[2]) == 0u) {
        cmd_cal_mag_set(app, next, argv);
    } else if (what == CAL_SHOW) {
        cmd_cal_show(app);
    } else if (what == CAL_CLEAR) {
        /* the declination is a setting, not a calibration: the one in force (in the copy)
         * stays */
        const float decl_deg = next->decl_deg;
        calib_identity(next);
        next->decl_deg = decl_deg;
        if (save(app, next, CAL_NONE)) {
            line_P(PSTR("= cal cleared"));
        }
    } else {
        return false;
    }
    return true;
}

static bool cmd_decl(app_t *app, char **argv)
{
    float deg;   /* (set when the parse succeeds) */
    if (!cmd_parse_float(argv[1], 180.0f, &deg)) {
        return false;
    }
    calib_t *next = draft(app);
    if (next != 0) {
        next->decl_deg = deg;
        if (save(app, next, app->cal)) {   /* a setting: the status stays */
            show(&app->calib, SHOW_DECL_STEP);
        }
    }
    return true;
}

/* gyro reset: the gyro-only angles of the sensors stream start again from where the
 * accelerometer and the compass say the board is (the paper's drift experiment, figs. 10-11,
 * can be repeated without a reset of the board). Beyond PROTOCOL.md's required set. */
static bool cmd_gyro(app_t *app, char **argv)
{
    if (cmd_word_index(W_RESET, argv[1]) != 0u) {
        return false;
    }
    if (!missing(app, false)) {
        app->gyr_started = false;
        line2_P(PSTR("= "), USAGE_GYRO);   /* "= gyro reset" */
    }
    return true;
}

/* per command: the words it takes (0: its handler checks them) and its usage */
static const uint8_t COMMAND_ARGC[COMMAND_COUNT] PROGMEM = { 0u, 1u, 2u, 2u, 2u, 2u, 0u };
static const char USAGE_RATE[] PROGMEM = "rate 1..100";
static const char USAGE_DECL[] PROGMEM = "decl -180..180";
static const char USAGE_CAL[] PROGMEM = "see help";
static const char *const COMMAND_USAGE[COMMAND_COUNT] PROGMEM = {
    0, W_INFO, STREAM_USAGE, USAGE_RATE, USAGE_DECL, USAGE_GYRO, USAGE_CAL
};

NOINLINE void app_run_line(app_t *app, char *line)
{
    char *argv[CMD_MAX_WORDS];
    const uint8_t argc = cmd_split(line, argv);
    if (argc == 0u) {
        return;  /* empty lines are ignored */
    }
    if (argc > CMD_MAX_WORDS) {
        bad_argument(PSTR("too many words"));
        return;
    }
#ifdef MARG_TEST_HANG
    /* Test build only (build/avr-hang, test/scripts/test_sim_wdt.sh): "hang" stops the program
     * in an endless loop with interrupts on (the timer, UART and TWI interrupts go on, none
     * feeds the watchdog), "hang cli" with them off; either way the watchdog must reset the
     * chip and the next @boot say reset=wdt. Not in the normal image. The line below is sent
     * by the UART's interrupt while the loop spins: with interrupts off only its first byte. */
    if (cmd_word_index(PSTR("hang\0"), argv[0]) == 0u) {
        line_P(PSTR("# hang"));
        if (argc == 2u && cmd_word_index(PSTR("cli\0"), argv[1]) == 0u) {
#if defined(__AVR__)
            __asm__ __volatile__("cli" ::: "memory");
#endif
        }
        for (;;) {
            __asm__ __volatile__("" ::: "memory");
        }
    }
#endif
    const uint8_t cmd = cmd_word_index(COMMANDS, argv[0]);
    if (cmd >= COMMAND_COUNT) {
        line_P(PSTR("! unknown-command type 'help' for the list"));
        return;
    }
    const uint8_t want = PGM_READ_U8(&COMMAND_ARGC[cmd]);
    bool ok = false;
    if (want == 0u || argc == want) {
        ok = true;
        switch (cmd) {
        case 0u:
            cmd_help();
            break;
        case 1u:
            cmd_info(app);
            break;
        case 2u:
            ok = cmd_stream(app, argv);
            break;
        case 3u:
            ok = cmd_rate(app, argv);
            break;
        case 4u:
            ok = cmd_decl(app, argv);
            break;
        case 5u:
            ok = cmd_gyro(app, argv);
            break;
        default:
            ok = cmd_cal(app, argc, argv);
            break;
        }
    }
    if (!ok) {
        bad_argument((const char *)PGM_READ_PTR(&COMMAND_USAGE[cmd]));
    }
}

static void feed_line(app_t *app, uint8_t byte)
{
    switch (line_reader_feed(&app->line, byte)) {
    case LINE_READY:
        app_run_line(app, app->line.buf);
        break;
    case LINE_TOO_LONG:
        line_P(PSTR("! line-too-long max 63 characters: ignored"));
        break;
    default:
        break;
    }
}

/* The duration of n samples, s (one copy of the conversion and the division). */
static NOINLINE float seconds(uint8_t n)
{
    return (float)n / (float)APP_SAMPLE_HZ;
}

/* Gyro-only angles: the Euler-angle rates of eq. 11-12 integrated at 100 Hz from the mean body
 * rate of a window (the trigonometry at 1 kHz would take a third of the CPU). Near pitch +-90
 * the rates blow up: that is the failure of this estimate the paper shows. */
/* The window's turn as half angles, per body axis h_i = (w_i * pi / 360) * dt (the products
 * of the C expression, in its order); bank a: gyro_dps, bank b: h[0..2], dt */
enum { GI_H = FVM_SPLIT, GI_DT = FVM_SPLIT + 3u };
#define GI_AXIS(i) (i), FVM_K_HALF_RAD, FVM_MUL, GI_DT, FVM_MUL, FVM_ST(GI_H + (i))
static const uint8_t P_GYRO_HALF[] PROGMEM = { GI_AXIS(0u), GI_AXIS(1u), GI_AXIS(2u), FVM_END };

/* The gyro alone (paper eqs. 11-12, angle += rate dt), integrated as a rotation: the window's
 * mean rate turns a quaternion of its own, so the three angles stay consistent through any
 * motion and through pitch +-90 (per-axis sums of eq. 12 hold only for small angles). */
static void gyro_integrate(app_t *app, float dt)
{
    float h[4];
    h[3] = dt;
    (void)fvm_run(P_GYRO_HALF, app->gyro_dps, h);
    quat_turn(app->gyr_q, h);
    if (!quat_normalise(app->gyr_q)) {
        app->gyr_started = false;   /* start again from the accelerometer and the compass */
    }
}

/* A magnetic heading or yaw made a true heading in [0, 360): the declination added. */
static NOINLINE float true_heading(const app_t *app, float deg)
{
    return angles_wrap360(deg + app->calib.decl_deg);
}

static NOINLINE float heading_of(const app_t *app, const float *mag, float roll, float pitch)
{
    return app->mag_fitted ? true_heading(app, angles_mag_heading(mag, roll, pitch)) : 0.0f;
}

/* A good MotionCal packet: its hard iron, field and soft iron become the magnetometer
 * calibration, echoed back as MotionCal expects (Cal1: 10 values, Cal2: the 3x3 matrix). */
static NOINLINE void motioncal_apply(app_t *app)
{
    calib_t *next = draft(app);
    if (next == 0) {
        return;
    }
    const float *v = app->mc.v;
    /* the packet's values of calib_t's offset, matrix and field (13 floats in a row) */
    static const uint8_t MAG[13] PROGMEM = { 0u, 1u, 2u, 4u, 7u, 8u, 7u, 5u, 9u, 8u, 9u, 6u, 3u };
    float *dst = next->mag_offset_ut;
    for (uint8_t i = 0u; i < 13u; i++) {
        dst[i] = v[PGM_READ_U8(&MAG[i])];
    }
    if (!save_mag(app, next)) {
        return;
    }
    /* Cal1: the packet's accelerometer and gyro offsets (unused here: 0), then v[0..3] */
    term_puts_P(PSTR("Cal1:0,0,0,0,0,0,"));
    floats(v, 4u, 4u);
    term_eol();
    term_puts_P(PSTR("Cal2:"));
    floats(&app->calib.mag_m[0][0], 9u, 4u);
    term_eol();
    line_P(PSTR("@cal mag done source=motioncal"));
}

void app_feed_byte(app_t *app, uint8_t byte)
{
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    const uint32_t now_ms = a->last_ms;
    a->rx_ms = (uint8_t)now_ms;
    bool held;
    const motioncal_event_t ev = motioncal_feed(&app->mc, byte, now_ms, &held);
    if (held) {
        feed_line(app, MOTIONCAL_SIG0);
    }
    if (ev == MOTIONCAL_NOT_MINE) {
        feed_line(app, byte);
    } else if (ev == MOTIONCAL_GOOD) {
        motioncal_apply(app);
    } else if (ev == MOTIONCAL_BAD) {
        line2_P(BAD_PACKET, PSTR("bad CRC: ignored"));
    }
}

/* accel, temp and gyro: one run of mpu9250_raw_t */
#define RAW_IMU_BYTES (offsetof(mpu9250_raw_t, gyro) + sizeof(int16_t[3]) - \
                       offsetof(mpu9250_raw_t, accel))

/* Add n floats to the sums of the record period, from rec[first] on. */
static NOINLINE void rec_add(app_t *app, uint8_t first, const float *src, uint8_t n)
{
    /* A pointer walk: avr-gcc 5.4 with -flto miscompiled the indexed form of such loops (it
     * used r31 as a scratch while Z held a live address). */
    float *dst = &app->rec[first];
    for (; n != 0u; n--) {
        *dst++ += *src++;
    }
}

/* The last sample's accelerometer (v[0..2]) and gyro (v[3..5]), body frame, uncalibrated: for
 * the calibration procedures and the MotionCal record. */
static NOINLINE void raw_body(const app_t *app, float v[6])
{
    imu_accel_body_mps2(app->raw.accel, app->dev->cfg.accel_fs, v);
    imu_gyro_body_dps(app->raw.gyro, app->dev->cfg.gyro_fs, &v[3]);
}

/* Feed the running procedure (it works on uncalibrated values) and store what it produces. */
static NOINLINE void calibrate(app_t *app, bool mag_ok, uint32_t now_ms)
{
    float v[6];     /* not app->accel_mps2: a finished window's means may wait there */
    raw_body(app, v);
    if (mag_ok) {
        calp_feed_mag(&app->calp, app->raw.mag);
    }
    calib_t *next = calp_result(&app->calp);
    const calp_event_t ev = calp_feed(&app->calp, v, &v[3], now_ms, &app->calib, next);
    if (ev == CALP_DONE) {
        (void)save(app, next, CAL_LOADED);
    }
}

/* The end of a correction window, at the sample that completes it: the means (uncalibrated),
 * and the window is handed over to window_done(). While the previous one still waits, the
 * window simply grows (up to APP_WINDOW_MAX samples): no sample is dropped and nothing waits. */
static void window_take(app_t *app)
{
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    const mpu9250_t *dev = a->dev;
    const uint8_t n = a->win_n;
    imu_accel_mean_mps2(app->win, n, dev->cfg.accel_fs, app->accel_mps2);
    imu_gyro_mean_dps(&app->win[3], n, dev->cfg.gyro_fs, app->gyro_dps);
    memset(app->win, 0, 6u * sizeof app->win[0]);   /* not the prediction's sums */
    a->win_took = n;
    a->win_n = 0u;
    a->win_ready = (uint8_t)(APP_WIN_READY | (a->win_mag * APP_WIN_MAG));   /* (bool: 0 or 1) */
    a->win_mag = false;
}

typedef char accel_gyro_layout_check[(offsetof(app_t, gyro_dps) ==
                                      offsetof(app_t, accel_mps2) + 3u * sizeof(float) &&
                                      offsetof(app_t, mag_ut) ==
                                      offsetof(app_t, gyro_dps) + 3u * sizeof(float)) ? 1 : -1];

/* The rest of the window's work, later in the main loop (app_tick), where the stack is
 * shallow: calibration, the gyro-only angles, the correction (fusion_correct() needs about
 * 250 bytes of stack; a sample may arrive while the display is sending, deep in its calls). */
static NOINLINE void window_done(app_t *app)
{
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    const bool win_mag = (a->win_ready & APP_WIN_MAG) != 0u;
    a->win_ready = 0u;
    calib_apply_accel(&app->calib, app->accel_mps2);
    calib_apply_gyro(&app->calib, app->gyro_dps);
    rec_add(app, 0u, app->accel_mps2, 6u);   /* and gyro_dps: app.h keeps them in a row */
    a->rec_n++;
    a->have_sample = true;
    if (a->mag_fitted && !a->have_mag) {
        return;  /* both start where the compass says: wait for its first sample */
    }
    a->corr_samples = (uint8_t)(a->corr_samples + a->win_took);
    /* The gyro-only angles (about 10,000 cycles a window, 5 % of the CPU) only for the
     * sensors stream, their one reader: selecting it starts them where the accelerometer and
     * the compass say the board is, as `gyro reset` does. */
    if (a->stream != STREAM_SENSORS) {
        a->gyr_started = false;
    } else if (!a->gyr_started) {
        quat_from_sample(app->gyr_q, app->accel_mps2, a->mag_fitted ? app->mag_ut : 0,
                         app->calib.decl_deg);
        a->gyr_started = true;
    } else {
        gyro_integrate(app, seconds(a->win_took));
    }
    /* the correction every APP_CORRECT_EVERY windows, on the last window's means and with the
     * field if one came since the last correction */
    if (win_mag) {
        a->corr_mag = true;
    }
    if (++a->corr_n < APP_CORRECT_EVERY) {
        return;
    }
    PROFILE_MARK(PROFILE_CORRECT);
    fusion_t *fus = &app->fus;
    OPAQUE(fus);
    fusion_correct(fus, app->gyro_dps, app->accel_mps2,
                   a->corr_mag ? app->mag_ut : 0,   /* (only ever set with a magnetometer) */
                   seconds(a->corr_samples),
                   (float)APP_PREDICT_N / (float)APP_SAMPLE_HZ);
    PROFILE_MARK(PROFILE_CORRECT | PROFILE_END);
    a->corr_n = 0u;
    a->corr_samples = 0u;
    a->corr_mag = false;
    gyro_constants(app);
}

/* The filter's prediction from the gyro sums of a pair of samples (app->win[6..8], cleared
 * here); pointer walks: the indexed form kept five pointers live and spilled them. */
static void predict(app_t *app)
{
    PROFILE_MARK(PROFILE_PREDICT);
    float h[3];
    float *d = h;
    int32_t *sum = &app->win[6];
    const float *k = app->gyr_k;
    const float *o = app->gyr_o;
    for (uint8_t n = 3u; n != 0u; n--) {
        *d++ = (float)*sum * *k++ + *o++;
        *sum++ = 0;
    }
    fusion_predict(&app->fus, h);
    PROFILE_MARK(PROFILE_PREDICT | PROFILE_END);
}

NOINLINE void app_on_sample(app_t *app, const mpu9250_raw_t *raw, uint32_t now_ms)
{
    app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    const mpu9250_t *dev = a->dev;
    PROFILE_MARK(PROFILE_SAMPLE);
    /* the data checks' times (app_tick() judges them): at the sample that ends a window, its
     * bytes of accel, temp and gyro against the sample before (noise changes them at every
     * sample; once a window is enough to see that they stopped); at every sample, any reading
     * at the end of its range (with the sums below); the field's flags */
    if (a->win_n + 1u >= APP_WINDOW &&
        memcmp(raw->accel, app->raw.accel, RAW_IMU_BYTES) != 0) {
        a->imu_changed_ms = now_ms;
    }
    if (raw->mag_new) {
        a->mag_changed_ms = now_ms;
    }
    if (raw->mag_overflow) {
        a->overflow_ms = now_ms;
    }
    app->raw = *raw;
    a->last_ms = now_ms;
    /* every sample: the window sums and the prediction's gyro sums; every APP_PREDICT_N
     * samples: the prediction */
    {
        /* win[0..2] += accel, win[3..5] and win[6..8] += gyro: one walk over the nine sums,
         * and over the readings at the end of their range (the gyro's twice: the same) */
        int32_t *w = app->win;
        const int16_t *src = raw->accel;
        for (uint8_t n = 0u; n < 9u; n++) {
            if (n == 3u || n == 6u) {
                src = raw->gyro;
            }
            const int16_t x = *src++;
            if (x == INT16_MAX || x == INT16_MIN) {
                a->saturated_ms = now_ms;
            }
            *w++ += x;
        }
    }
    if (++a->pair_n >= APP_PREDICT_N) {
        a->pair_n = 0u;
        predict(app);
    }
    /* APP_CAL_SAMPLE, and APP_CAL_MAG with a valid new field sample */
    uint8_t got = APP_CAL_SAMPLE;
    if (a->mag_fitted && raw->mag_new && !raw->mag_overflow) {
        got = APP_CAL_SAMPLE | APP_CAL_MAG;
    }
    if (calp_is_running(&app->calp)) {
        /* fed from app_tick() with the latest sample: a procedure's steps (the fit's solve,
         * its messages) need more stack than the sample path has (it may run inside a
         * display transfer) */
        a->cal_pending = (uint8_t)(a->cal_pending | got);
    }
    if ((got & APP_CAL_MAG) != 0u) {
        imu_mag_body_ut(raw->mag, dev->asa, app->mag_uncal_ut);
        /* calib_apply_mag(), from the uncalibrated copy */
        calib_apply(app->calib.mag_offset_ut, app->calib.mag_m, app->mag_uncal_ut, app->mag_ut);
        rec_add(app, 6u, app->mag_ut, 3u);
        a->rec_mag_n++;
        a->have_mag = true;
        a->win_mag = true;
    }
    if (++a->win_n >= APP_WINDOW && a->win_ready == 0u) {
        window_take(app);
    }
    PROFILE_MARK(PROFILE_SAMPLE | PROFILE_END);
}

/* A record's field separator (none before the first, n == 0) and its label, if it has one. */
static NOINLINE void field(const char *label_P, uint8_t n)
{
    if (n != 0u) {
        term_putc(',');
    }
    if (label_P != 0) {
        term_puts_P(label_P);
        term_putc(':');
    }
}

static const char LABELS_9[] PROGMEM = "ax\0ay\0az\0gx\0gy\0gz\0mx\0my\0mz\0";

/* v k rounded to the nearest integer (halves away from zero), clamped to +-2e9 (NaN gives 0):
 * one copy for the MotionCal record and the compass view. The range test and the sign are read
 * from the float's bits (|v| > 2e9 or NaN: the magnitude bits above those of 2e9; NaN: above
 * those of infinity), as the float comparisons would decide them, without their calls. */
static NOINLINE int32_t round_scaled(float v, float k)
{
    SAVE_RUN("r28", "r29");   /* one run of saved registers: the shared prologue (status.h) */
    union {
        float f;
        uint32_t u;
    } b;
    b.f = v * k;
    const uint32_t mag = b.u & 0x7FFFFFFFu;
    if (mag > 0x4EEE6B28u) {            /* the bits of 2e9f (exact: 2e9 + 0.5 rounds to it) */
        /* NaN: 0; else 2e9 with v's sign */
        b.u = (mag > 0x7F800000u) ? 0u : ((b.u & 0x80000000u) | 0x4EEE6B28u);
    }
    /* + or - 0.5 with v's sign (-0 gives -0.5, truncated to 0 as well) */
    union {
        float f;
        uint32_t u;
    } half;
    half.u = 0x3F000000u | (b.u & 0x80000000u);
    return (int32_t)(b.f + half.f);
}

/* raw: the accelerometer, then the gyro and the magnetometer (one run of mpu9250_raw_t) */
typedef char record_raw_layout_check[(offsetof(mpu9250_raw_t, mag) ==
                                      offsetof(mpu9250_raw_t, gyro) + 3u * sizeof(int16_t)) ?
                                     1 : -1];

/* The records of nine values, accelerometer, gyro and magnetometer: cal (the means of the
 * record period, calibrated), raw (the last sample's counts), both labelled, and MotionCal's
 * Raw: line (accel 8192 per g, gyro 16 per deg/s, mag 10 per uT, body frame, uncalibrated:
 * MotionCal fits the raw data itself). */
static NOINLINE void record_nine(const app_t *app, stream_t stream)
{
    static const float SCALE[3] PROGMEM = { 8192.0f / IMU_G_MPS2, 16.0f, 10.0f };
    const bool mc = (stream == STREAM_MOTIONCAL);
    float v[9];
    if (mc) {
        raw_body(app, v);
        memcpy(&v[6], app->mag_uncal_ut, sizeof app->mag_uncal_ut);
        term_puts_P(PSTR("Raw:"));
    }
    const int16_t *src = app->raw.accel;
    for (uint8_t i = 0u; i < 9u; i++) {
        if (i == 3u) {
            src = app->raw.gyro;
        }
        field(mc ? 0 : cmd_list_word_P(LABELS_9, i), i);
        if (stream == STREAM_CAL) {
            term_fixed(app->rec[i], (i < 3u) ? 3u : 2u);
        } else {
            term_i32(mc ? round_scaled(v[i], PGM_READ_FLOAT(&SCALE[i / 3u])) : *src);
        }
        src++;
    }
    term_eol();
}

/* The labels of both angle records: sensors takes them all, angles entries 2..5 without their
 * 4-letter sensor prefix (roll, pitch, yaw, heading). */
#define ANGLE_PREFIX 4u
static const char ANGLE_LABELS[] PROGMEM =
    "acc_roll\0acc_pitch\0gyr_roll\0gyr_pitch\0gyr_yaw\0mag_heading\0";

void app_fused_euler(const app_t *app, float e_deg[3])
{
    PROFILE_MARK(PROFILE_EULER);
    /* fusion_euler()'s own conversion, straight into e_deg (no copies through three
     * pointers) */
    quat_euler(app->fus.q, e_deg);
    if (app->mag_fitted) {
        e_deg[2] = true_heading(app, e_deg[2]);
    }
    PROFILE_MARK(PROFILE_EULER | PROFILE_END);
}

/* *deg in tenths of a degree, rounded */
static NOINLINE int16_t tenths(const float *deg)
{
    return (int16_t)round_scaled(*deg, 10.0f);
}

NOINLINE void app_compass_view(const app_t *app, compass_view_t *view)
{
    const app_t *a = app;   /* the bytes through a, the calls with app: see app_tick() */
    OPAQUE(a);
    const bool mag = a->mag_fitted;
    uint8_t fl = COMPASS_NO_MAG;
    uint8_t all = CALIB_HAS_GYRO | CALIB_HAS_ACCEL;
    if (mag) {
        fl = 0u;
        all |= CALIB_HAS_MAG;
    }
    if (a->stream != STREAM_OFF) {
        fl |= COMPASS_STREAM;
    }
    if (a->cal == CAL_LOADED && (app->calib.flags & all) == all) {
        fl |= COMPASS_CAL;
    }
    const char *fault_P = fault_first_P(&app->fault);
    view->fault_P = fault_P;
    if (fault_P != 0) {
        fl |= COMPASS_FAULT;
    }
    view->flags = fl;
    /* before the first window: level, heading unknown */
    view->heading_d10 = -1;
    view->roll_d10 = 0;
    view->pitch_d10 = 0;
    if ((app->fus.flags & FUSION_FLAG_INIT) != 0u) {
        float e[3];
        app_fused_euler(app, e);
        if (mag) {
            const int16_t hdg = tenths(&e[2]);
            view->heading_d10 = (hdg >= 3600) ? (int16_t)(hdg - 3600) : hdg;
        }
        view->roll_d10 = tenths(&e[0]);
        view->pitch_d10 = tenths(&e[1]);
    }
}

/* angles: the fused attitude and the compass heading; sensors: each sensor alone, as in the
 * paper's experiments (eqs. 6-7, 11-12, 13-14) */
static NOINLINE void record_angles(const app_t *app, stream_t stream)
{
    const bool sensors = (stream == STREAM_SENSORS);
    /* v[0..5] as the sensors record prints them; the fused angles take the gyro's place (only
     * one of the two is computed), so angles prints v[2..5] with its own labels */
    float v[6];
    angles_accel_roll_pitch(app->rec, &v[0], &v[1]);
    v[5] = heading_of(app, &app->rec[6], v[0], v[1]);
    if (sensors) {
        quat_euler(app->gyr_q, &v[2]);   /* each Euler conversion costs about 20,000 cycles */
    } else {
        app_fused_euler(app, &v[2]);
    }
    const uint8_t first = sensors ? 0u : 2u;
    const uint8_t skip = sensors ? 0u : ANGLE_PREFIX;
    for (uint8_t i = first; i < 6u; i++) {
        field(cmd_list_word_P(ANGLE_LABELS, i) + skip, (uint8_t)(i - first));
        term_fixed(v[i], 2u);
    }
    term_eol();
}

typedef char data_times_layout_check[(offsetof(app_t, mag_changed_ms) ==
                                      offsetof(app_t, imu_changed_ms) + sizeof(uint32_t) &&
                                      offsetof(app_t, saturated_ms) ==
                                      offsetof(app_t, imu_changed_ms) + 2u * sizeof(uint32_t) &&
                                      offsetof(app_t, overflow_ms) ==
                                      offsetof(app_t, imu_changed_ms) + 3u * sizeof(uint32_t)) ?
                                     1 : -1];
/* device d's faults: FAULT_IMU + d; held FAULT_SATURATED + d, stuck FAULT_STUCK - d */
typedef char data_faults_order_check[(FAULT_MAG == FAULT_IMU + 1 &&
                                      FAULT_OVERFLOW == FAULT_SATURATED + 1 &&
                                      FAULT_STOPPED == FAULT_STUCK - 1) ? 1 : -1];

/* The time from *t to now (app->last_ms), ms, at most 0xFFFF: every limit it is compared with
 * is below that, so 16 bits decide as the full 32 would. */
static NOINLINE uint16_t quiet_ms(const app_t *app, const uint32_t *t)
{
    const uint32_t d = app->last_ms - *t;
    return (d > 0xFFFFu) ? 0xFFFFu : (uint16_t)d;
}

/*
 * The sensor data's own faults. A reading at the end of its range (saturated) or a field
 * flagged as overflowing: for APP_FAULT_HOLD_MS after the last one. Stuck: bytes that do not
 * change for APP_STUCK_MS are no real sensor's (the noise of the MPU9250 and the AK8963 alone
 * moves their last bits at every sample), but a noise-free sensor at rest is also steady: a
 * sensor counts as stuck only while the other one shows that the board's data is alive. So a
 * steady accelerometer and gyro are the IMU's fault while the field keeps changing, and a
 * steady field is the magnetometer's while the accelerometer and gyro keep changing. One
 * device d at a time (0: the IMU, 1: the magnetometer), the IMU first: its held fault
 * (saturated, overflow), then its stuck one (stuck, stopped).
 */
static NOINLINE void data_checks(app_t *app)
{
    SAVE_RUN("r14");   /* one run of saved registers: the shared prologue (status.h) */
    const uint32_t *t = &app->imu_changed_ms;   /* imu, mag changed; saturated; overflow */
    const uint32_t *other = t + 1;
    uint8_t devices = (uint8_t)(1u + app->mag_fitted);   /* (bool: 0 or 1) */
    OPAQUE(devices);   /* a loop (gcc would unroll its at most two rounds) */
    for (uint8_t d = 0u; d < devices; d++) {
        const fault_dev_t dev = (fault_dev_t)(FAULT_IMU + d);
        judge(app, dev, (fault_reason_t)(FAULT_SATURATED + d),
              quiet_ms(app, t + 2) < APP_FAULT_HOLD_MS, true);
        judge(app, dev, (fault_reason_t)(FAULT_STUCK - d), quiet_ms(app, t) >= APP_STUCK_MS,
              quiet_ms(app, other) < APP_ALIVE_MS);
        other = t++;
    }
}

bool app_sample_room(const app_t *app, uint8_t n)
{
    if (app->win_ready == 0u) {
        return true;
    }
    /* 8-bit: win_n <= APP_WINDOW_MAX, and n is a transfer's samples (a few) */
    return (uint8_t)(app->win_n + n) <= APP_WINDOW_MAX;
}

void app_tick(app_t *app, uint32_t now_ms)
{
    /* the fields through a (ldd/std: app.h puts the bytes and times first); the calls take
     * app, the known address LTO specialises them for */
    app_t *a = app;
    OPAQUE(a);
    a->last_ms = now_ms;
    if (a->cal_pending != 0u) {
        const bool mag = (a->cal_pending & APP_CAL_MAG) != 0u;
        a->cal_pending = 0u;
        calibrate(app, mag, now_ms);
    }
    if (a->win_ready != 0u) {
        PROFILE_MARK(PROFILE_WINDOW);
        window_done(app);
        data_checks(app);   /* with the windows: while samples come (now: last_ms) */
        PROFILE_MARK(PROFILE_WINDOW | PROFILE_END);
    }
    if (motioncal_poll(&app->mc, now_ms) == MOTIONCAL_BAD) {
        line2_P(BAD_PACKET, PSTR("packet cut short: ignored"));
    }
    /*
     * Noise on the line (a cable plugged in, a wrong baud rate, a binary tool) leaves a
     * partial line behind, and the next command would be glued to it and refused. A line
     * that holds a byte no keyboard types (line_reader.h) cannot be someone typing, and more
     * than APP_RX_SILENCE_MS of silence after it means its sender has stopped: it is ended
     * here as its newline would end it, with the reply it would have got then. A line of
     * printable characters is never cut, however slowly it is typed. A 117 that MotionCal's
     * receiver holds back joins the line first (no packet pauses after its first byte); a
     * packet further on has timed out just above. The silence is measured in 8 bits: a
     * difference of less than 256 ms is exact, so a shorter silence is never taken for a
     * longer one; a longer one may read short on a tick, but app_tick() comes by every few
     * ms and reads it right within 156 ms.
     */
    if (app->line.untyped && (uint8_t)((uint8_t)now_ms - a->rx_ms) > APP_RX_SILENCE_MS) {
        if (app->mc.n == 1u) {
            app->mc.n = 0u;
            feed_line(app, MOTIONCAL_SIG0);
        }
        feed_line(app, '\r');
    }
    /* no record until every fitted sensor has spoken: never a made-up zero field */
    if (a->stream == STREAM_OFF || !a->have_sample || (a->mag_fitted && !a->have_mag)) {
        rec_clear(app);
        return;
    }
    uint32_t next = a->next_record_ms;
    const uint32_t late = now_ms - next;   /* (below 2^31 when due) */
    if ((int32_t)late < 0) {
        return;
    }
    const uint16_t period = 1000u / a->rate_hz;
    if (late >= period) {
        next = now_ms;  /* fell behind (the next one would be due now): restart the schedule */
    }
    a->next_record_ms = next + period;
    /* the sums since the last record become its means (or the last values, if none came:
     * accel_mps2, gyro_dps and mag_ut are one run, as rec[] is); pointer walks (see rec_add) */
    float *r = a->rec;
    const float *last = a->accel_mps2;
    for (uint8_t i = 0u; i < 9u; i++) {
        const uint16_t n = (i < 6u) ? a->rec_n : a->rec_mag_n;
        *r = (n > 0u) ? *r / (float)n : *last;
        r++;
        last++;
    }
    PROFILE_MARK(PROFILE_RECORD);
    /* (not STREAM_OFF here) */
    const stream_t stream = a->stream;
    if (stream <= STREAM_SENSORS) {
        record_angles(app, stream);
    } else {
        record_nine(app, stream);
    }
    PROFILE_MARK(PROFILE_RECORD | PROFILE_END);
    rec_clear(app);
}
