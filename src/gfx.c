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

/* Out of line and not cloned: with -flto gcc would otherwise inline or specialise the shared
 * helpers into each caller (see KEEP_PTR in src/cal_proc.c). */
#if defined(__GNUC__) && !defined(__clang__)
#define GFX_SHARED __attribute__((noinline, noclone))
#else
#define GFX_SHARED
#endif

/* Operations of area(): bit 0 sets the rows (flips them with bit 1), bit 1 keeps the rest, so
 * that a bool `on` is OP_SET or OP_CLEAR as it is. */
enum { OP_CLEAR = 0, OP_SET = 1, OP_XOR = 3 };

static int16_t page_top(const gfx_page_t *pg)
{
    return (int16_t)((int16_t)pg->page * GFX_PAGE_ROWS);
}

/* All four in COORD_MIN..COORD_MAX: v - COORD_MIN has no bit at or above 2^14. */
static bool coords_ok(int16_t a, int16_t b, int16_t c, int16_t d)
{
    const uint16_t off = (uint16_t)-COORD_MIN;
    return (((uint16_t)((uint16_t)a + off) | (uint16_t)((uint16_t)b + off) |
             (uint16_t)((uint16_t)c + off) | (uint16_t)((uint16_t)d + off)) & 0xC000u) == 0u;
}

/* The rows y .. y + h - 1 that lie on this page (and on the screen) as a page byte mask. Every
 * sum stays inside int16_t: y is compared with the page before h is added to anything. */
static uint8_t row_mask(const gfx_page_t *pg, int16_t y, int16_t h)
{
    const int16_t top = page_top(pg);
    if (pg->page >= GFX_PAGES || h <= 0 || y >= top + GFX_PAGE_ROWS || y <= top - h) {
        return 0u;
    }
    int16_t r0 = (int16_t)(y - top);        /* -h < r0 < 8 */
    if (r0 < 0) {
        h = (int16_t)(h + r0);
        r0 = 0;
    }
    uint8_t m = 0xFFu;
    if (h < GFX_PAGE_ROWS - r0) {
        m = (uint8_t)~(uint8_t)(m << (uint8_t)h);
    }
    return (uint8_t)(m << (uint8_t)r0);
}

/* The common core of spans and rectangles: one row mask applied to w columns from x,
 * byte = (byte & keep) ^ flip. */
static void span(gfx_page_t *pg, int16_t x, int16_t w, uint8_t mask, uint8_t op)
{
    if (mask == 0u || w <= 0 || x >= GFX_WIDTH) {
        return;
    }
    if (x < 0) {
        w = (int16_t)(w + x);
        if (w <= 0) {
            return;
        }
        x = 0;
    }
    if (w > GFX_WIDTH - x) {
        w = (int16_t)(GFX_WIDTH - x);
    }
    const uint8_t keep = ((op & 2u) != 0u) ? 0xFFu : (uint8_t)~mask;
    const uint8_t flip = ((op & 1u) != 0u) ? mask : 0u;
    uint8_t *b = &pg->buf[x];
    uint8_t n = (uint8_t)w;
    do {
        *b = (uint8_t)((*b & keep) ^ flip);
        b++;
    } while (--n != 0u);
}

static GFX_SHARED void area(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, uint8_t op)
{
    span(pg, x, w, row_mask(pg, y, h), op);
}

/* One pixel at column x and row r of the page (r = y - page top, taken in uint16_t: rows
 * above the page are large); the hot path of lines and circles. */
static GFX_SHARED void plot(gfx_page_t *pg, int16_t x, uint16_t r, bool on)
{
    if ((uint16_t)x >= GFX_WIDTH || r >= GFX_PAGE_ROWS) {
        return;
    }
    const uint8_t bit = (uint8_t)(1u << (uint8_t)r);
    uint8_t *b = &pg->buf[x];
    *b = on ? (uint8_t)(*b | bit) : (uint8_t)(*b & (uint8_t)~bit);
}

/* y relative to the page top, for plot(). */
static uint16_t page_row(const gfx_page_t *pg, int16_t y)
{
    return (uint16_t)((uint16_t)y - (uint16_t)page_top(pg));
}

