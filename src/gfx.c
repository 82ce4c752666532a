/**
 * @file gfx.c
 * @brief Page-buffer drawing: every primitive clips to the screen and to the 8 rows of the
 * page being drawn, so one scene function run over the 8 pages builds the whole picture.
 *
 * Cost model (AVR): each call is made once per page, so primitives first reject pages they
 * cannot touch, then work with whole column bytes where they can (spans, rectangles, text)
 * and fall back to single pixels only for lines and circle outlines.
 */
#include "gfx.h"

#include <string.h>

#if !defined(__AVR__)
#define strlen_P(s) strlen(s)
#endif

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

/* The rows y .. y + h - 1 that lie on this page (and on the screen) as a page byte mask, one
 * page row at a time: row top + i lies in them when top + i - y, taken in uint16_t, is below h
 * (the difference is exact there: y >= -32768 and top + i <= 63; rows above y wrap to 32769
 * and more, above any h). */
static uint8_t row_mask(const gfx_page_t *pg, int16_t y, int16_t h)
{
    uint8_t m = 0u;
    if (pg->page < GFX_PAGES && h > 0) {
        uint16_t d = (uint16_t)((uint16_t)page_top(pg) - (uint16_t)y);
        for (uint8_t bit = 1u; bit != 0u; bit = (uint8_t)(bit << 1), d++) {
            if (d < (uint16_t)h) {
                m |= bit;
            }
        }
    }
    return m;
}

/* The one routine that writes the page: one row mask applied to w columns from x,
 * byte = (byte & keep) ^ flip. Rectangles, lines, circle rows and glyph columns all come
 * down to it (a pixel is a span of one column with one row bit). */
static GFX_SHARED void span(gfx_page_t *pg, int16_t x, int16_t w, uint8_t mask, uint8_t op)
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

/* The page byte bit of row r of the page (r = y - page top, taken in uint16_t: rows above
 * the page are large); 0 for rows off the page, which span() passes over. */
static uint8_t row_bit(uint16_t r)
{
    return (r < GFX_PAGE_ROWS) ? (uint8_t)(1u << (uint8_t)r) : 0u;
}

/* y relative to the page top, for row_bit(). */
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
    span(pg, x, 1, row_bit(page_row(pg, y)), on);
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

