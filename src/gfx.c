/**
 * @file gfx.c
 * @brief Page-buffer drawing: every primitive clips to the screen and to the 8 rows of the
 * page being drawn, so one scene function run over the 8 pages builds the whole picture.
 *
 * Cost model (AVR): each call is made once per page, so primitives first reject pages they
 * cannot touch, then work with whole column bytes where they can (spans, rectangles, text at
 * scale 1) and fall back to single pixels only for lines and circle outlines.
 */
#include "gfx.h"

#include <string.h>

/* Lines and circles keep their arithmetic in int16_t: with coordinates in +-8192 every
 * difference stays below 16384 and Bresenham's doubled error below 32768. */
#define COORD_MIN (-8192)
#define COORD_MAX 8191

enum { OP_CLEAR = 0, OP_SET = 1, OP_XOR = 2 };

static int16_t page_top(const gfx_page_t *pg)
{
    return (int16_t)((int16_t)pg->page * GFX_PAGE_ROWS);
}

static bool coord_ok(int16_t v)
{
    return v >= COORD_MIN && v <= COORD_MAX;
}

/* Bits r0..r1-1 of a page byte, 0 <= r0 < r1 <= 8. */
static uint8_t rows_mask(uint8_t r0, uint8_t r1)
{
    return (uint8_t)(((1u << (r1 - r0)) - 1u) << r0);
}

/* The common core of spans and rectangles: one row mask, applied to a run of columns. The
 * clipping keeps every sum inside int16_t for any arguments (sizes are positive first). */
static void area(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, uint8_t op)
{
    if (w <= 0 || h <= 0) {
        return;
    }
    if (x < 0) {
        w = (int16_t)(w + x);
        x = 0;
    }
    if (y < 0) {
        h = (int16_t)(h + y);
        y = 0;
    }
    if (w <= 0 || h <= 0 || x >= GFX_WIDTH || y >= GFX_HEIGHT) {
        return;
    }
    if (w > GFX_WIDTH - x) {
        w = (int16_t)(GFX_WIDTH - x);
    }
    if (h > GFX_HEIGHT - y) {
        h = (int16_t)(GFX_HEIGHT - y);
    }
    int16_t r0 = (int16_t)(y - page_top(pg));
    int16_t r1 = (int16_t)(r0 + h);
    if (r0 < 0) {
        r0 = 0;
    }
    if (r1 > GFX_PAGE_ROWS) {
        r1 = GFX_PAGE_ROWS;
    }
    if (r0 >= r1) {
        return;
    }
    /* one loop body for all three operations: byte = (byte & keep) ^ flip */
    const uint8_t mask = rows_mask((uint8_t)r0, (uint8_t)r1);
    const uint8_t keep = (op == OP_XOR) ? 0xFFu : (uint8_t)~mask;
    const uint8_t flip = (op == OP_CLEAR) ? 0u : mask;
    uint8_t *b = &pg->buf[x];
    for (uint8_t n = (uint8_t)w; n != 0u; n--, b++) {
        *b = (uint8_t)((*b & keep) ^ flip);
    }
}

/* One pixel, page top already known (the hot path of lines and circles). */
static void plot(gfx_page_t *pg, int16_t x, int16_t y, int16_t top, bool on)
{
    if (x < 0 || x >= GFX_WIDTH || y < top || y >= top + GFX_PAGE_ROWS) {
        return;
    }
    const uint8_t bit = (uint8_t)(1u << (uint8_t)(y - top));
    if (on) {
        pg->buf[x] |= bit;
    } else {
        pg->buf[x] &= (uint8_t)~bit;
    }
}

void gfx_page_begin(gfx_page_t *pg, uint8_t page)
{
    memset(pg->buf, 0, sizeof pg->buf);
    pg->page = page;
}

void gfx_pixel(gfx_page_t *pg, int16_t x, int16_t y, bool on)
{
    plot(pg, x, y, page_top(pg), on);
}

void gfx_hline(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, bool on)
{
    area(pg, x, y, w, 1, on ? OP_SET : OP_CLEAR);
}

void gfx_vline(gfx_page_t *pg, int16_t x, int16_t y, int16_t h, bool on)
{
    area(pg, x, y, 1, h, on ? OP_SET : OP_CLEAR);
}

void gfx_fill_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, bool on)
{
    area(pg, x, y, w, h, on ? OP_SET : OP_CLEAR);
}

void gfx_invert_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h)
{
    area(pg, x, y, w, h, OP_XOR);
}

