/**
 * @file test_app.c
 * @brief The serial contract on the host: boot report, commands, error codes, line handling,
 * records (PROTOCOL.md).
 */
#include <stdlib.h>
#include <string.h>
#include "app.h"
#include "cmd_parse.h"
#include "line_reader.h"
#include "term.h"
#include "fake_nvm.h"
#include "unit.h"

/* what the code under test printed (test/unit.c) */
#define out unit_out
#define out_len unit_out_len
#define sink unit_sink
#define clear unit_out_clear

static mpu9250_t dev;
static app_t app;
/* the EEPROM (test/fakes/fake_nvm.c) */
#define eeprom fake_nvm_bytes
#define nvm fake_nvm

static void setup(imu_kind_t imu, bool has_mag)
{
    memset(&dev, 0, sizeof dev);
    dev.imu = imu;
    dev.has_mag = has_mag;
    dev.asa[0] = dev.asa[1] = dev.asa[2] = 128u;
    dev.cfg = MPU9250_CONFIG_DEFAULT;
    term_init(sink);
    memset(eeprom, 0xFF, sizeof eeprom);
    app_init(&app, &dev, &nvm);
    clear();
}

static void type(const char *s)
{
    while (*s != '\0') {
        app_feed_byte(&app, (uint8_t)*s++);
    }
}

static void test_app_boot_line_has_every_field(void)
{
    setup(IMU_MPU9250, true);
    app_report_boot(&app, "power");
    CHECK_STR(out, "@boot fw=" FW_VERSION " imu=mpu9250 mag=ak8963 cal=none reset=power\r\n");
    setup(IMU_MPU6500, false);
    app_report_boot(&app, "wdt");
    CHECK_STR(out, "@boot fw=" FW_VERSION " imu=mpu6500 mag=none cal=none reset=wdt\r\n");
    setup(IMU_NONE, false);
    memset(eeprom, 0x00, sizeof eeprom);  /* something stored, but no valid record */
    app_init(&app, &dev, &nvm);
    app_report_boot(&app, "external");
    CHECK_STR(out, "@boot fw=" FW_VERSION " imu=none mag=none cal=invalid reset=external\r\n");
}

static void test_app_info_reports_state(void)
{
    setup(IMU_MPU9255, true);
    type("info\r\n");
    CHECK_STR(out, "= info fw=" FW_VERSION
              " imu=mpu9255 mag=ak8963 cal=none decl=0.00 stream=angles rate=10\r\n");
}

static void test_app_commands_are_case_and_space_insensitive(void)
{
    setup(IMU_MPU9250, true);
    type("   StReAm    RAW  \n");
    CHECK_STR(out, "= stream raw\r\n");
    clear();
    type("RATE 50\r");
    CHECK_STR(out, "= rate 50\r\n");
    clear();
    type("\n");  /* the \n of \r\n: nothing */
    type("\r\n\r\n   \r\n");  /* empty lines are ignored */
    CHECK_STR(out, "");
    type("info\n");
    CHECK(strstr(out, "stream=raw rate=50") != NULL);
}

static void test_app_unknown_command_gets_its_code(void)
{
    setup(IMU_MPU9250, true);
    type("fly\n");
    CHECK(strncmp(out, "! unknown-command ", 18) == 0);
    clear();
    type("streamraw\n");
    CHECK(strncmp(out, "! unknown-command ", 18) == 0);
    clear();
    type("he\x01lp\n");  /* a control byte never matches */
    CHECK(strncmp(out, "! unknown-command ", 18) == 0);
}