GFX_SHARED void gfx_line(gfx_page_t *pg, int16_t x0, int16_t y0, int16_t x1, int16_t y1, bool on)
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
    const int16_t top = page_top(pg);
    if (y1 < top || pg->page >= GFX_PAGES) {
        return;
    }
    /* Bresenham: max(dx, -dy) steps after the first pixel; r is the row on this page. Level
     * and upright lines need no case of their own: the walk then steps one way only. */
    int16_t r = (int16_t)(y0 - top);
    int16_t n = (dx > (int16_t)-dy) ? dx : (int16_t)-dy;
    int16_t err = (int16_t)(dx + dy);
    while (r < GFX_PAGE_ROWS) {
        span(pg, x0, 1, row_bit((uint16_t)r), on);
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
 * bit 1 = fill. Pixels are drawn once or more (identical results: set and clear repeat), so
 * a disc's row is its span and then the span's right end again, as the outline draws it. */
static GFX_SHARED void circle_walk(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r,
                                   uint8_t mode)
{
    if (!coords_ok(cx, cy, r, r) || r < 0) {
        return;
    }
    const int16_t top = page_top(pg);
    if (cy + r < top || cy - r >= top + GFX_PAGE_ROWS || pg->page >= GFX_PAGES) {
        return;
    }
    int16_t x = r;
    int16_t y = 0;
    int16_t d = (int16_t)-r;
    const uint8_t on = (uint8_t)(mode & 1u);
    const bool fill = (mode & 2u) != 0u;
    while (y <= x) {
        /* rows cy -+ y with the points cx +- x, then rows cy -+ x with cx +- y; a disc fills
         * the span between the two points. Rows off this page have no row bit. */
        int16_t a = x;
        int16_t b = (int16_t)-y;
        for (uint8_t k = 0u; k < 4u; k++) {
            const uint8_t bit = row_bit((uint16_t)((uint16_t)(cy + b) - (uint16_t)top));
            if (bit != 0u) {
                span(pg, (int16_t)(cx - a), fill ? (int16_t)(2 * a + 1) : 1, bit, on);
                span(pg, (int16_t)(cx + a), 1, bit, on);
            }
            if (k == 1u) {
                b = a;
                a = y;
            }
            b = (int16_t)-b;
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

/* Advance of a string: a pure function of its length (strlen_P is declared const), so where a
 * caller drops the width gcc drops the count as well. */
static uint8_t text_width(const char *s, uint8_t scale, bool in_flash)
{
    const size_t n = in_flash ? strlen_P(s) : strlen(s);
    const uint16_t w = (uint16_t)((n > 255u) ? 255u : n) *
                       (uint16_t)(GFX_FONT_ADVANCE * gfx_text_scale(scale));
    return (w > 255u) ? 255u : (uint8_t)w;
}

/* The glyph number is the count of stored glyphs below the code: the group's count from the
 * map plus the mask bits below the code's own. A code the font lacks takes '?' (stored). */
const uint8_t *gfx_glyph_P(uint8_t c)
{
    uint8_t k = (uint8_t)(c - GFX_FONT_FIRST);
    if (k >= 8u * GFX_FONT_GROUPS) {
        k = (uint8_t)('?' - GFX_FONT_FIRST);
    }
    for (;;) {
        const uint8_t *e = &gfx_font_map[2u * (k >> 3)];
        uint8_t n = PGM_READ_U8(e);
        uint8_t have = PGM_READ_U8(e + 1);
        for (uint8_t b = (uint8_t)(k & 7u); b != 0u; b--) {
            n = (uint8_t)(n + (have & 1u));
            have = (uint8_t)(have >> 1);
        }
        if ((have & 1u) != 0u) {
            return &gfx_font5x7[(uint16_t)n * GFX_FONT_W];
        }
        k = (uint8_t)('?' - GFX_FONT_FIRST);
    }
}

/* Draws the glyphs that touch this page. Drawing stops at the right screen edge, so the
 * running column never leaves int16_t however long the string is. */
void gfx_text_draw(gfx_page_t *pg, int16_t x, int16_t y, const char *s, uint8_t mode)
{
    const bool in_flash = (mode & GFX_TEXT_FLASH) != 0u;
    const uint8_t scale = (uint8_t)(mode & (uint8_t)~GFX_TEXT_FLASH);
    const int16_t top = page_top(pg);
    if (y >= top + GFX_PAGE_ROWS || y <= top - (int16_t)(GFX_FONT_H * scale)) {
        return;
    }
    /* the font row bit each page row shows (0: none): cell row c (font row c / scale) lands
     * on page row r0 + c. One table for every scale: a glyph column is then gathered the same
     * way at scale 1 as at 3 (a few hundred cycles a glyph more than a shift at scale 1, for
     * one code path). */
    const uint8_t r0 = (uint8_t)(y - top);
    uint8_t sel[GFX_PAGE_ROWS];
    memset(sel, 0, sizeof sel);
    {
        uint8_t bit = 1u;
        uint8_t k = scale;
        uint8_t pr = r0;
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
    for (;; s++) {
        uint8_t c = in_flash ? PGM_READ_U8(s) : (uint8_t)*s;
        if (c == 0u || x >= GFX_WIDTH) {
            break;
        }
        const uint8_t *g = gfx_glyph_P(c);
        /* each font column is scale pixel columns: one span of them */
        for (uint8_t n = GFX_FONT_W; n != 0u; n--) {
            const uint8_t bits = PGM_READ_U8(g++);
            const uint8_t *t = sel;
            uint8_t mask = 0u;
            for (uint8_t bit = 1u; bit != 0u; bit = (uint8_t)(bit << 1)) {
                if ((bits & *t++) != 0u) {
                    mask |= bit;
                }
            }
            span(pg, x, scale, mask, OP_SET);
            x = (int16_t)(x + scale);
        }
        x = (int16_t)(x + scale);   /* the blank column */
    }
}

uint8_t gfx_text_width(const char *s, uint8_t scale)
{
    return text_width(s, scale, false);
}

uint8_t gfx_text_width_P(const char *s, uint8_t scale)
{
    return text_width(s, scale, true);
}