void gfx_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, bool on)
{
    if (w <= 0 || h <= 0 || x >= GFX_WIDTH || y >= GFX_HEIGHT) {
        return;
    }
    const uint8_t op = on ? OP_SET : OP_CLEAR;
    area(pg, x, y, w, 1, op);
    /* the far edges only where they exist and their coordinate fits int16_t (beyond that
     * they are off the screen anyway) */
    if (h > 1 && y <= INT16_MAX - (h - 1)) {
        area(pg, x, (int16_t)(y + h - 1), w, 1, op);
    }
    if (h > 2) {
        /* the sides without the corners */
        area(pg, x, (int16_t)(y + 1), 1, (int16_t)(h - 2), op);
        if (w > 1 && x <= INT16_MAX - (w - 1)) {
            area(pg, (int16_t)(x + w - 1), (int16_t)(y + 1), 1, (int16_t)(h - 2), op);
        }
    }
}

void gfx_line(gfx_page_t *pg, int16_t x0, int16_t y0, int16_t x1, int16_t y1, bool on)
{
    if (!coord_ok(x0) || !coord_ok(y0) || !coord_ok(x1) || !coord_ok(y1)) {
        return;
    }
    /* Draw top to bottom (left to right when level): the pixels do not depend on the order
     * the caller gave, and the walk can stop below the page. */
    if (y0 > y1 || (y0 == y1 && x0 > x1)) {
        int16_t t = x0;
        x0 = x1;
        x1 = t;
        t = y0;
        y0 = y1;
        y1 = t;
    }
    if (y0 == y1) {
        gfx_hline(pg, x0, y0, (int16_t)(x1 - x0 + 1), on);
        return;
    }
    if (x0 == x1) {
        gfx_vline(pg, x0, y0, (int16_t)(y1 - y0 + 1), on);
        return;
    }
    const int16_t top = page_top(pg);
    const int16_t bottom = (int16_t)(top + GFX_PAGE_ROWS);
    if (y1 < top || y0 >= bottom) {
        return;
    }
    if ((x0 < 0 && x1 < 0) || (x0 >= GFX_WIDTH && x1 >= GFX_WIDTH)) {
        return;
    }
    const int16_t dx = (x1 > x0) ? (int16_t)(x1 - x0) : (int16_t)(x0 - x1);
    const int16_t sx = (x1 > x0) ? 1 : -1;
    const int16_t dy = (int16_t)(y0 - y1);          /* negative: y only grows */
    int16_t err = (int16_t)(dx + dy);
    for (;;) {
        if (y0 >= bottom) {
            break;
        }
        plot(pg, x0, y0, top, on);
        if (x0 == x1 && y0 == y1) {
            break;
        }
        const int16_t e2 = (int16_t)(2 * err);
        if (e2 >= dy) {
            err = (int16_t)(err + dy);
            x0 = (int16_t)(x0 + sx);
        }
        if (e2 <= dx) {
            err = (int16_t)(err + dx);
            y0++;
        }
    }
}

/* The four points (cx +- a, cy +- b), or for a disc the two spans between them. */
static void circle_quad(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t a, int16_t b,
                        uint8_t mode)
{
    const bool on = (mode & 1u) != 0u;
    if ((mode & 2u) != 0u) {
        gfx_hline(pg, (int16_t)(cx - a), (int16_t)(cy + b), (int16_t)(2 * a + 1), on);
        gfx_hline(pg, (int16_t)(cx - a), (int16_t)(cy - b), (int16_t)(2 * a + 1), on);
    } else {
        const int16_t top = page_top(pg);
        plot(pg, (int16_t)(cx + a), (int16_t)(cy + b), top, on);
        plot(pg, (int16_t)(cx - a), (int16_t)(cy + b), top, on);
        plot(pg, (int16_t)(cx + a), (int16_t)(cy - b), top, on);
        plot(pg, (int16_t)(cx - a), (int16_t)(cy - b), top, on);
    }
}

/* Midpoint circle over the first octant (0 <= y <= x), mirrored 8 ways. d is the midpoint
 * test x^2 - x + y^2 - r^2, kept incrementally: the midpoint (x - 1/2, y) lies inside the
 * circle exactly when d < 0, otherwise the octant steps one column in. mode: bit 0 = on,
 * bit 1 = fill. */
static void circle_walk(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r, uint8_t mode)
{
    if (!coord_ok(cx) || !coord_ok(cy) || r < 0 || r > COORD_MAX) {
        return;
    }
    const int16_t top = page_top(pg);
    if (cy + r < top || cy - r >= top + GFX_PAGE_ROWS) {
        return;
    }
    int16_t x = r;
    int16_t y = 0;
    int16_t d = (int16_t)-r;
    while (y <= x) {
        circle_quad(pg, cx, cy, x, y, mode);
        circle_quad(pg, cx, cy, y, x, mode);
        y++;
        d = (int16_t)(d + 2 * y - 1);
        if (d >= 0) {
            x--;
            d = (int16_t)(d - 2 * x);
        }
    }
}

