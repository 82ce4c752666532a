/**
 * @file gfx.h
 * @brief Drawing into one SSD1306 page (128 columns x 8 rows) at a time.
 *
 * There is no frame buffer: a screen is drawn by running the same scene code once per page,
 * GFX_PAGES times, each time into a 128-byte page buffer that is then sent to the display:
 *
 *     gfx_page_t pg;
 *     for (uint8_t p = 0u; p < GFX_PAGES; p++) {
 *         gfx_page_begin(&pg, p);
 *         draw_scene(&pg);            // any gfx_* calls, in screen coordinates
 *         send_page(p, pg.buf);
 *     }
 *
 * Every primitive takes global screen coordinates (x 0..127 left to right, y 0..63 top to
 * bottom) and clips to the screen and to the rows of the current page, so a scene drawn over
 * all pages gives the same picture a full frame buffer would. Byte x of the page holds column
 * x; bit 0 is the page's top row (HARDWARE.md 4.4). Sizes (w, h, r) of zero or less draw
 * nothing. Lines and circles take coordinates in -8192..8191 (radius 0..8191); a call outside
 * that range draws nothing.
 *
 * Text uses a 5x7 font with a 6-pixel advance (one blank column); codes 32..126 are ASCII,
 * code 127 is the degree sign (GFX_STR_DEGREE). The font stores only the glyphs of the
 * characters the firmware shows (src/font5x7.c) and '?': any other byte draws as '?'.
 */
#ifndef GFX_H
#define GFX_H

#include <stdbool.h>
#include <stdint.h>

#include "pgm.h"

#define GFX_WIDTH  128
#define GFX_HEIGHT 64
#define GFX_PAGES  8
#define GFX_PAGE_ROWS 8

#define GFX_FONT_W       5     /**< glyph width in pixels (at scale 1) */
#define GFX_FONT_H       7     /**< glyph height: rows 0..6 of the cell, bit 0 = top */
#define GFX_FONT_ADVANCE 6     /**< glyph width plus one blank column */
#define GFX_FONT_FIRST   32    /**< first code the font can hold */
#define GFX_FONT_LAST    127   /**< last code the font can hold */
#define GFX_FONT_GROUPS  12    /**< groups of 8 codes in GFX_FONT_FIRST..GFX_FONT_LAST */
#define GFX_FONT_STORED  56    /**< glyphs stored (src/font5x7.c) */
#define GFX_SCALE_MAX    4

/* The text widths only read memory: a call whose result is dropped can be dropped; gfx_text()
 * and gfx_text_P() are inlined so that their callers' dropped results are seen. */
#if defined(__GNUC__)
#define GFX_PURE __attribute__((pure))
#define GFX_INLINE __attribute__((always_inline)) static inline
#else
#define GFX_PURE
#define GFX_INLINE static inline
#endif

/** The code of the degree sign in the font (ASCII DEL, never printed otherwise). */
#define GFX_CHAR_DEGREE 0x7F
/** The degree sign as a string for concatenation: "12.5" GFX_STR_DEGREE "C". */
#define GFX_STR_DEGREE  "\177"

/** One page being drawn: the 128 column bytes and which page (0..7) they belong to. */
typedef struct {
    uint8_t buf[GFX_WIDTH];
    uint8_t page;
} gfx_page_t;

/**
 * The font: GFX_FONT_W column bytes per stored glyph, in code order, bit 0 = top row, bit 7
 * unused; in flash (read with PGM_READ_U8). Which codes are stored: gfx_font_map. Both in
 * src/font5x7.c; gfx_glyph_P() finds a code's glyph.
 */
extern const uint8_t gfx_font5x7[GFX_FONT_STORED * GFX_FONT_W] PROGMEM;

/**
 * Per group g of 8 codes from GFX_FONT_FIRST, two bytes: the number of glyphs stored for the
 * codes before the group, and a mask whose bit k says code GFX_FONT_FIRST + 8 g + k has one.
 */
extern const uint8_t gfx_font_map[2u * GFX_FONT_GROUPS] PROGMEM;

/**
 * @brief The glyph a code draws as: its own, or '?' for a code the font does not store.
 * @param c any byte
 * @return GFX_FONT_W column bytes in flash
 */
const uint8_t *gfx_glyph_P(uint8_t c);

/**
 * @brief Start drawing a page: clear its buffer and set which rows it covers.
 * @param pg   the page buffer
 * @param page page number 0..GFX_PAGES-1 (rows 8*page .. 8*page+7); a larger number gives a
 *             page every primitive clips away
 */
void gfx_page_begin(gfx_page_t *pg, uint8_t page);

/**
 * @brief Set or clear one pixel.
 * @param pg the page being drawn
 * @param x  column (pixels off the screen or off this page are ignored)
 * @param y  row
 * @param on true sets the pixel, false clears it
 */
void gfx_pixel(gfx_page_t *pg, int16_t x, int16_t y, bool on);

/**
 * @brief Horizontal line of @p w pixels from (x, y) to the right.
 * @param pg the page being drawn
 * @param x  leftmost column
 * @param y  row
 * @param w  length in pixels
 * @param on true sets, false clears
 */
void gfx_hline(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, bool on);

/**
 * @brief Vertical line of @p h pixels from (x, y) downwards.
 * @param pg the page being drawn
 * @param x  column
 * @param y  top row
 * @param h  length in pixels
 * @param on true sets, false clears
 */
void gfx_vline(gfx_page_t *pg, int16_t x, int16_t y, int16_t h, bool on);