static void test_app_bad_arguments_change_nothing(void)
{
    const char *bad[] = { "rate 0\n", "rate 101\n", "rate 10.5\n", "rate ten\n", "rate\n",
                          "rate 5 5\n", "rate -3\n", "rate 1e1\n", "stream\n", "stream fast\n",
                          "stream raw cal\n", "decl 181\n", "decl -180.5\n", "decl nan\n",
                          "decl inf\n", "decl 1.2.3\n", "decl\n", "decl 0x10\n", "info x\n" };
    setup(IMU_MPU9250, true);
    for (unsigned i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        clear();
        type(bad[i]);
        if (strncmp(out, "! bad-argument", 14) != 0) {
            printf("  input %s", bad[i]);
        }
        CHECK(strncmp(out, "! bad-argument", 14) == 0);
    }
    clear();
    type("info\n");
    CHECK(strstr(out, "decl=0.00 stream=angles rate=10") != NULL);
}

static void test_app_decl_accepts_range_and_confirms(void)
{
    setup(IMU_MPU9250, true);
    type("decl -3.25\n");
    CHECK_STR(out, "= decl -3.25\r\n");
    clear();
    type("decl 180\n");
    CHECK_STR(out, "= decl 180.00\r\n");
}

static void reboot(void)
{
    app_init(&app, &dev, &nvm);  /* a power cycle: the EEPROM stays */
    clear();
}

static void test_app_decl_is_stored_and_survives_reset(void)
{
    setup(IMU_MPU9250, true);
    type("decl 4.75\n");
    reboot();
    type("info\n");
    CHECK(strstr(out, " decl=4.75 ") != NULL);
    /* a declination alone is no calibration */
    app_report_boot(&app, "power");
    CHECK(strstr(out, " cal=none ") != NULL);
}

static void test_app_cal_show_and_clear(void)
{
    setup(IMU_MPU9250, true);
    app.calib.gyro_bias_dps[0] = 1.25f;  /* as a finished gyro calibration leaves it */
    app.calib.flags = CALIB_HAS_GYRO;
    CHECK_EQ_INT(cal_store_save(&nvm, &app.calib), STATUS_OK);
    type("decl -2\n");
    reboot();
    app_report_boot(&app, "power");
    CHECK(strstr(out, " cal=loaded ") != NULL);
    clear();
    type("cal show\n");
    CHECK(strstr(out, "= cal status=loaded\r\n") != NULL);
    CHECK(strstr(out, "= cal gyro bias=1.250,0.000,0.000 source=measured\r\n") != NULL);
    CHECK(strstr(out, "= cal accel offset=0.0000,0.0000,0.0000 matrix=1.0000,0.0000,0.0000,"
                      "0.0000,1.0000,0.0000,0.0000,0.0000,1.0000 source=default\r\n") != NULL);
    CHECK(strstr(out, "= decl -2.00\r\n") != NULL);
    clear();
    type("cal clear\n");
    CHECK_STR(out, "= cal cleared\r\n");
    reboot();
    app_report_boot(&app, "power");
    CHECK(strstr(out, " cal=none ") != NULL);
    clear();
    type("info\n");
    CHECK(strstr(out, " decl=-2.00 ") != NULL);  /* clearing the calibration keeps the setting */
    clear();
    type("cal sideways\n");
    CHECK(strncmp(out, "! bad-argument", 14) == 0);
}

/* CRC-16/MODBUS written out independently of the firmware's (check value 0x4B37) */
static uint16_t modbus_crc(const uint8_t *d, int n)
{
    uint16_t crc = 0xFFFF;
    for (int i = 0; i < n; i++) {
        crc ^= d[i];
        for (int b = 0; b < 8; b++) {
            crc = (crc & 1) ? (uint16_t)((crc >> 1) ^ 0xA001) : (uint16_t)(crc >> 1);
        }
    }
    return crc;
}

static void make_packet(uint8_t pkt[68], const float v[16])
{
    pkt[0] = 117;
    pkt[1] = 84;
    memcpy(&pkt[2], v, 64);
    const uint16_t crc = modbus_crc(pkt, 66);
    pkt[66] = (uint8_t)(crc & 0xFF);
    pkt[67] = (uint8_t)(crc >> 8);
}

static void type_bytes(const uint8_t *b, int n)
{
    for (int i = 0; i < n; i++) {
        app_feed_byte(&app, b[i]);
    }
}