void gfx_circle(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r, bool on)
{
    circle_walk(pg, cx, cy, r, on ? 1u : 0u);
}

void gfx_fill_circle(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r, bool on)
{
    circle_walk(pg, cx, cy, r, on ? 3u : 2u);
}

/* One glyph whose cell overlaps this page's rows and the screen's columns. dy is the cell's
 * top relative to the page top, in -7*scale+1 .. 7. */
static void glyph(gfx_page_t *pg, int16_t x, int8_t dy, uint8_t c, uint8_t scale)
{
    if (c < GFX_FONT_FIRST || c > GFX_FONT_LAST) {
        c = (uint8_t)'?';
    }
    const uint8_t *g = &gfx_font5x7[(uint16_t)(c - GFX_FONT_FIRST) * GFX_FONT_W];
    for (uint8_t col = 0u; col < GFX_FONT_W; col++) {
        const uint8_t bits = PGM_READ_U8(g + col);
        uint8_t mask = 0u;
        if (scale == 1u) {
            /* font columns have the page's bit order: one shift places them */
            mask = (dy >= 0) ? (uint8_t)(bits << dy) : (uint8_t)(bits >> -dy);
        } else {
            for (uint8_t r = 0u; r < GFX_FONT_H; r++) {
                if ((bits & (1u << r)) == 0u) {
                    continue;
                }
                /* font row r covers cell rows r*scale .. r*scale+scale-1 */
                const int8_t r0 = (int8_t)(dy + (int8_t)(r * scale));
                const int8_t r1 = (int8_t)(r0 + (int8_t)scale);
                if (r1 > 0 && r0 < GFX_PAGE_ROWS) {
                    mask |= rows_mask((r0 < 0) ? 0u : (uint8_t)r0,
                                      (r1 > GFX_PAGE_ROWS) ? GFX_PAGE_ROWS : (uint8_t)r1);
                }
            }
        }
        if (mask == 0u) {
            continue;
        }
        int16_t px = (int16_t)(x + col * scale);
        for (uint8_t i = 0u; i < scale; i++, px++) {
            if (px >= 0 && px < GFX_WIDTH) {
                pg->buf[px] |= mask;
            }
        }
    }
}

/* Draws when pg is not NULL; always measures. Drawing stops at the right screen edge, so the
 * running column never leaves int16_t however long the string is. */
static uint8_t text_run(gfx_page_t *pg, int16_t x, int16_t y, const char *s, uint8_t scale,
                        bool in_flash)
{
    if (scale == 0u) {
        scale = 1u;
    } else if (scale > GFX_SCALE_MAX) {
        scale = GFX_SCALE_MAX;
    }
    const uint8_t advance = (uint8_t)(GFX_FONT_ADVANCE * scale);
    bool draw = false;
    int8_t dy = 0;
    if (pg != NULL) {
        const int16_t top = page_top(pg);
        if (y < top + GFX_PAGE_ROWS && y > top - (int16_t)(GFX_FONT_H * scale)) {
            draw = true;
            dy = (int8_t)(y - top);
        }
    }
    uint16_t width = 0u;
    for (;; s++) {
        const uint8_t c = in_flash ? PGM_READ_U8(s) : (uint8_t)*s;
        if (c == 0u) {
            break;
        }
        if (draw) {
            if (x >= GFX_WIDTH) {
                draw = false;
            } else {
                if (x > -(int16_t)advance) {
                    glyph(pg, x, dy, c, scale);
                }
                x = (int16_t)(x + advance);
            }
        }
        if (width < 255u) {
            width = (uint16_t)(width + advance);
        }
    }
    return (width > 255u) ? 255u : (uint8_t)width;
}

uint8_t gfx_text(gfx_page_t *pg, int16_t x, int16_t y, const char *s, uint8_t scale)
{
    return text_run(pg, x, y, s, scale, false);
}

uint8_t gfx_text_P(gfx_page_t *pg, int16_t x, int16_t y, const char *s, uint8_t scale)
{
    return text_run(pg, x, y, s, scale, true);
}

uint8_t gfx_text_width(const char *s, uint8_t scale)
{
    return text_run(NULL, 0, 0, s, scale, false);
}

uint8_t gfx_text_width_P(const char *s, uint8_t scale)
{
    return text_run(NULL, 0, 0, s, scale, true);
}
