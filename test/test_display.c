/**
 * @file test_display.c
 * @brief The OLED screens over the register-file fake: what reaches the SSD1306 is decoded back
 * into a 128x64 picture and compared with the text the screen must show.
 */
#include "display.h"
#include "fake_i2c.h"
#include "gfx.h"
#include "unit.h"

static fake_i2c_t f;
static uint8_t frame[8][128];      /* what the SSD1306 holds after the transfers */
static unsigned page_writes;
static unsigned max_transfer;   /* the longest data transfer */

/* Decode the SSD1306 traffic of page addressing mode (B0+page, column nibbles, 0x40 data). */
static status_t oled_transfer(void *ctx, uint8_t addr, const uint8_t *w, uint8_t wlen,
                              uint8_t *r, uint8_t rlen)
{
    static uint8_t page;
    static uint8_t col;
    (void)ctx;
    (void)r;
    if (addr != 0x3Cu || rlen != 0u || wlen == 0u) {
        return STATUS_NACK;
    }
    if (w[0] == 0x40u && wlen > max_transfer) {
        max_transfer = wlen;   /* data transfers (the set-up is one 26-byte command list) */
    }
    if (w[0] == 0x00u) {
        for (uint8_t i = 1u; i < wlen; i++) {
            if (w[i] >= 0xB0u && w[i] <= 0xB7u) {
                page = (uint8_t)(w[i] - 0xB0u);
            } else if (w[i] <= 0x0Fu && wlen == 4u) {
                col = (uint8_t)((col & 0xF0u) | w[i]);
            } else if (w[i] >= 0x10u && w[i] <= 0x1Fu && wlen == 4u) {
                col = (uint8_t)((col & 0x0Fu) | (uint8_t)((w[i] & 0x0Fu) << 4));
            }
        }
    } else if (w[0] == 0x40u) {
        for (uint8_t i = 1u; i < wlen; i++) {
            frame[page][col] = w[i];
            col = (uint8_t)((col + 1u) & 0x7Fu);
        }
        page_writes++;
    } else {
        return STATUS_BUS;  /* the simulated part aborts on other control bytes */
    }
    return STATUS_OK;
}

static i2c_bus_t oled_bus = { oled_transfer, 0, 0, 0 };

/* Render one text line the way the screen should, into a reference frame. */
static void expect_text(uint8_t ref[8][128], int16_t x, int16_t y, const char *s)
{
    for (uint8_t p = 0u; p < 8u; p++) {
        gfx_page_t pg;
        gfx_page_begin(&pg, p);
        gfx_text(&pg, x, y, s, 1u);
        for (int c = 0; c < 128; c++) {
            ref[p][c] |= pg.buf[c];
        }
    }
}

/* Every pixel of the reference text must be lit in the frame. */
static bool shows(int16_t x, int16_t y, const char *s)
{
    uint8_t ref[8][128];
    memset(ref, 0, sizeof ref);
    expect_text(ref, x, y, s);
    for (int p = 0; p < 8; p++) {
        for (int c = 0; c < 128; c++) {
            if ((frame[p][c] & ref[p][c]) != ref[p][c]) {
                return false;
            }
        }
    }
    return true;
}

static void show_boot(imu_kind_t imu, bool mag, cal_status_t cal)
{
    display_t d;
    mpu9250_t dev;
    memset(frame, 0, sizeof frame);
    memset(&dev, 0, sizeof dev);
    page_writes = 0u;
    dev.imu = imu;
    dev.has_mag = mag;
    display_init(&d, &oled_bus);
    CHECK(d.present);
    display_show_boot(&d, &dev, cal);
}

static void test_display_boot_screen_names_detected_sensors(void)
{
    show_boot(IMU_MPU9250, true, CAL_NONE);
    CHECK_EQ_INT(page_writes, 64);   /* 8 pages of 8 chunks */
    CHECK(shows(0, 0, "marg-firmware"));
    CHECK(shows(0, 16, "IMU mpu9250"));
    CHECK(shows(0, 28, "MAG ak8963"));
    CHECK(shows(0, 40, "CAL none"));
    CHECK(!shows(0, 16, "IMU mpu6500"));
    show_boot(IMU_MPU6500, false, CAL_INVALID);
    CHECK(shows(0, 16, "IMU mpu6500"));
    CHECK(shows(0, 28, "MAG none"));
    CHECK(shows(0, 40, "CAL invalid"));
    show_boot(IMU_NONE, false, CAL_NONE);
    CHECK(shows(0, 16, "IMU none"));
    CHECK(shows(0, 54, "check wiring"));
}