static const float MC_VALUES[16] = { 0, 0, 0, 0, 0, 0, 12.5f, -30.25f, 8.0f, 47.5f,
                                     1.02f, 0.97f, 1.01f, 0.03f, -0.02f, 0.01f };

static void test_app_motioncal_packet_is_stored_and_echoed(void)
{
    uint8_t pkt[68];
    CHECK_EQ_INT(modbus_crc((const uint8_t *)"123456789", 9), 0x4B37);
    setup(IMU_MPU9250, true);
    make_packet(pkt, MC_VALUES);
    /* inside a line: the packet's bytes are taken out, the line around it still runs */
    type("in");
    type_bytes(pkt, 68);
    type("fo\r");
    CHECK(strstr(out, "Cal1:0,0,0,0,0,0,12.5000,-30.2500,8.0000,47.5000\r\n") != NULL);
    CHECK(strstr(out, "Cal2:1.0200,0.0300,-0.0200,0.0300,0.9700,0.0100,-0.0200,0.0100,"
                      "1.0100\r\n") != NULL);
    CHECK(strstr(out, "@cal mag done source=motioncal\r\n") != NULL);
    CHECK(strstr(out, "= info ") != NULL && strstr(out, " cal=loaded ") != NULL);
    reboot();
    type("cal show\n");
    CHECK(strstr(out, "= cal mag offset=12.500,-30.250,8.000 matrix=1.0200,0.0300,-0.0200,") !=
          NULL);
}

static void test_app_motioncal_bad_crc_is_refused(void)
{
    uint8_t pkt[68];
    setup(IMU_MPU9250, true);
    make_packet(pkt, MC_VALUES);
    pkt[30] ^= 0x01;
    type_bytes(pkt, 68);
    CHECK_STR(out, "! bad-packet bad CRC: ignored\r\n");
    clear();
    type("cal show\n");
    CHECK(strstr(out, "= cal status=none") != NULL);
    CHECK(strstr(out, "= cal mag offset=0.000,0.000,0.000 ") != NULL);
    /* a packet that stops arriving is refused after its time-out */
    clear();
    type_bytes(pkt, 20);
    app_tick(&app, 50u);
    CHECK_STR(out, "");
    app_tick(&app, 500u);
    CHECK_STR(out, "! bad-packet packet cut short: ignored\r\n");
    /* and a lone 117 ('u') is just text */
    clear();
    type("u\r");
    CHECK(strncmp(out, "! unknown-command", 17) == 0);
}

static void test_app_motioncal_bad_crc_keeps_the_stored_calibration(void)
{
    uint8_t pkt[68];
    static uint8_t before[sizeof eeprom];
    setup(IMU_MPU9250, true);
    make_packet(pkt, MC_VALUES);
    type_bytes(pkt, 68);
    CHECK(strstr(out, "@cal mag done source=motioncal\r\n") != NULL);
    memcpy(before, eeprom, sizeof eeprom);
    clear();
    type("cal show\n");
    static char shown[sizeof out];
    memcpy(shown, out, sizeof shown);
    CHECK(strstr(shown, "= cal mag offset=12.500,-30.250,8.000 ") != NULL);
    /* other values, and one bit of the CRC wrong: refused, nothing stored or applied */
    float other[16];
    memcpy(other, MC_VALUES, sizeof other);
    other[6] = -5.0f;
    other[9] = 52.0f;
    make_packet(pkt, other);
    pkt[67] ^= 0x40;
    clear();
    type_bytes(pkt, 68);
    CHECK_STR(out, "! bad-packet bad CRC: ignored\r\n");
    CHECK(memcmp(before, eeprom, sizeof eeprom) == 0);
    clear();
    type("cal show\n");
    CHECK_STR(out, shown);
    /* the same packet with its CRC right is taken: the refusal was the CRC's doing */
    pkt[67] ^= 0x40;
    clear();
    type_bytes(pkt, 68);
    CHECK(strstr(out, "Cal1:0,0,0,0,0,0,-5.0000,-30.2500,8.0000,52.0000\r\n") != NULL);
}

