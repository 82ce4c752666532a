/**
 * @file display.c
 * @brief Screens. Each screen is a scene function run once per page (8 times per frame): the
 * gfx primitives clip to the page, so no frame buffer is needed.
 */
#include "display.h"

#include <stddef.h>

#include "cmd_parse.h"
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
 * frames). The page selection goes first from the bytes before the page; each chunk then goes
 * out with its control byte written over the byte before it, which the previous transfer has
 * already sent (the first chunk's is the selection's last byte). */
static NOINLINE status_t draw_page(const i2c_bus_t *bus, scene_fn scene, const void *arg,
                                   uint8_t page)
{
    struct {
        uint8_t select[SSD1306_SELECT_LEN];  /* the last byte is then the chunks' control byte */
        gfx_page_t pg;
    } out;
    PROFILE_MARK(PROFILE_PAGE);
    gfx_page_begin(&out.pg, page);
    scene(&out.pg, arg);
    PROFILE_MARK(PROFILE_PAGE | PROFILE_END);
    ssd1306_select_cmd(out.select, page);
    uint8_t *chunk = out.select;
    uint8_t len = SSD1306_SELECT_LEN;
    for (;;) {
        const status_t st = bus->transfer(bus->ctx, SSD1306_ADDR, chunk, len, 0, 0u);
        /* the last byte sent: after the last chunk, the page's last column */
        chunk += len - 1u;
        if (st != STATUS_OK || chunk == &out.pg.buf[GFX_WIDTH - 1u]) {
            return st;
        }
        *chunk = SSD1306_CTRL_DATA;
        len = DISPLAY_CHUNK + 1u;
    }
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

bool display_probe(display_t *d)
{
    d->present = (ssd1306_init(d->bus) == STATUS_OK);
    return d->present;
}

void display_init(display_t *d, const i2c_bus_t *bus)
{
    d->bus = bus;
    d->between_pages = 0;
    (void)display_probe(d);
}

/* The boot screen's values (IMU, MAG, CAL), chosen once for its eight pages */
typedef struct {
    const char *value_P[3];
    bool no_imu;
} boot_info_t;

static void scene_boot(gfx_page_t *pg, const void *arg)
{
    const boot_info_t *info = (const boot_info_t *)arg;
    /* the labels are 3 characters and a space: every value starts at column 24 */
    static const char LABELS[] PROGMEM = "IMU\0MAG\0CAL";
    compass_text_P(pg, 0u, 0u, PSTR("marg-firmware"));
    compass_text_P(pg, 86u, 0u, PSTR(FW_VERSION));
    gfx_hline(pg, 0, 10, GFX_WIDTH, true);
    for (uint8_t i = 0u; i < 3u; i++) {
        const uint8_t y = (uint8_t)(16u + 12u * i);
        compass_text_P(pg, 0u, y, &LABELS[4u * i]);
        compass_text_P(pg, 4u * GFX_FONT_ADVANCE, y, info->value_P[i]);
    }
    if (info->no_imu) {
        compass_text_P(pg, 0u, 54u, PSTR("check wiring"));
    }
}

static void scene_cal(gfx_page_t *pg, const void *arg)
{
    const calp_t *p = (const calp_t *)arg;
    static const char TITLE[] PROGMEM = "CAL GYRO\0CAL ACCEL\0CAL MAG";
    static const char HINT[] PROGMEM = "keep still\0each face still\0tumble";
    const uint8_t s = (uint8_t)((uint8_t)(p->sensor - 1u) % 3u);
    compass_text_P(pg, 0u, 0u, cmd_list_word_P(TITLE, s));
    compass_text_P(pg, 0u, 20u, cmd_list_word_P(HINT, s));
    if (p->sensor == CALP_ACCEL) {
        /* "left" and the faces still to take, each after a space */
        uint8_t x = 4u * GFX_FONT_ADVANCE;
        compass_text_P(pg, 0u, 36u, PSTR("left"));
        uint8_t bit = 1u;
        for (uint8_t f = 0u; f < 6u; f++, bit = (uint8_t)(bit << 1)) {
            if ((p->progress & bit) == 0u) {
                compass_text_P(pg, (uint8_t)(x + GFX_FONT_ADVANCE), 36u, calp_face_name_P(f));
                x = (uint8_t)(x + 3u * GFX_FONT_ADVANCE);
            }
        }
    } else if (p->sensor == CALP_MAG) {
        /* coverage as a bar, 12 pixels per 10 % */
        gfx_fill_rect(pg, 0, 36, (int16_t)(p->progress * 12u), 8, true);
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
    const boot_info_t info = { { mpu9250_imu_name_P(imu->imu), app_mag_name_P(imu->has_mag),
                                 app_cal_name_P(cal) },
                               imu->imu == IMU_NONE };
    display_draw(d, scene_boot, &info, false);
}
