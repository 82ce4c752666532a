/**
 * @file compass.c
 * @brief The compass screen. Integer only: the ATmega328P has no FPU, and soft-float sinf
 * would cost more flash than this whole screen, so the card is turned with a quarter-wave
 * sine table in flash.
 *
 * Angles are tenths of a degree, measured clockwise from the top of the screen (the board's
 * nose). A point at angle a and radius r is drawn at (cx + r sin a, cy - r cos a).
 */
#include "compass.h"

#include <stdbool.h>

#include "status.h"

/* round(255 * sin(3 deg * i)), i = 0..30. 3-degree steps taken to the nearest entry put a
 * point of the longest radius (22 px) within 22 * sin(1.5 deg) = 0.6 px of where it belongs,
 * less than the half pixel of rounding the screen adds anyway; 255 (not 127) as full scale
 * because r * sin then needs only the high byte of a 16-bit product. */
static const uint8_t SIN_Q[31] PROGMEM = {
    0u,   13u,  27u,  40u,  53u,  66u,  79u,  91u,  104u, 116u, 127u,
    139u, 150u, 160u, 171u, 180u, 190u, 198u, 206u, 214u, 221u,
    227u, 233u, 238u, 243u, 246u, 249u, 252u, 254u, 255u, 255u,
};

#define FULL_D10    3600u
#define HALF_D10    1800u
#define QUARTER_D10 900u
#define STEP_D10    30u     /* table step, 3 degrees */

/* round(r * sin(a)) for any a >= 0 in tenths (wrapped here); r <= 255 / 2 keeps r * 255 +
 * 128 inside uint16_t. The magnitude is rounded before the sign is applied, so the card is
 * exactly symmetric: a and -a land on mirror-image pixels. */
typedef char compass_step_check[(STEP_D10 == 30u && QUARTER_D10 + STEP_D10 / 2u <= 4708u) ?
                                1 : -1];   /* the multiply in polar() */

static int16_t polar(uint16_t a_d10, uint8_t r)
{
    while (a_d10 >= FULL_D10) {   /* callers pass less than three turns: no division */
        a_d10 -= FULL_D10;
    }
    const bool neg = a_d10 >= HALF_D10;
    if (neg) {
        a_d10 -= HALF_D10;
    }
    if (a_d10 > QUARTER_D10) {
        a_d10 = HALF_D10 - a_d10;
    }
    /* (a + 15) / 30 as a multiply: x * 2185 >> 16 equals x / 30 for every x <= 4708 (a
     * 16 x 16 bit hardware product instead of a division of about 200 cycles; its high half
     * needs no shift) */
    const uint8_t s = PGM_READ_U8(
        &SIN_Q[(uint16_t)(((uint32_t)(a_d10 + STEP_D10 / 2u) * 2185u) >> 16)]);
    const int16_t m = (int16_t)(((uint16_t)r * s + 128u) >> 8);
    return neg ? (int16_t)-m : m;
}

NOINLINE void compass_text_P(gfx_page_t *pg, uint8_t x, uint8_t y, const char *s)
{
    gfx_text_draw(pg, x, y, s, 1u | GFX_TEXT_FLASH);
}

/* Decimal digits of m written backwards, ending just before p, at least min_digits of them
 * (zero-padded); returns the first character. Building from the end needs no length pass. */
static NOINLINE char *digits_before(char *p, uint16_t m, uint8_t min_digits)
{
    do {
        *--p = (char)('0' + m % 10u);
        m /= 10u;
        if (min_digits > 0u) {
            min_digits--;
        }
    } while (m != 0u || min_digits != 0u);
    return p;
}

/* The page of row y, and how many pages after it a line of text from row y reaches. */
#define PAGE_OF(y) ((uint8_t)((y) / GFX_PAGE_ROWS))
#define ROW_PAGES(y) ((uint8_t)(PAGE_OF((y) + GFX_FONT_H - 1) - PAGE_OF(y)))

/* "<label>" at the panel's left edge and v / 10 as "-12.3" plus a degree sign, right-aligned
 * on the screen edge so the decimal points of roll and pitch line up. The magnitude is taken
 * in uint16_t so that INT16_MIN prints too, and the sign is tested on v itself so that -0.5
 * keeps its minus (v / 10 alone would lose it). */
static void angle_line(gfx_page_t *pg, uint8_t y, const char *label_P, int16_t v)
{
    char buf[9];            /* "-3276.8" GFX_STR_DEGREE and the NUL */
    char *const end = &buf[sizeof buf - 1u];
    char *p = end;
    *p = '\0';
    *--p = (char)GFX_CHAR_DEGREE;
    const uint16_t m = (v < 0) ? (uint16_t)(0u - (uint16_t)v) : (uint16_t)v;
    *--p = (char)('0' + m % 10u);
    *--p = '.';
    p = digits_before(p, (uint16_t)(m / 10u), 1u);
    if (v < 0) {
        *--p = '-';
    }
    compass_text_P(pg, COMPASS_PANEL_X, y, label_P);
    gfx_text(pg, (int16_t)(GFX_WIDTH - GFX_FONT_ADVANCE * (end - p)), y, p, 1u);
}