static void test_app_cal_mag_set_by_hand(void)
{
    setup(IMU_MPU9250, true);
    type("cal mag set offset 10 -20.5 3\n");
    CHECK_STR(out, "= cal mag offset 10.0000,-20.5000,3.0000\r\n");
    clear();
    type("cal mag set row2 0.01 0.98 -0.02\n");
    CHECK_STR(out, "= cal mag row2 0.0100,0.9800,-0.0200\r\n");
    clear();
    type("cal mag set row3 0 0 9\n");  /* no real soft iron: refused, nothing stored */
    CHECK(strncmp(out, "! bad-argument", 14) == 0);
    clear();
    type("cal mag set col1 1 2 3\n");
    CHECK(strncmp(out, "! bad-argument", 14) == 0);
    reboot();
    type("cal show\n");
    CHECK(strstr(out, "= cal mag offset=10.000,-20.500,3.000 matrix=1.0000,0.0000,0.0000,"
                      "0.0100,0.9800,-0.0200,0.0000,0.0000,1.0000 ") != NULL);
}

static void test_app_cal_commands_check_the_board(void)
{
    setup(IMU_MPU6500, false);
    type("cal mag\n");
    CHECK(strncmp(out, "! no-mag", 8) == 0);
    clear();
    type("cal all\n");
    CHECK(strncmp(out, "! no-mag", 8) == 0);
    setup(IMU_NONE, false);
    type("cal gyro\n");
    CHECK(strncmp(out, "! no-imu", 8) == 0);
    setup(IMU_MPU9250, true);
    type("cal abort\n");
    CHECK(strncmp(out, "! bad-argument", 14) == 0);
    clear();
    type("cal gyro\n");
    CHECK(strstr(out, "@cal gyro start") != NULL);
    clear();
    type("cal accel\n");
    CHECK(strncmp(out, "! busy", 6) == 0);
    clear();
    type("cal clear\n");
    CHECK(strncmp(out, "! busy", 6) == 0);
    clear();
    type("decl 3\n");  /* storing waits for the calibration */
    CHECK(strncmp(out, "! busy", 6) == 0);
    clear();
    type("cal abort\n");
    CHECK_STR(out, "@cal gyro failed reason=aborted\r\n");
}

static void test_app_line_too_long_is_discarded_whole(void)
{
    setup(IMU_MPU9250, true);
    char line[200];
    memset(line, ' ', sizeof line);
    memcpy(line, "rate 20", 7);      /* a valid command, padded past the limit */
    line[64] = 'x';
    line[65] = '\n';
    line[66] = '\0';
    type(line);
    CHECK_STR(out, "! line-too-long max 63 characters: ignored\r\n");
    clear();
    type("info\n");
    CHECK(strstr(out, "rate=10") != NULL);
    /* exactly 63 characters is still a line */
    clear();
    memset(line, ' ', 63);
    memcpy(line, "rate 20", 7);
    line[63] = '\r';
    line[64] = '\0';
    type(line);
    CHECK_STR(out, "= rate 20\r\n");
}

/* Bytes that arrive at @p t_ms (the app takes a byte's time from its last tick). */
static void type_at(uint32_t t_ms, const char *s)
{
    app_tick(&app, t_ms);
    type(s);
}

/* Ticks every ms from @p from_ms to @p to_ms, as the firmware's loop gives them. */
static void tick_through(uint32_t from_ms, uint32_t to_ms)
{
    for (uint32_t t = from_ms; t <= to_ms; t++) {
        app_tick(&app, t);
    }
}

