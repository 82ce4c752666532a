/**
 * @file app.c
 * @brief Commands, boot report and data records (PROTOCOL.md).
 */
#include "app.h"
#include "cmd_parse.h"
#include "imu_units.h"
#include "pgm.h"
#include "sensor_angles.h"
#include "term.h"

#ifndef FW_VERSION
#define FW_VERSION "0.0.0"
#endif

static const char STREAM_NAMES[] PROGMEM = "off\0angles\0sensors\0cal\0raw\0motioncal\0";
#define STREAM_COUNT 6u

/* The n-th NUL-separated name of a flash list. */
static const char *list_name_P(const char *list, uint8_t n)
{
    while (n > 0u) {
        while (PGM_READ_U8(list) != 0u) {
            list++;
        }
        list++;
        n--;
    }
    return list;
}

static const char *cal_name_P(cal_status_t cal)
{
    return list_name_P(PSTR("none\0loaded\0invalid\0"), (uint8_t)cal);
}

static void error_line(const char *code_P, const char *text_P)
{
    term_puts_P(PSTR("! "));
    term_puts_P(code_P);
    if (text_P != 0) {
        term_putc(' ');
        term_puts_P(text_P);
    }
    term_eol();
}

static void bad_argument(const char *text_P)
{
    error_line(PSTR("bad-argument"), text_P);
}

static cal_status_t status_of(cal_store_status_t st, const calib_t *c)
{
    if (st == CAL_STORE_INVALID) {
        return CAL_INVALID;
    }
    /* a record holding only the declination is no calibration */
    return (st == CAL_STORE_LOADED && c->flags != 0u) ? CAL_LOADED : CAL_NONE;
}

void app_init(app_t *app, const mpu9250_t *dev, const nvm_if_t *nvm)
{
    line_reader_init(&app->line);
    app->dev = dev;
    app->nvm = nvm;
    app->cal = status_of(cal_store_load(nvm, &app->calib), &app->calib);
    app->stream = STREAM_ANGLES;
    app->rate_hz = APP_RATE_DEFAULT_HZ;
    app->next_record_ms = 0u;
    app->have_sample = false;
    app->have_mag = false;
}

static const char *mag_name_P(const app_t *app)
{
    return app->dev->has_mag ? PSTR("ak8963") : PSTR("none");
}

static void key_P(const char *key_P, const char *value_P)
{
    term_putc(' ');
    term_puts_P(key_P);
    term_putc('=');
    term_puts_P(value_P);
}

void app_report_boot(const app_t *app, const char *reset_P)
{
    term_puts_P(PSTR("@boot fw=" FW_VERSION));
    key_P(PSTR("imu"), mpu9250_imu_name_P(app->dev->imu));
    key_P(PSTR("mag"), mag_name_P(app));
    key_P(PSTR("cal"), cal_name_P(app->cal));
    key_P(PSTR("reset"), reset_P);
    term_eol();
}

static const char HELP[] PROGMEM =
    "# commands (case-insensitive):\n"
    "#   help                 this list\n"
    "#   info                 firmware, sensors, calibration, stream and rate\n"
    "#   stream <name>        angles|sensors|cal|raw|motioncal|off\n"
    "#   rate <hz>            data records per second, 1..100\n"
    "#   decl <degrees>       magnetic declination, -180..180 (stored)\n"
    "#   cal show             the calibration in force\n"
    "#   cal clear            forget the calibration (defaults in force)\n";

static void cmd_help(void)
{
    for (const char *p = HELP; PGM_READ_U8(p) != 0u; p++) {
        const char c = (char)PGM_READ_U8(p);
        if (c == '\n') {
            term_eol();
        } else {
            term_putc(c);
        }
    }
}

