/**
 * @file test_fault.c
 * @brief The @fault events (fault.c) and the app's checks of the sensor data: saturated
 * readings, the AK8963's overflow flag, a stuck IMU, a field that stopped changing, and the
 * restart of the estimates when the samples stop (app.c).
 */
#include <stdlib.h>
#include "app.h"
#include "fault.h"
#include "term.h"
#include "fake_nvm.h"
#include "unit.h"

#define out unit_out
#define clear unit_out_clear

static mpu9250_t dev;
static app_t app;
/* the EEPROM (test/fakes/fake_nvm.c) */
#define eeprom fake_nvm_bytes
#define nvm fake_nvm
static uint32_t now_ms;
static uint32_t rng = 12345u;


static void setup(bool has_mag)
{
    memset(&dev, 0, sizeof dev);
    dev.imu = IMU_MPU9250;
    dev.has_mag = has_mag;
    dev.asa[0] = dev.asa[1] = dev.asa[2] = 128u;
    dev.cfg = MPU9250_CONFIG_DEFAULT;
    term_init(unit_sink);
    memset(eeprom, 0xFF, sizeof eeprom);
    app_init(&app, &dev, &nvm);
    now_ms = 0u;
    clear();
}

/* a few counts of noise */
static int16_t noise(void)
{
    rng = rng * 1103515245u + 12345u;
    return (int16_t)((int32_t)((rng >> 16) % 7u) - 3);
}

typedef struct {
    bool imu_noise;     /* accelerometer and gyro noise (else the same bytes every sample) */
    bool mag_noise;     /* a new, different field every 10 ms (else the same) */
    int16_t accel_x;    /* the accelerometer's x, before noise */
    bool overflow;      /* the AK8963's HOFL with every field */
} feed_t;

/* @p ms milliseconds of 1 kHz samples, board flat, the app's loop after each */
static void run(const feed_t *f, uint32_t ms)
{
    for (uint32_t i = 0u; i < ms; i++) {
        mpu9250_raw_t raw;
        memset(&raw, 0, sizeof raw);
        raw.fresh = true;
        raw.accel[0] = f->accel_x;
        raw.accel[2] = 8192;    /* 1 g at +-4 g */
        raw.mag[0] = 200;
        raw.mag[2] = -300;
        if (f->imu_noise) {
            for (int k = 0; k < 3; k++) {
                raw.accel[k] = (int16_t)(raw.accel[k] + noise());
                raw.gyro[k] = noise();
            }
        }
        now_ms++;
        if (now_ms % 10u == 0u) {
            if (f->mag_noise) {
                raw.mag[0] = (int16_t)(raw.mag[0] + noise());
                raw.mag[1] = (int16_t)(now_ms / 10u % 2u);   /* never twice the same */
            }
            raw.mag_new = f->mag_noise;
            raw.mag_overflow = f->overflow;
        }
        app_on_sample(&app, &raw, now_ms);
        app_tick(&app, now_ms);
    }
}

static int count(const char *text)
{
    int n = 0;
    for (const char *p = out; (p = strstr(p, text)) != NULL; p += strlen(text)) {
        n++;
    }
    return n;
}

static void test_fault_is_reported_once_and_ended_by_its_reason(void)
{
    fault_t f;
    memset(&f, 0, sizeof f);
    term_init(unit_sink);
    clear();
    CHECK(fault_first_P(&f) == NULL);
    fault_raise(&f, FAULT_IMU, FAULT_NO_ANSWER);
    fault_raise(&f, FAULT_IMU, FAULT_NO_ANSWER);
    fault_raise(&f, FAULT_IMU, FAULT_STUCK);     /* the first reason stands */
    CHECK_STR(out, "@fault imu no-answer\r\n");
    CHECK(fault_on(&f, FAULT_IMU));
    CHECK_STR(fault_first_P(&f), "imu");
    clear();
    fault_end(&f, FAULT_IMU, FAULT_STUCK);       /* not the one in force */
    fault_end(&f, FAULT_MAG, FAULT_NONE);        /* none in force */
    CHECK_STR(out, "");
    fault_end(&f, FAULT_IMU, FAULT_NO_ANSWER);
    fault_end(&f, FAULT_IMU, FAULT_NO_ANSWER);
    CHECK_STR(out, "@fault clear imu\r\n");
    CHECK(!fault_on(&f, FAULT_IMU));
    clear();
    fault_raise(&f, FAULT_OLED, FAULT_NO_ANSWER);
    fault_raise(&f, FAULT_I2C, FAULT_SDA_LOW);
    fault_raise(&f, FAULT_MAG, FAULT_OVERFLOW);
    CHECK_STR(out, "@fault oled no-answer\r\n@fault i2c sda-low\r\n@fault mag overflow\r\n");
    CHECK_STR(fault_first_P(&f), "i2c");
    clear();
    fault_end(&f, FAULT_I2C, FAULT_NONE);        /* any reason */
    CHECK_STR(out, "@fault clear i2c\r\n");
    CHECK_STR(fault_first_P(&f), "mag");
}

/* A live board with noise: no fault at all, over many seconds. */
static void test_fault_none_on_a_healthy_board(void)
{
    setup(true);
    const feed_t f = { true, true, 0, false };
    run(&f, 10000u);
    CHECK_EQ_INT(count("@fault"), 0);
}

/* A noise-free board at rest (the simulator's ideal sensors) is steady everywhere: nothing
 * tells a stuck sensor from a still one, so nothing is reported. */
static void test_fault_none_on_a_noise_free_board_at_rest(void)
{
    setup(true);
    const feed_t f = { false, false, 0, false };
    run(&f, 5000u);
    CHECK_EQ_INT(count("@fault"), 0);
}