static void test_app_noise_then_silence_ends_the_line(void)
{
    setup(IMU_MPU9250, true);
    type_at(1000u, "stream off\n");
    clear();
    /* a partial line with a control byte in it (a typed line never has one) */
    type_at(2000u, "x\x01 inf");
    tick_through(2001u, 2100u);
    CHECK_STR(out, "");                  /* 100 ms is not yet more than the silence */
    app_tick(&app, 2101u);
    CHECK(strncmp(out, "! unknown-command", 17) == 0);
    clear();
    tick_through(2102u, 2500u);
    CHECK_STR(out, "");                  /* once */
    type_at(2600u, "info\n");
    CHECK(strncmp(out, "= info ", 7) == 0 && strstr(out, " stream=off ") != NULL);
    /* the same line ended by its own newline before the silence gets the same reply, once */
    clear();
    type_at(3000u, "x\x01 inf");
    type_at(3050u, "\n");
    CHECK(strncmp(out, "! unknown-command", 17) == 0);
    clear();
    tick_through(3051u, 3400u);
    CHECK_STR(out, "");
    /* an over-long line with a byte above 0x7E, in the discarding state when it stops */
    char noise[100];
    memset(noise, 'a', sizeof noise - 1u);
    noise[sizeof noise - 1u] = '\0';
    noise[70] = (char)0xC3;
    type_at(4000u, noise);
    tick_through(4001u, 4101u);
    CHECK_STR(out, "! line-too-long max 63 characters: ignored\r\n");
    clear();
    type_at(4300u, "info\n");
    CHECK(strncmp(out, "= info ", 7) == 0);
    /* a 117 held back by MotionCal's receiver at the end of the noise belongs to it */
    clear();
    type_at(5000u, "\x02zz\x75");
    tick_through(5001u, 5101u);
    CHECK(strncmp(out, "! unknown-command", 17) == 0);
    clear();
    type_at(5300u, "info\n");
    CHECK(strncmp(out, "= info ", 7) == 0);
}

static void test_app_slow_typing_is_never_cut(void)
{
    setup(IMU_MPU9250, true);
    type_at(1000u, "stream off\n");
    clear();
    /* one key every 300 ms, tab and all, with the loop ticking in between */
    const char *keys = "rate\t20\r";
    uint32_t t = 2000u;
    for (const char *k = keys; *k != '\0'; k++) {
        char one[2] = { *k, '\0' };
        type_at(t, one);
        tick_through(t + 1u, t + 299u);
        t += 300u;
    }
    CHECK_STR(out, "= rate 20\r\n");
    /* an over-long printable line typed slowly is still one line: one error at its end, and
     * nothing of its tail runs as a command */
    clear();
    char line[90];
    memset(line, 'a', 70);
    memcpy(&line[70], " rate 30\n", 10);
    for (const char *k = line; *k != '\0'; k++) {
        char one[2] = { *k, '\0' };
        type_at(t, one);
        tick_through(t + 1u, t + 199u);
        t += 200u;
    }
    CHECK_STR(out, "! line-too-long max 63 characters: ignored\r\n");
    clear();
    type_at(t, "info\n");
    CHECK(strstr(out, " rate=20") != NULL);
    /* a 'u' (MotionCal's first signature byte) typed and left: still typing, kept */
    clear();
    type_at(t + 1000u, "inf");
    type_at(t + 1300u, "u");
    tick_through(t + 1301u, t + 1700u);
    CHECK_STR(out, "");
    type_at(t + 1800u, "\n");
    CHECK(strncmp(out, "! unknown-command", 17) == 0);
}

static void test_app_no_imu_refuses_streams_but_answers(void)
{
    setup(IMU_NONE, false);
    type("stream cal\n");
    CHECK(strncmp(out, "! no-imu", 8) == 0);
    clear();
    type("stream off\n");
    CHECK_STR(out, "= stream off\r\n");
    clear();
    type("info\n");
    CHECK(strstr(out, "imu=none mag=none") != NULL);
}