static void cmd_info(const app_t *app)
{
    term_puts_P(PSTR("= info fw=" FW_VERSION));
    key_P(PSTR("imu"), mpu9250_imu_name_P(app->dev->imu));
    key_P(PSTR("mag"), mag_name_P(app));
    key_P(PSTR("cal"), cal_name_P(app->cal));
    term_puts_P(PSTR(" decl="));
    term_fixed(app->calib.decl_deg, 2u);
    key_P(PSTR("stream"), list_name_P(STREAM_NAMES, (uint8_t)app->stream));
    term_puts_P(PSTR(" rate="));
    term_u32(app->rate_hz);
    term_eol();
}

static void cmd_stream(app_t *app, uint8_t argc, char **argv)
{
    if (argc != 2u) {
        bad_argument(PSTR("usage: stream angles|sensors|cal|raw|motioncal|off"));
        return;
    }
    for (uint8_t i = 0u; i < STREAM_COUNT; i++) {
        if (cmd_word_is(argv[1], list_name_P(STREAM_NAMES, i))) {
            if (i == (uint8_t)STREAM_SENSORS) {
                bad_argument(PSTR("stream 'sensors' is not available in this version"));
                return;
            }
            if (i != (uint8_t)STREAM_OFF && app->dev->imu == IMU_NONE) {
                error_line(PSTR("no-imu"), PSTR("no IMU answered at boot: nothing to stream"));
                return;
            }
            app->stream = (stream_t)i;
            term_puts_P(PSTR("= stream "));
            term_puts_P(list_name_P(STREAM_NAMES, i));
            term_eol();
            return;
        }
    }
    bad_argument(PSTR("usage: stream angles|sensors|cal|raw|motioncal|off"));
}

static void cmd_rate(app_t *app, uint8_t argc, char **argv)
{
    int32_t hz = 0;
    if (argc != 2u || !cmd_parse_i32(argv[1], APP_RATE_MIN_HZ, APP_RATE_MAX_HZ, &hz)) {
        bad_argument(PSTR("usage: rate <hz>, 1..100"));
        return;
    }
    app->rate_hz = (uint8_t)hz;
    term_puts_P(PSTR("= rate "));
    term_u32((uint32_t)hz);
    term_eol();
}