void gfx_page_begin(gfx_page_t *pg, uint8_t page)
{
    memset(pg->buf, 0, sizeof pg->buf);
    pg->page = page;
}

void gfx_pixel(gfx_page_t *pg, int16_t x, int16_t y, bool on)
{
    plot(pg, x, page_row(pg, y), on);
}

void gfx_hline(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, bool on)
{
    area(pg, x, y, w, 1, on);
}

void gfx_vline(gfx_page_t *pg, int16_t x, int16_t y, int16_t h, bool on)
{
    area(pg, x, y, 1, h, on);
}

void gfx_fill_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, bool on)
{
    area(pg, x, y, w, h, on);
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
    area(pg, x, y, w, 1, on);
    /* the far edges only where they exist and their coordinate fits int16_t (beyond that
     * they are off the screen anyway) */
    if (h > 1 && y <= INT16_MAX - (h - 1)) {
        area(pg, x, (int16_t)(y + h - 1), w, 1, on);
    }
    if (h > 2) {
        /* the sides without the corners */
        area(pg, x, (int16_t)(y + 1), 1, (int16_t)(h - 2), on);
        if (w > 1 && x <= INT16_MAX - (w - 1)) {
            area(pg, (int16_t)(x + w - 1), (int16_t)(y + 1), 1, (int16_t)(h - 2), on);
        }
    }
}

void gfx_line(gfx_page_t *pg, int16_t x0, int16_t y0, int16_t x1, int16_t y1, bool on)
{
    if (!coords_ok(x0, y0, x1, y1)) {
        return;
    }
    /* Draw top to bottom: the pixels do not depend on the order the caller gave, and the walk
     * can stop below the page. */
    if (y0 > y1) {
        int16_t t = x0;
        x0 = x1;
        x1 = t;
        t = y0;
        y0 = y1;
        y1 = t;
    }
    int16_t dx = (int16_t)(x1 - x0);
    int16_t sx = 1;
    if (dx < 0) {
        dx = (int16_t)-dx;
        sx = -1;
    }
    const int16_t dy = (int16_t)(y0 - y1);          /* negative or zero: y only grows */
    if (dx == 0 || dy == 0) {
        /* level or upright: one span from the left or top end (one of the sizes is 1) */
        area(pg, (sx > 0) ? x0 : x1, y0, (int16_t)(dx + 1), (int16_t)(1 - dy), on);
        return;
    }
    const int16_t top = page_top(pg);
    if (y1 < top) {
        return;
    }
    /* Bresenham: max(dx, -dy) steps after the first pixel; r is the row on this page */
    int16_t r = (int16_t)(y0 - top);
    int16_t n = (dx > (int16_t)-dy) ? dx : (int16_t)-dy;
    int16_t err = (int16_t)(dx + dy);
    while (r < GFX_PAGE_ROWS) {
        plot(pg, x0, (uint16_t)r, on);
        if (n-- == 0) {
            break;
        }
        const int16_t e2 = (int16_t)(2 * err);
        if (e2 >= dy) {
            err = (int16_t)(err + dy);
            x0 = (int16_t)(x0 + sx);
        }
        if (e2 <= dx) {
            err = (int16_t)(err + dx);
            r++;
        }
    }
}

/* Midpoint circle over the first octant (0 <= y <= x), mirrored 8 ways. d is the midpoint
 * test x^2 - x + y^2 - r^2, kept incrementally: the midpoint (x - 1/2, y) lies inside the
 * circle exactly when d < 0, otherwise the octant steps one column in. mode: bit 0 = on,
 * bit 1 = fill. Each row is drawn once or twice (identical results: set and clear repeat). */