static void test_display_sends_chunks_of_at_most_17_bytes(void)
{
    max_transfer = 0u;
    show_boot(IMU_MPU9250, true, CAL_LOADED);
    /* control byte + 16 columns: a sensor burst never waits behind more than 18 bus bytes */
    CHECK_EQ_INT(max_transfer, 17);
}

/* A fault names its device where the calibration mark is, beside the inverted "!". */
static void test_display_compass_names_the_device_in_fault(void)
{
    display_t d;
    memset(frame, 0, sizeof frame);
    display_init(&d, &oled_bus);
    const compass_view_t v = { 900, 0, 0, COMPASS_CAL | COMPASS_FAULT, "imu" };
    display_show_compass(&d, &v);
    CHECK(shows(COMPASS_PANEL_X, COMPASS_STATUS_Y, "imu"));
    CHECK(!shows(COMPASS_PANEL_X, COMPASS_STATUS_Y, "CAL"));
}

static void test_display_compass_screen(void)
{
    display_t d;
    memset(frame, 0, sizeof frame);
    display_init(&d, &oled_bus);
    const compass_view_t v = { 900, -125, 300, COMPASS_CAL | COMPASS_STREAM, 0 };
    display_show_compass(&d, &v);
    CHECK(shows(COMPASS_PANEL_X, COMPASS_STATUS_Y, "CAL"));
    CHECK(shows(COMPASS_STREAM_X, COMPASS_STATUS_Y, "S"));
    CHECK(shows(COMPASS_PANEL_X, COMPASS_ROLL_Y, "R"));
    CHECK(shows(COMPASS_PANEL_X, COMPASS_PITCH_Y, "P"));
    /* the needle points east (heading 90: north is to the left): the pixel 10 px left of the
     * centre is lit, the one 10 px right is not */
    CHECK((frame[COMPASS_CY / 8][COMPASS_CX - 10] >> (COMPASS_CY % 8)) & 1u);
    CHECK(!((frame[COMPASS_CY / 8][COMPASS_CX + 10] >> (COMPASS_CY % 8)) & 1u));
}

static void test_display_absent_is_marked_and_skipped(void)
{
    display_t d;
    mpu9250_t dev;
    memset(&dev, 0, sizeof dev);
    fake_i2c_init(&f);  /* nothing on this bus */
    display_init(&d, &f.bus);
    CHECK(!d.present);
    const uint16_t before = f.nlog;
    display_show_boot(&d, &dev, CAL_NONE);
    CHECK_EQ_INT(f.nlog, before);  /* no traffic to a display that is not there */
}

static void test_display_cal_screen_shows_faces_left_and_coverage(void)
{
    display_t d;
    calp_t p;
    memset(&p, 0, sizeof p);
    memset(frame, 0, sizeof frame);
    display_init(&d, &oled_bus);
    p.sensor = CALP_ACCEL;
    p.progress = 0x10u | 0x04u | 0x01u;  /* z+, y+ and x+ taken */
    display_show_cal(&d, &p);
    CHECK(shows(0, 0, "CAL ACCEL"));
    CHECK(shows(0, 36, "left x- y- z-"));
    CHECK(!shows(0, 36, "left x+"));
    memset(frame, 0, sizeof frame);
    p.sensor = CALP_MAG;
    p.progress = 5u;  /* 50 % */
    display_show_cal(&d, &p);
    CHECK(shows(0, 0, "CAL MAG"));
    CHECK((frame[4][59] & 0xF0u) == 0xF0u);   /* the bar reaches 60 px ... */
    CHECK((frame[4][61] & 0xF0u) == 0x00u);   /* ... and stops there */
}

int main(void)
{
    RUN(test_display_boot_screen_names_detected_sensors);
    RUN(test_display_sends_chunks_of_at_most_17_bytes);
    RUN(test_display_compass_screen);
    RUN(test_display_compass_names_the_device_in_fault);
    RUN(test_display_absent_is_marked_and_skipped);
    RUN(test_display_cal_screen_shows_faces_left_and_coverage);
    return unit_summary();
}