/* Store a new calibration record and put it in force; false (and a message) if refused. */
static bool save(app_t *app, const calib_t *next)
{
    if (cal_store_save(app->nvm, next) != STATUS_OK) {
        bad_argument(PSTR("value out of the plausible range: nothing stored"));
        return false;
    }
    app->calib = *next;
    return true;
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

static void cmd_cal_show(const app_t *app)
{
    const calib_t *c = &app->calib;
    term_puts_P(PSTR("= cal status="));
    term_puts_P(cal_name_P(app->cal));
    term_eol();
    term_puts_P(PSTR("= cal gyro bias="));
    floats(c->gyro_bias_dps, 3u, 3u);
    term_puts_P((c->flags & CALIB_HAS_GYRO) ? PSTR(" source=measured") : PSTR(" source=default"));
    term_eol();
    term_puts_P(PSTR("= cal accel offset="));
    floats(c->accel_offset_mps2, 3u, 4u);
    term_puts_P(PSTR(" matrix="));
    floats(&c->accel_m[0][0], 9u, 4u);
    term_puts_P((c->flags & CALIB_HAS_ACCEL) ? PSTR(" source=measured") : PSTR(" source=default"));
    term_eol();
    term_puts_P(PSTR("= cal mag offset="));
    floats(c->mag_offset_ut, 3u, 3u);
    term_puts_P(PSTR(" matrix="));
    floats(&c->mag_m[0][0], 9u, 4u);
    term_puts_P(PSTR(" field="));
    term_fixed(c->mag_field_ut, 2u);
    term_puts_P((c->flags & CALIB_HAS_MAG) ? PSTR(" source=measured") : PSTR(" source=default"));
    term_eol();
    term_puts_P(PSTR("= decl "));
    term_fixed(c->decl_deg, 2u);
    term_eol();
}

static void cmd_cal(app_t *app, uint8_t argc, char **argv)
{
    if (argc == 2u && cmd_word_is(argv[1], PSTR("show"))) {
        cmd_cal_show(app);
    } else if (argc == 2u && cmd_word_is(argv[1], PSTR("clear"))) {
        calib_t next;
        calib_identity(&next);
        next.decl_deg = app->calib.decl_deg;  /* the declination is a setting, not a calibration */
        if (save(app, &next)) {
            app->cal = CAL_NONE;
            term_puts_P(PSTR("= cal cleared"));
            term_eol();
        }
    } else {
        bad_argument(PSTR("usage: cal show|clear"));
    }
}

static void cmd_decl(app_t *app, uint8_t argc, char **argv)
{
    float deg = 0.0f;
    if (argc != 2u || !cmd_parse_float(argv[1], -180.0f, 180.0f, &deg)) {
        bad_argument(PSTR("usage: decl <degrees>, -180..180"));
        return;
    }
    calib_t next = app->calib;
    next.decl_deg = deg;
    if (!save(app, &next)) {
        return;
    }
    term_puts_P(PSTR("= decl "));
    term_fixed(deg, 2u);
    term_eol();
}

void app_run_line(app_t *app, char *line)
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
    if (cmd_word_is(argv[0], PSTR("help"))) {
        cmd_help();
    } else if (cmd_word_is(argv[0], PSTR("info"))) {
        if (argc != 1u) {
            bad_argument(PSTR("info takes no argument"));
        } else {
            cmd_info(app);
        }
    } else if (cmd_word_is(argv[0], PSTR("stream"))) {
        cmd_stream(app, argc, argv);
    } else if (cmd_word_is(argv[0], PSTR("rate"))) {
        cmd_rate(app, argc, argv);
    } else if (cmd_word_is(argv[0], PSTR("decl"))) {
        cmd_decl(app, argc, argv);
    } else if (cmd_word_is(argv[0], PSTR("cal"))) {
        cmd_cal(app, argc, argv);
    } else {
        error_line(PSTR("unknown-command"), PSTR("type 'help' for the list"));
    }
}

void app_feed_byte(app_t *app, uint8_t byte)
{
    switch (line_reader_feed(&app->line, byte)) {
    case LINE_READY:
        app_run_line(app, app->line.buf);
        break;
    case LINE_TOO_LONG:
        error_line(PSTR("line-too-long"), PSTR("at most 63 characters; nothing was run"));
        break;
    default:
        break;
    }
}

void app_on_sample(app_t *app, const mpu9250_raw_t *raw)
{
    const mpu9250_t *dev = app->dev;
    app->raw = *raw;
    imu_accel_body_mps2(raw->accel, dev->cfg.accel_fs, app->accel_mps2);
    calib_apply_accel(&app->calib, app->accel_mps2);
    imu_gyro_body_dps(raw->gyro, dev->cfg.gyro_fs, app->gyro_dps);
    calib_apply_gyro(&app->calib, app->gyro_dps);
    if (dev->has_mag && raw->mag_new && !raw->mag_overflow) {
        imu_mag_body_ut(raw->mag, dev->asa, app->mag_uncal_ut);
        for (uint8_t i = 0u; i < 3u; i++) {
            app->mag_ut[i] = app->mag_uncal_ut[i];
        }
        calib_apply_mag(&app->calib, app->mag_ut);
        app->have_mag = true;
    } else if (!dev->has_mag) {
        for (uint8_t i = 0u; i < 3u; i++) {
            app->mag_ut[i] = 0.0f;
            app->mag_uncal_ut[i] = 0.0f;
        }
    }
    app->have_sample = true;
}

static void field(const char *label_P, bool first)
{
    if (!first) {
        term_putc(',');
    }
    term_puts_P(label_P);
    term_putc(':');
}