static void status_marks(gfx_page_t *pg, const compass_view_t *v)
{
    const uint8_t flags = v->flags;
    /* the marks and the fault's inverted cell (8 rows from a page boundary) lie in one page:
     * the other pages skip the calls, which would draw nothing there */
#if (COMPASS_STATUS_Y % GFX_PAGE_ROWS) != 0
#error "status marks must start on a page boundary"
#endif
    if (pg->page != (uint8_t)(COMPASS_STATUS_Y / GFX_PAGE_ROWS)) {
        return;
    }
    /* "CAL" is the end of "UNCAL" */
    const char *cal = PSTR("UNCAL");
    if ((flags & COMPASS_CAL) != 0u) {
        cal += 2;
    }
    if ((flags & COMPASS_FAULT) != 0u && v->fault_P != 0) {
        cal = v->fault_P;   /* which device: "imu", "mag", "oled" or "i2c" */
    }
    compass_text_P(pg, COMPASS_PANEL_X, COMPASS_STATUS_Y, cal);
    if ((flags & COMPASS_FAULT) != 0u) {
        /* white on black: a fault is the one mark that must catch the eye */
        compass_text_P(pg, COMPASS_FAULT_X, COMPASS_STATUS_Y, PSTR("!"));
        gfx_invert_rect(pg, COMPASS_FAULT_X - 1, COMPASS_STATUS_Y, GFX_FONT_W + 2,
                        GFX_FONT_H + 1);
    }
    if ((flags & COMPASS_STREAM) != 0u) {
        compass_text_P(pg, COMPASS_STREAM_X, COMPASS_STATUS_Y, PSTR("S"));
    }
}

/* The card: N/E/S/W upright at their turned positions, and a needle from the centre to north.
 * north_d10 is the screen angle of north, -heading taken into 1..3600. A point at angle a is
 * (r sin a, -r cos a) from the centre. One loop for all five: the letters a quarter turn apart,
 * then, a full turn on (polar() wraps it), the needle's tip at the needle's length. */
static void card(gfx_page_t *pg, uint16_t north_d10)
{
    static const char LETTERS[] PROGMEM = "N\0E\0S\0W";
    uint16_t a = north_d10;
    uint8_t r = COMPASS_LETTER_R;
    for (uint8_t k = 0u;; k++) {
        const int16_t dx = polar(a, r);
        const int16_t dy = (int16_t)-polar((uint16_t)(a + QUARTER_D10), r);
        if (k == 4u) {
            gfx_line(pg, COMPASS_CX, COMPASS_CY, (int16_t)(COMPASS_CX + dx),
                     (int16_t)(COMPASS_CY + dy), true);
            break;
        }
        /* glyph cell centred on the point: 5 x 7 cell, so 2 columns left and 3 rows up (the
         * cell stays inside the rose: positions fit a byte) */
        compass_text_P(pg, (uint8_t)(COMPASS_CX - 2 + dx), (uint8_t)(COMPASS_CY - 3 + dy),
                       &LETTERS[2u * k]);
        a = (uint16_t)(a + QUARTER_D10);
        if (k == 3u) {
            r = COMPASS_NEEDLE_R;
        }
    }
    gfx_fill_circle(pg, COMPASS_CX, COMPASS_CY, 2, true);
}

void compass_scene(gfx_page_t *pg, const compass_view_t *v)
{
    gfx_circle(pg, COMPASS_CX, COMPASS_CY, COMPASS_ROSE_R, true);
    /* lubber mark: the board's nose, fixed at the top of the rose */
    gfx_vline(pg, COMPASS_CX, COMPASS_CY - COMPASS_ROSE_R + 1, 3, true);
    status_marks(pg, v);
    /* the heading: "---" from flash, or the digits from RAM, drawn by one call (every text
     * and the card only set pixels, so the order they are drawn in does not matter) */
    const char *hdg = PSTR("---");
    uint8_t mode = COMPASS_HDG_SCALE | GFX_TEXT_FLASH;
    char buf[4];
    if (v->heading_d10 >= 0 && (v->flags & COMPASS_NO_MAG) == 0u) {
        const uint16_t h = (uint16_t)v->heading_d10 % FULL_D10;
        card(pg, (uint16_t)(FULL_D10 - h));      /* 1..3600: polar() wraps 3600 to 0 */
        /* whole degrees, rounded; 359.5 and up rounds to 360, shown as 000 */
        uint16_t deg = (uint16_t)((h + 5u) / 10u);
        if (deg >= 360u) {
            deg = 0u;
        }
        buf[3] = '\0';
        hdg = digits_before(&buf[3], deg, 3u);
        mode = COMPASS_HDG_SCALE;
        compass_text_P(pg, COMPASS_DEG_X, COMPASS_HDG_Y, PSTR(GFX_STR_DEGREE));
    }
    gfx_text_draw(pg, COMPASS_PANEL_X, COMPASS_HDG_Y, hdg, mode);
    /* roll and pitch only on the pages their rows lie on: the digits cost more than drawing
     * them does (a page off a text's rows draws nothing of it) */
    const uint8_t page = pg->page;
    if ((uint8_t)(page - PAGE_OF(COMPASS_ROLL_Y)) <= ROW_PAGES(COMPASS_ROLL_Y)) {
        angle_line(pg, COMPASS_ROLL_Y, PSTR("R"), v->roll_d10);
    }
    if ((uint8_t)(page - PAGE_OF(COMPASS_PITCH_Y)) <= ROW_PAGES(COMPASS_PITCH_Y)) {
        angle_line(pg, COMPASS_PITCH_Y, PSTR("P"), v->pitch_d10);
    }
}