static void feed_flat_sample(void)
{
    mpu9250_raw_t raw;
    memset(&raw, 0, sizeof raw);
    raw.fresh = true;
    raw.accel[2] = 8192;       /* flat */
    raw.gyro[0] = 328;         /* 10 deg/s about chip X */
    raw.mag[0] = 0;            /* field north and down: AK y = body x, AK z = body z */
    raw.mag[1] = 1334;
    raw.mag[2] = 2668;
    raw.mag_new = true;
    /* records come from the means of whole correction windows */
    for (unsigned i = 0u; i < APP_WINDOW; i++) {
        app_on_sample(&app, &raw, 0u);
    }
}

static void test_app_streams_at_the_set_rate(void)
{
    setup(IMU_MPU9250, true);
    type("rate 20\n");
    type("stream cal\n");
    clear();
    feed_flat_sample();
    int records = 0;
    for (uint32_t t = 0; t < 1000u; t++) {
        const size_t before = out_len;
        app_tick(&app, t);
        if (out_len != before) {
            records++;
        }
    }
    CHECK_EQ_INT(records, 20);
    out[strcspn(out, "\n") + 1u] = '\0';  /* the first record */
    CHECK_STR(out, "ax:0.000,ay:0.000,az:-9.807,gx:10.00,gy:0.00,gz:0.00,mx:200.02,my:0.00,"
                   "mz:400.04\r\n");
}

static void test_app_raw_and_motioncal_records(void)
{
    setup(IMU_MPU9250, true);
    type("stream raw\n");
    feed_flat_sample();
    clear();
    app_tick(&app, 0u);
    CHECK_STR(out, "ax:0,ay:0,az:8192,gx:328,gy:0,gz:0,mx:0,my:1334,mz:2668\r\n");
    type("stream motioncal\n");
    clear();
    app_tick(&app, 1000u);
    /* body frame, accel 8192/g, gyro 16/dps, mag 10/uT */
    CHECK(strncmp(out, "Raw:0,0,-8192,160,0,0,2000,0,4000\r\n", 36) == 0);
}

static void test_app_angles_record_flat_north(void)
{
    setup(IMU_MPU9250, true);
    feed_flat_sample();
    app_tick(&app, 0u);
    CHECK_STR(out, "roll:0.00,pitch:0.00,yaw:0.00,heading:0.00\r\n");
    type("decl 2.5\n");
    clear();
    app_tick(&app, 100u);
    CHECK_STR(out, "roll:0.00,pitch:0.00,yaw:2.50,heading:2.50\r\n");
}

/* gyr_roll of the last sensors record in out, or NAN */
static double last_gyr_roll(void)
{
    const char *p = strstr(out, "gyr_roll:");
    const char *q = p;
    while (q != NULL) {
        p = q;
        q = strstr(p + 1, "gyr_roll:");
    }
    return (p != NULL) ? strtod(p + 9, NULL) : (double)NAN;
}

/* the board rolls at 10 deg/s for n windows, a tick (and so a record at rate 100) after each */
static void roll_windows(unsigned n, uint32_t *t_ms)
{
    for (unsigned i = 0u; i < n; i++) {
        feed_flat_sample();
        *t_ms += 10u;
        app_tick(&app, *t_ms);
    }
}

static void test_app_gyro_reset_restarts_the_gyro_angles(void)
{
    setup(IMU_MPU9250, true);
    type("rate 100\n");
    type("stream sensors\n");
    uint32_t t = 0u;
    roll_windows(101u, &t);   /* 1 s after the first window, which starts the integration */
    const double before = last_gyr_roll();
    clear();
    type("gyro reset\n");
    CHECK_STR(out, "= gyro reset\r\n");
    roll_windows(11u, &t);    /* 0.1 s after the restart */
    const double after = last_gyr_roll();
    printf("# gyro roll at 10 deg/s: %.2f deg after 1 s, %.2f deg 0.1 s after gyro reset\n",
           before, after);
    CHECK(fabs(before - 10.0) < 0.2);
    CHECK(fabs(after - 1.0) < 0.2);
    const char *bad[] = { "gyro\n", "gyro zero\n", "gyro reset now\n" };
    for (unsigned i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        clear();
        type(bad[i]);
        CHECK_STR(out, "! bad-argument gyro reset\r\n");
    }
    /* the gyro angles run only for the sensors stream: selecting it starts them again */
    type("stream angles\n");
    roll_windows(50u, &t);
    type("stream sensors\n");
    clear();
    roll_windows(11u, &t);
    const double selected = last_gyr_roll();
    printf("# 0.1 s after the sensors stream is selected again: gyro roll %.2f deg\n", selected);
    CHECK(fabs(selected - 1.0) < 0.2);
    setup(IMU_NONE, false);
    type("gyro reset\n");
    CHECK(strncmp(out, "! no-imu", 8) == 0);
}