static const char LABELS_9[] PROGMEM = "ax\0ay\0az\0gx\0gy\0gz\0mx\0my\0mz\0";

static void record_nine_floats(const app_t *app)
{
    for (uint8_t i = 0u; i < 9u; i++) {
        field(list_name_P(LABELS_9, i), i == 0u);
        if (i < 3u) {
            term_fixed(app->accel_mps2[i], 3u);
        } else if (i < 6u) {
            term_fixed(app->gyro_dps[i - 3u], 2u);
        } else {
            term_fixed(app->mag_ut[i - 6u], 2u);
        }
    }
    term_eol();
}

static void record_raw(const app_t *app)
{
    for (uint8_t i = 0u; i < 9u; i++) {
        field(list_name_P(LABELS_9, i), i == 0u);
        const int16_t *src = (i < 3u) ? app->raw.accel : (i < 6u) ? app->raw.gyro : app->raw.mag;
        term_i32(src[i % 3u]);
    }
    term_eol();
}

static int32_t round_i32(float v)
{
    if (v > 2.0e9f) {
        v = 2.0e9f;
    } else if (v < -2.0e9f) {
        v = -2.0e9f;
    }
    return (int32_t)(v < 0.0f ? v - 0.5f : v + 0.5f);
}

/* MotionCal's Raw: line: accel 8192 per g, gyro 16 per deg/s, mag 10 per uT, body frame,
 * uncalibrated (MotionCal fits the raw data itself). */
static void record_motioncal(const app_t *app)
{
    float acc[3];
    float gyr[3];
    imu_accel_body_mps2(app->raw.accel, app->dev->cfg.accel_fs, acc);
    imu_gyro_body_dps(app->raw.gyro, app->dev->cfg.gyro_fs, gyr);
    term_puts_P(PSTR("Raw:"));
    for (uint8_t i = 0u; i < 9u; i++) {
        if (i > 0u) {
            term_putc(',');
        }
        float v;
        if (i < 3u) {
            v = acc[i] * (8192.0f / IMU_G_MPS2);
        } else if (i < 6u) {
            v = gyr[i - 3u] * 16.0f;
        } else {
            v = app->mag_uncal_ut[i - 6u] * 10.0f;
        }
        term_i32(round_i32(v));
    }
    term_eol();
}

static void record_angles(const app_t *app)
{
    float roll;
    float pitch;
    angles_accel_roll_pitch(app->accel_mps2, &roll, &pitch);
    const float heading = app->dev->has_mag ?
        angles_wrap360(angles_mag_heading(app->mag_ut, roll, pitch) + app->calib.decl_deg) : 0.0f;
    field(PSTR("roll"), true);
    term_fixed(roll, 2u);
    field(PSTR("pitch"), false);
    term_fixed(pitch, 2u);
    field(PSTR("yaw"), false);
    term_fixed(heading, 2u);
    field(PSTR("heading"), false);
    term_fixed(heading, 2u);
    term_eol();
}

void app_tick(app_t *app, uint32_t now_ms)
{
    /* no record until every fitted sensor has spoken: never a made-up zero field */
    if (app->stream == STREAM_OFF || !app->have_sample || (app->dev->has_mag && !app->have_mag) ||
        (int32_t)(now_ms - app->next_record_ms) < 0) {
        return;
    }
    const uint32_t period = 1000u / app->rate_hz;
    app->next_record_ms += period;
    if ((int32_t)(now_ms - app->next_record_ms) >= 0) {
        app->next_record_ms = now_ms + period;  /* fell behind: restart the schedule */
    }
    switch (app->stream) {
    case STREAM_ANGLES:
        record_angles(app);
        break;
    case STREAM_CAL:
        record_nine_floats(app);
        break;
    case STREAM_RAW:
        record_raw(app);
        break;
    case STREAM_MOTIONCAL:
        record_motioncal(app);
        break;
    default:
        break;
    }
}