static void test_fault_saturated_reading_is_reported_and_ends(void)
{
    setup(true);
    feed_t f = { true, true, 0, false };
    run(&f, 500u);
    f.accel_x = INT16_MAX;   /* +4 g and more */
    f.imu_noise = false;
    run(&f, 20u);
    CHECK_EQ_INT(count("@fault imu saturated\r\n"), 1);
    f.imu_noise = true;
    f.accel_x = 0;
    run(&f, APP_FAULT_HOLD_MS - 50u);
    CHECK_EQ_INT(count("@fault clear imu"), 0);   /* held a little */
    run(&f, 100u);
    CHECK_EQ_INT(count("@fault clear imu\r\n"), 1);
    /* the other end of the range too */
    clear();
    f.imu_noise = false;
    f.accel_x = INT16_MIN;
    run(&f, 20u);
    CHECK_EQ_INT(count("@fault imu saturated\r\n"), 1);
}

static void test_fault_stuck_imu_while_the_field_lives(void)
{
    setup(true);
    feed_t f = { true, true, 0, false };
    run(&f, 500u);
    f.imu_noise = false;     /* the same bytes from now on, the field still changing */
    run(&f, APP_STUCK_MS - 20u);
    CHECK_EQ_INT(count("@fault"), 0);
    run(&f, 40u);
    CHECK_EQ_INT(count("@fault imu stuck\r\n"), 1);
    run(&f, 2000u);
    CHECK_EQ_INT(count("@fault"), 1);
    f.imu_noise = true;
    run(&f, 20u);
    CHECK_EQ_INT(count("@fault clear imu\r\n"), 1);
}

static void test_fault_stopped_field_while_the_imu_lives(void)
{
    setup(true);
    feed_t f = { true, true, 0, false };
    run(&f, 500u);
    f.mag_noise = false;     /* no new field from now on */
    run(&f, APP_STUCK_MS - 20u);
    CHECK_EQ_INT(count("@fault"), 0);
    run(&f, 40u);
    CHECK_EQ_INT(count("@fault mag stopped\r\n"), 1);
    f.mag_noise = true;
    run(&f, 20u);
    CHECK_EQ_INT(count("@fault clear mag\r\n"), 1);
    /* without a magnetometer there is no field to stop */
    setup(false);
    f.mag_noise = false;
    run(&f, 3000u);
    CHECK_EQ_INT(count("@fault"), 0);
}

static void test_fault_mag_overflow_is_reported_and_its_field_unused(void)
{
    setup(true);
    feed_t f = { true, true, 0, false };
    run(&f, 500u);
    const float before = app.mag_ut[0];
    f.overflow = true;
    run(&f, 50u);
    CHECK_EQ_INT(count("@fault mag overflow\r\n"), 1);
    CHECK(app.mag_ut[0] == before);   /* the flagged fields never reach the estimates */
    f.overflow = false;
    run(&f, APP_FAULT_HOLD_MS + 20u);
    CHECK_EQ_INT(count("@fault clear mag\r\n"), 1);
}

/* When the samples stop (a fault of the bus or the IMU) the records stop with them, and the
 * estimates start over from the samples that come back: no stale angles, no made-up ones. */
static void test_fault_restart_stops_the_records_until_samples_come(void)
{
    setup(true);
    app_run_line(&app, (char[]){ "rate 100" });
    feed_t f = { true, true, 0, false };
    run(&f, 1000u);
    CHECK(count("roll:") > 50);
    app_sensors_restarted(&app);
    CHECK((app.fus.flags & FUSION_FLAG_INIT) == 0u);
    clear();
    for (int i = 0; i < 500; i++) {   /* half a second with no samples */
        now_ms++;
        app_tick(&app, now_ms);
    }
    CHECK_EQ_INT(count("roll:"), 0);
    run(&f, 1000u);
    CHECK(count("roll:") > 50);
    CHECK((app.fus.flags & FUSION_FLAG_INIT) != 0u);
}

/* A set-up that finds no magnetometer any more: mag no-answer, and back when it is found. */
static void test_fault_magnetometer_lost_in_a_new_set_up(void)
{
    setup(true);
    dev.has_mag = false;
    app_sensors_restarted(&app);
    CHECK_STR(out, "@fault mag no-answer\r\n");
    CHECK(!app.mag_fitted);
    clear();
    dev.has_mag = true;
    app_sensors_restarted(&app);
    CHECK_STR(out, "@fault clear mag\r\n");
    CHECK(app.mag_fitted);
}

static void test_fault_compass_view_names_the_device(void)
{
    setup(true);
    compass_view_t v;
    app_compass_view(&app, &v);
    CHECK((v.flags & COMPASS_FAULT) == 0u);
    fault_raise(&app.fault, FAULT_OLED, FAULT_NO_ANSWER);
    fault_raise(&app.fault, FAULT_MAG, FAULT_STOPPED);
    app_compass_view(&app, &v);
    CHECK((v.flags & COMPASS_FAULT) != 0u);
    CHECK_STR(v.fault_P, "mag");
}

int main(void)
{
    RUN(test_fault_is_reported_once_and_ended_by_its_reason);
    RUN(test_fault_none_on_a_healthy_board);
    RUN(test_fault_none_on_a_noise_free_board_at_rest);
    RUN(test_fault_saturated_reading_is_reported_and_ends);
    RUN(test_fault_stuck_imu_while_the_field_lives);
    RUN(test_fault_stopped_field_while_the_imu_lives);
    RUN(test_fault_mag_overflow_is_reported_and_its_field_unused);
    RUN(test_fault_restart_stops_the_records_until_samples_come);
    RUN(test_fault_magnetometer_lost_in_a_new_set_up);
    RUN(test_fault_compass_view_names_the_device);
    return unit_summary();
}