static void test_app_compass_view_follows_the_attitude_and_status(void)
{
    compass_view_t v;
    setup(IMU_MPU9250, true);
    app_compass_view(&app, &v);
    CHECK_EQ_INT(v.heading_d10, -1);           /* no window yet: unknown */
    for (unsigned w = 0u; w < APP_CORRECT_EVERY; w++) {
        feed_flat_sample();
        app_tick(&app, 0u);                    /* the window's work is done here */
    }
    type("decl 2.5\n");
    app_compass_view(&app, &v);
    CHECK_EQ_INT(v.heading_d10, 25);
    CHECK_EQ_INT(v.roll_d10, 0);
    CHECK_EQ_INT(v.pitch_d10, 0);
    CHECK_EQ_INT(v.flags, COMPASS_STREAM);     /* not calibrated, angles stream on */
    type("stream off\n");
    app_compass_view(&app, &v);
    CHECK_EQ_INT(v.flags, 0);
    setup(IMU_MPU9250, false);
    feed_flat_sample();
    app_tick(&app, 0u);
    app_compass_view(&app, &v);
    CHECK_EQ_INT(v.heading_d10, -1);
    CHECK((v.flags & COMPASS_NO_MAG) != 0u);
}

static void test_line_reader_random_bytes_never_overflow(void)
{
    line_reader_t lr;
    line_reader_init(&lr);
    srand(7);
    for (int i = 0; i < 200000; i++) {
        const line_event_t ev = line_reader_feed(&lr, (uint8_t)(rand() & 0xFF));
        CHECK(lr.len <= LINE_READER_MAX);
        if (ev == LINE_READY) {
            CHECK(strlen(lr.buf) <= LINE_READER_MAX);
        }
    }
}

static void test_cmd_parse_numbers_strictly(void)
{
    float v = 0.0f;
    CHECK(cmd_parse_float("12.5", 100.0f, &v) && v == 12.5f);
    CHECK(cmd_parse_float("-.5", 100.0f, &v) && v == -0.5f);
    CHECK(!cmd_parse_float("1e1", 100.0f, &v));   /* no exponents */
    CHECK(!cmd_parse_float("1.2.3", 100.0f, &v));
    CHECK(cmd_parse_float("0.000001", 1.0f, &v) && v > 0.0f && v < 2e-6f);
    CHECK(!cmd_parse_float("-", 100.0f, &v));
    CHECK(!cmd_parse_float(".", 100.0f, &v));
    CHECK(!cmd_parse_float("1x", 100.0f, &v));
    CHECK(!cmd_parse_float("", 100.0f, &v));
    CHECK(cmd_parse_float("0.0000000000000000000000000000001", 1.0f, &v));
    CHECK(cmd_parse_float("123456789012345678901234567890", 1e30f, &v) && v > 1e29f);
}

/* The integer rule as PROTOCOL.md's commands take it, written out plainly for the test: an
 * optional sign, 1 to 9 digits, nothing else, the value within [lo, hi]. */
static bool reference_int(const char *s, long lo, long hi, long *value)
{
    const bool neg = (*s == '-');
    if (neg || *s == '+') {
        s++;
    }
    const size_t n = strlen(s);
    if (n == 0u || n > 9u || strspn(s, "0123456789") != n) {
        return false;
    }
    const long v = neg ? -strtol(s, NULL, 10) : strtol(s, NULL, 10);
    if (v < lo || v > hi) {
        return false;
    }
    *value = v;
    return true;
}