static GFX_SHARED void circle_walk(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r,
                                   uint8_t mode)
{
    if (!coords_ok(cx, cy, r, r) || r < 0) {
        return;
    }
    const int16_t top = page_top(pg);
    if (cy + r < top || cy - r >= top + GFX_PAGE_ROWS) {
        return;
    }
    int16_t x = r;
    int16_t y = 0;
    int16_t d = (int16_t)-r;
    const bool on = (mode & 1u) != 0u;
    while (y <= x) {
        /* rows cy -+ y with the points cx +- x, then rows cy -+ x with cx +- y; a disc fills
         * the span between the two points. Rows off this page are passed over at once. */
        for (uint8_t k = 0u; k < 4u; k++) {
            const int16_t a = (k < 2u) ? x : y;
            const int16_t b = (k < 2u) ? y : x;
            const int16_t row = (int16_t)(((k & 1u) != 0u) ? cy + b : cy - b);
            const uint16_t pr = (uint16_t)((uint16_t)row - (uint16_t)top);
            if (pr >= GFX_PAGE_ROWS) {
                continue;
            }
            if ((mode & 2u) != 0u) {
                area(pg, (int16_t)(cx - a), row, (int16_t)(2 * a + 1), 1, on);
            } else {
                plot(pg, (int16_t)(cx - a), pr, on);
                plot(pg, (int16_t)(cx + a), pr, on);
            }
        }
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

/* Draws when pg is not NULL; always measures. Drawing stops at the right screen edge, so the
 * running column never leaves int16_t however long the string is. */
static GFX_SHARED uint8_t text_run(gfx_page_t *pg, int16_t x, int16_t y, const char *s,
                                   uint8_t scale, bool in_flash)
{
    if (scale == 0u) {
        scale = 1u;
    } else if (scale > GFX_SCALE_MAX) {
        scale = GFX_SCALE_MAX;
    }
    const uint8_t advance = (uint8_t)(GFX_FONT_ADVANCE * scale);
    const uint8_t room = (uint8_t)(255u - advance);   /* widths above it saturate */
    bool draw = false;
    uint8_t sel[GFX_PAGE_ROWS]; /* the font row bit each page row shows (0: none) */
    if (pg != NULL) {
        const int16_t top = page_top(pg);
        if (y < top + GFX_PAGE_ROWS && y > top - (int16_t)(GFX_FONT_H * scale)) {
            draw = true;
            /* cell row c (font row c / scale) lands on page row y - top + c */
            memset(sel, 0, sizeof sel);
            uint8_t bit = 1u;
            uint8_t k = scale;
            uint8_t pr = (uint8_t)(y - top);
            for (uint8_t c = (uint8_t)(GFX_FONT_H * scale); c != 0u; c--, pr++) {
                if (pr < GFX_PAGE_ROWS) {
                    sel[pr] = bit;
                }
                if (--k == 0u) {
                    k = scale;
                    bit = (uint8_t)(bit << 1);
                }
            }
        }
    }
    uint8_t width = 0u;
    for (;; s++) {
        uint8_t c = in_flash ? PGM_READ_U8(s) : (uint8_t)*s;
        if (c == 0u) {
            break;
        }
        width = (width > room) ? 255u : (uint8_t)(width + advance);
        if (!draw) {
            continue;
        }
        if (x >= GFX_WIDTH) {
            draw = false;
            continue;
        }
        c = (uint8_t)(c - GFX_FONT_FIRST);
        if (c >= GFX_FONT_GLYPHS) {
            c = (uint8_t)('?' - GFX_FONT_FIRST);
        }
        const uint8_t *g = &gfx_font5x7[(uint16_t)c * GFX_FONT_W];
        uint8_t mask = 0u;
        uint8_t k = 1u;
        /* the glyph's 5 * scale pixel columns, a new font column every scale of them */
        for (uint8_t n = (uint8_t)(GFX_FONT_W * scale); n != 0u; n--, x++) {
            if (--k == 0u) {
                k = scale;
                const uint8_t bits = PGM_READ_U8(g++);
                const uint8_t *t = sel;
                mask = 0u;
                for (uint8_t bit = 1u; bit != 0u; bit = (uint8_t)(bit << 1)) {
                    if ((bits & *t++) != 0u) {
                        mask |= bit;
                    }
                }
            }
            if ((uint16_t)x < GFX_WIDTH) {
                pg->buf[x] |= mask;
            }
        }
        x = (int16_t)(x + scale);   /* the blank column */
    }
    return width;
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