/**
 * @brief Line from (x0, y0) to (x1, y1), both ends included (Bresenham). The endpoints are
 * put in a fixed order first, so a line and its reverse light the same pixels.
 * @param pg the page being drawn
 * @param x0 first end, column
 * @param y0 first end, row
 * @param x1 second end, column
 * @param y1 second end, row
 * @param on true sets, false clears
 */
void gfx_line(gfx_page_t *pg, int16_t x0, int16_t y0, int16_t x1, int16_t y1, bool on);

/**
 * @brief Outline of the rectangle with top-left corner (x, y), @p w wide and @p h high.
 * @param pg the page being drawn
 * @param x  left column
 * @param y  top row
 * @param w  width in pixels
 * @param h  height in pixels
 * @param on true sets, false clears
 */
void gfx_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, bool on);

/**
 * @brief Filled rectangle with top-left corner (x, y), @p w wide and @p h high.
 * @param pg the page being drawn
 * @param x  left column
 * @param y  top row
 * @param w  width in pixels
 * @param h  height in pixels
 * @param on true sets, false clears
 */
void gfx_fill_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h, bool on);

/**
 * @brief Invert (XOR) every pixel of a rectangle, e.g. to highlight a menu line; doing it
 * twice restores the picture.
 * @param pg the page being drawn
 * @param x  left column
 * @param y  top row
 * @param w  width in pixels
 * @param h  height in pixels
 */
void gfx_invert_rect(gfx_page_t *pg, int16_t x, int16_t y, int16_t w, int16_t h);

/**
 * @brief Circle outline of radius @p r around (cx, cy) (midpoint algorithm, 8-fold symmetric;
 * r = 0 is one pixel).
 * @param pg the page being drawn
 * @param cx centre column
 * @param cy centre row
 * @param r  radius in pixels
 * @param on true sets, false clears
 */
void gfx_circle(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r, bool on);

/**
 * @brief Filled disc: every pixel of gfx_circle() with the same arguments and everything
 * between them on each row.
 * @param pg the page being drawn
 * @param cx centre column
 * @param cy centre row
 * @param r  radius in pixels
 * @param on true sets, false clears
 */
void gfx_fill_circle(gfx_page_t *pg, int16_t cx, int16_t cy, int16_t r, bool on);

/**
 * @brief Advance of a RAM string: characters x GFX_FONT_ADVANCE x scale. This includes the
 * blank column after the last glyph; the inked width is one scale less (for centring).
 * @param s     NUL-terminated string
 * @param scale magnification as in gfx_text()
 * @return the advance in pixels, saturated at 255
 */
uint8_t gfx_text_width(const char *s, uint8_t scale) GFX_PURE;

/**
 * @brief gfx_text_width() for a string held in flash.
 * @param s     NUL-terminated string in flash
 * @param scale magnification as in gfx_text()
 * @return the advance in pixels, saturated at 255
 */
uint8_t gfx_text_width_P(const char *s, uint8_t scale) GFX_PURE;

/** Flag of gfx_text_draw()'s mode: the string is in flash. */
#define GFX_TEXT_FLASH 0x80u

/** @brief A scale as gfx_text() takes it (0 counts as 1, larger than GFX_SCALE_MAX as that). */
GFX_INLINE uint8_t gfx_text_scale(uint8_t scale)
{
    return (scale == 0u) ? 1u : (scale > GFX_SCALE_MAX) ? (uint8_t)GFX_SCALE_MAX : scale;
}

/**
 * @brief The drawing of gfx_text() and gfx_text_P(); nothing returned.
 * @param mode the scale, 1..GFX_SCALE_MAX, or'ed with GFX_TEXT_FLASH for a string in flash
 *             (one argument, so that callers load one register for both)
 */
void gfx_text_draw(gfx_page_t *pg, int16_t x, int16_t y, const char *s, uint8_t mode);

/**
 * @brief Draw a RAM string; sets the glyphs' pixels and leaves the background alone
 * (draw on a cleared area, or gfx_invert_rect() afterwards for white-on-black).
 * Inline, so that a caller that drops the advance does not have it counted.
 * @param pg    the page being drawn
 * @param x     left column of the first glyph cell
 * @param y     top row of the glyph cell (the cell is 7*scale rows high)
 * @param s     NUL-terminated string; codes without a glyph draw as '?'
 * @param scale magnification 1..GFX_SCALE_MAX (each font pixel becomes scale x scale);
 *              0 counts as 1, larger values as GFX_SCALE_MAX
 * @return the advance in pixels, gfx_text_width(s, scale), so that x += gfx_text(...)
 *         continues the text
 */
GFX_INLINE uint8_t gfx_text(gfx_page_t *pg, int16_t x, int16_t y, const char *s,
                               uint8_t scale)
{
    gfx_text_draw(pg, x, y, s, gfx_text_scale(scale));
    return gfx_text_width(s, scale);
}

/**
 * @brief gfx_text() for a string held in flash (PSTR, PROGMEM).
 * @param pg    the page being drawn
 * @param x     left column of the first glyph cell
 * @param y     top row of the glyph cell
 * @param s     NUL-terminated string in flash
 * @param scale magnification 1..GFX_SCALE_MAX
 * @return the advance in pixels, as gfx_text()
 */
GFX_INLINE uint8_t gfx_text_P(gfx_page_t *pg, int16_t x, int16_t y, const char *s,
                                 uint8_t scale)
{
    gfx_text_draw(pg, x, y, s, (uint8_t)(gfx_text_scale(scale) | GFX_TEXT_FLASH));
    return gfx_text_width_P(s, scale);
}

#endif /* GFX_H */