/* rate's 8-bit parser accepts exactly the words of the rule, with their value: every word of up
 * to 5 characters over "0159+-a", and some longer ones, for several ranges */
static void test_cmd_parse_u8_takes_exactly_the_integers_of_the_rule(void)
{
    static const char alphabet[] = "0159+-a";
    static const char *const longer[] = { "000000100", "0000000100", "255", "256", "999999999",
                                          "1000000000", "+100", "-0", "100 ", "" };
    static const uint8_t ranges[][2] = { { 1u, 100u }, { 0u, 255u }, { 0u, 0u }, { 5u, 9u },
                                         { 2u, 15u }, { 100u, 100u } };
    char w[8];
    int bad = 0;
    for (size_t r = 0u; r < sizeof ranges / sizeof ranges[0]; r++) {
        const uint8_t lo = ranges[r][0], hi = ranges[r][1];
        for (long code = 0; code < 7L * 7L * 7L * 7L * 7L * 8L; code++) {
            /* length 0..5, then the characters */
            long c = code;
            const int len = (int)(c % 6);
            c /= 6;
            for (int i = 0; i < len; i++) {
                w[i] = alphabet[c % 7];
                c /= 7;
            }
            w[len] = '\0';
            long n32 = -1;
            uint8_t n8 = 0xAAu;
            const bool a = reference_int(w, lo, hi, &n32);
            const bool b = cmd_parse_u8(w, lo, hi, &n8);
            if (a != b || (a && n32 != (long)n8)) {
                bad++;
            }
        }
        for (size_t i = 0u; i < sizeof longer / sizeof longer[0]; i++) {
            long n32 = -1;
            uint8_t n8 = 0xAAu;
            const bool a = reference_int(longer[i], lo, hi, &n32);
            const bool b = cmd_parse_u8(longer[i], lo, hi, &n8);
            if (a != b || (a && n32 != (long)n8)) {
                bad++;
            }
        }
    }
    CHECK_EQ_INT(bad, 0);
    uint8_t v = 0u;
    CHECK(cmd_parse_u8("100", 1u, 100u, &v) && v == 100u);
    CHECK(!cmd_parse_u8("101", 1u, 100u, &v));
}

int main(void)
{
    RUN(test_app_boot_line_has_every_field);
    RUN(test_app_info_reports_state);
    RUN(test_app_commands_are_case_and_space_insensitive);
    RUN(test_app_unknown_command_gets_its_code);
    RUN(test_app_bad_arguments_change_nothing);
    RUN(test_app_decl_accepts_range_and_confirms);
    RUN(test_app_decl_is_stored_and_survives_reset);
    RUN(test_app_cal_show_and_clear);
    RUN(test_app_motioncal_packet_is_stored_and_echoed);
    RUN(test_app_motioncal_bad_crc_is_refused);
    RUN(test_app_motioncal_bad_crc_keeps_the_stored_calibration);
    RUN(test_app_cal_mag_set_by_hand);
    RUN(test_app_cal_commands_check_the_board);
    RUN(test_app_line_too_long_is_discarded_whole);
    RUN(test_app_noise_then_silence_ends_the_line);
    RUN(test_app_slow_typing_is_never_cut);
    RUN(test_app_no_imu_refuses_streams_but_answers);
    RUN(test_app_streams_at_the_set_rate);
    RUN(test_app_raw_and_motioncal_records);
    RUN(test_app_angles_record_flat_north);
    RUN(test_app_gyro_reset_restarts_the_gyro_angles);
    RUN(test_app_compass_view_follows_the_attitude_and_status);
    RUN(test_line_reader_random_bytes_never_overflow);
    RUN(test_cmd_parse_numbers_strictly);
    RUN(test_cmd_parse_u8_takes_exactly_the_integers_of_the_rule);
    return unit_summary();
}
