/**
 * @file display.c
 * @brief Screens. Each screen is a scene function run once per page (8 times per frame): the
 * gfx primitives clip to the page, so no frame buffer is needed.
 */
#include "display.h"

#include <stddef.h>

#include "pgm.h"
#include "profile.h"
#include "ssd1306.h"

#ifndef FW_VERSION
#define FW_VERSION "0.0.0"
#endif

typedef void (*scene_fn)(gfx_page_t *pg, const void *arg);

/* Data bytes per transfer. 16 make 18 bus bytes with the address and the control byte, 405 us
 * at 400 kHz: short enough that a sensor burst waiting behind one still starts well inside
 * the MPU9250's 1 ms sample period. */
#define DISPLAY_CHUNK 16u

/* Render one page and send it in chunks. The page buffer lives on the stack only while its
 * page is drawn and sent (the 2 KB of SRAM have no room for a buffer that sits idle between
 * frames). Each chunk goes out with its control byte written over the byte before it, which
 * the previous chunk has already sent (the first chunk's is the slot before the page). */
static NOINLINE status_t draw_page(const i2c_bus_t *bus, scene_fn scene, const void *arg,
                                   uint8_t page)
{
    struct {
        uint8_t ctrl;
        gfx_page_t pg;
    } out;
    PROFILE_MARK(PROFILE_PAGE);
    gfx_page_begin(&out.pg, page);
    scene(&out.pg, arg);
    PROFILE_MARK(PROFILE_PAGE | PROFILE_END);
    status_t st = ssd1306_select_page(bus, page);
    uint8_t *chunk = &out.ctrl;
    for (uint8_t k = 0u; k < GFX_WIDTH / DISPLAY_CHUNK && st == STATUS_OK; k++) {
        *chunk = SSD1306_CTRL_DATA;
        st = bus->transfer(bus->ctx, SSD1306_ADDR, chunk, DISPLAY_CHUNK + 1u, 0, 0u);
        chunk += DISPLAY_CHUNK;
    }
    return st;
}

static NOINLINE void display_draw(display_t *d, scene_fn scene, const void *arg, bool hook)
{
    for (uint8_t page = 0u; page < GFX_PAGES && d->present; page++) {
        if (draw_page(d->bus, scene, arg, page) != STATUS_OK) {
            d->present = false;
        } else if (hook && d->between_pages != NULL && !d->between_pages()) {
            return;
        }
    }
}

void display_init(display_t *d, const i2c_bus_t *bus)
{
    d->bus = bus;
    d->between_pages = 0;
    d->present = (ssd1306_init(bus) == STATUS_OK);
}

typedef struct {
    const mpu9250_t *imu;
    cal_status_t cal;
} boot_info_t;

static void scene_boot(gfx_page_t *pg, const void *arg)
{
    const boot_info_t *info = (const boot_info_t *)arg;
    static const char CAL_TEXT[][8] PROGMEM = { "none", "loaded", "invalid" };
    gfx_text_P(pg, 0, 0, PSTR("marg-firmware"), 1u);
    gfx_text_P(pg, 86, 0, PSTR(FW_VERSION), 1u);
    gfx_hline(pg, 0, 10, GFX_WIDTH, true);
    uint8_t w = gfx_text_P(pg, 0, 16, PSTR("IMU "), 1u);
    gfx_text_P(pg, (int16_t)w, 16, mpu9250_imu_name_P(info->imu->imu), 1u);
    w = gfx_text_P(pg, 0, 28, PSTR("MAG "), 1u);
    gfx_text_P(pg, (int16_t)w, 28, info->imu->has_mag ? PSTR("ak8963") : PSTR("none"), 1u);
    w = gfx_text_P(pg, 0, 40, PSTR("CAL "), 1u);
    gfx_text_P(pg, (int16_t)w, 40, CAL_TEXT[info->cal], 1u);
    if (info->imu->imu == IMU_NONE) {
        gfx_text_P(pg, 0, 54, PSTR("check wiring"), 1u);
    }
}

static void scene_cal(gfx_page_t *pg, const void *arg)
{
    const calp_t *p = (const calp_t *)arg;
    static const char TITLE[][10] PROGMEM = { "CAL GYRO", "CAL ACCEL", "CAL MAG" };
    static const char HINT[][16] PROGMEM = { "keep still", "each face still", "tumble" };
    const uint8_t s = (uint8_t)((uint8_t)(p->sensor - 1u) % 3u);
    gfx_text_P(pg, 0, 0, TITLE[s], 1u);
    gfx_text_P(pg, 0, 20, HINT[s], 1u);
    if (p->sensor == CALP_ACCEL) {
        uint8_t w = gfx_text_P(pg, 0, 36, PSTR("left"), 1u);
        for (uint8_t f = 0u; f < 6u; f++) {
            if ((p->progress & (1u << f)) == 0u) {
                w = (uint8_t)(w + 6u);
                w = (uint8_t)(w + gfx_text_P(pg, (int16_t)w, 36, calp_face_name_P(f), 1u));
            }
        }
    } else if (p->sensor == CALP_MAG) {
        /* coverage as a bar, 12 pixels per 10 % */
        for (int16_t y = 36; y < 44; y++) {
            gfx_hline(pg, 0, y, (int16_t)(p->progress * 12u), true);
        }
    }
}

NOINLINE void display_show_cal(display_t *d, const calp_t *p)
{
    display_draw(d, scene_cal, p, false);
}

static void scene_compass(gfx_page_t *pg, const void *arg)
{
    compass_scene(pg, (const compass_view_t *)arg);
}

NOINLINE void display_show_compass(display_t *d, const compass_view_t *view)
{
    display_draw(d, scene_compass, view, true);
}

NOINLINE void display_show_boot(display_t *d, const mpu9250_t *imu, cal_status_t cal)
{
    const boot_info_t info = { imu, cal };
    display_draw(d, scene_boot, &info, false);
}
