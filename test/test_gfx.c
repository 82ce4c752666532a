/**
 * @file test_gfx.c
 * @brief Page-buffer drawing: every scene is rendered page by page into a host 128x64 frame
 * and compared with a straightforward reference drawn into a plain 1-bit frame.
 *
 * With GFX_FRAME_PBM=<file> in the environment, the font showcase frames are also written as
 * a PBM (tools/gen_font.py --png OUT --pbm FILE turns it into a PNG).
 */
#include <stdlib.h>
#include <string.h>

#include "gfx.h"
#include "unit.h"

typedef uint8_t frame_t[GFX_HEIGHT][GFX_WIDTH];   /* 0/1 per pixel, [y][x] */

static frame_t got;
static frame_t want;

/* ------------------------------------------------------------------ helpers */

typedef void (*scene_fn)(gfx_page_t *pg);

/* The picture loop: run the scene once per page, unpack each page into the frame. */
static void render(scene_fn scene, frame_t out)
{
    gfx_page_t pg;
    for (uint8_t p = 0u; p < GFX_PAGES; p++) {
        gfx_page_begin(&pg, p);
        scene(&pg);
        CHECK_EQ_INT(pg.page, p);
        for (int x = 0; x < GFX_WIDTH; x++) {
            for (int b = 0; b < 8; b++) {
                out[p * 8 + b][x] = (uint8_t)((pg.buf[x] >> b) & 1u);
            }
        }
    }
}

static void ref_clear(void)
{
    memset(want, 0, sizeof want);
}

static void ref_set(long x, long y, int on)
{
    if (x >= 0 && x < GFX_WIDTH && y >= 0 && y < GFX_HEIGHT) {
        want[y][x] = (uint8_t)(on ? 1 : 0);
    }
}

static int frame_count(const frame_t f)
{
    int n = 0;
    for (int y = 0; y < GFX_HEIGHT; y++) {
        for (int x = 0; x < GFX_WIDTH; x++) {
            n += f[y][x];
        }
    }
    return n;
}

/* Number of pixels that differ between got and want; prints the first one. */
static int frame_diff(void)
{
    int n = 0;
    for (int y = 0; y < GFX_HEIGHT; y++) {
        for (int x = 0; x < GFX_WIDTH; x++) {
            if (got[y][x] != want[y][x]) {
                if (n == 0) {
                    printf("  first difference at (%d, %d): got %d want %d\n", x, y, got[y][x],
                           want[y][x]);
                }
                n++;
            }
        }
    }
    return n;
}

static uint32_t rng_state = 12345u;

static int16_t rnd(int16_t lo, int16_t hi)   /* inclusive */
{
    rng_state = rng_state * 1103515245u + 12345u;
    return (int16_t)(lo + (int16_t)((rng_state >> 16) % (uint32_t)(hi - lo + 1)));
}

static uint8_t font_col(uint8_t c, int col)
{
    return gfx_glyph_P(c)[col];
}

/* Reference glyph: every font pixel becomes a scale x scale block at (x, y). */
static void ref_glyph(long x, long y, uint8_t c, int scale)
{
    for (int col = 0; col < GFX_FONT_W; col++) {
        for (int row = 0; row < GFX_FONT_H; row++) {
            if ((font_col(c, col) >> row) & 1u) {
                for (int i = 0; i < scale; i++) {
                    for (int j = 0; j < scale; j++) {
                        ref_set(x + col * scale + i, y + row * scale + j, 1);
                    }
                }
            }
        }
    }
}

/* Scene parameters (scenes take only the page). */
static int16_t s_a, s_b, s_c, s_d;
static bool s_on;
static const char *s_str;
static uint8_t s_scale;
static uint8_t s_ret;

/* ------------------------------------------------------------------ pixels and clipping */

static void test_gfx_page_begin_clears_buffer_and_sets_page(void)
{
    gfx_page_t pg;
    memset(&pg, 0xA5, sizeof pg);
    gfx_page_begin(&pg, 3u);
    CHECK_EQ_INT(pg.page, 3);
    for (int x = 0; x < GFX_WIDTH; x++) {
        CHECK_EQ_INT(pg.buf[x], 0);
    }
}

static void test_gfx_pixel_sets_column_byte_bit_of_its_row(void)
{
    gfx_page_t pg;
    for (uint8_t p = 0u; p < GFX_PAGES; p++) {
        for (int16_t k = 0; k < 8; k++) {
            gfx_page_begin(&pg, p);
            gfx_pixel(&pg, 77, (int16_t)(p * 8 + k), true);
            for (int x = 0; x < GFX_WIDTH; x++) {
                CHECK_EQ_INT(pg.buf[x], x == 77 ? (1 << k) : 0);
            }
            gfx_pixel(&pg, 77, (int16_t)(p * 8 + k), false);
            CHECK_EQ_INT(pg.buf[77], 0);
        }
        /* rows just above and below belong to the neighbouring pages */
        gfx_page_begin(&pg, p);
        gfx_pixel(&pg, 10, (int16_t)(p * 8 - 1), true);
        gfx_pixel(&pg, 10, (int16_t)(p * 8 + 8), true);
        CHECK_EQ_INT(pg.buf[10], 0);
    }
}

static void scene_edge_pixels(gfx_page_t *pg)
{
    static const int16_t off[][2] = {
        {-1, 0}, {128, 0}, {0, -1}, {0, 64}, {-1, -1}, {128, 64}, {127, 64}, {-1, 63},
        {INT16_MIN, 0}, {INT16_MAX, 0}, {0, INT16_MIN}, {0, INT16_MAX}, {INT16_MIN, INT16_MIN},
    };
    for (size_t i = 0; i < sizeof off / sizeof off[0]; i++) {
        gfx_pixel(pg, off[i][0], off[i][1], true);
    }
    gfx_pixel(pg, 0, 0, true);
    gfx_pixel(pg, 127, 0, true);
    gfx_pixel(pg, 0, 63, true);
    gfx_pixel(pg, 127, 63, true);
}

static void test_gfx_pixel_clips_at_screen_edges(void)
{
    render(scene_edge_pixels, got);
    ref_clear();
    ref_set(0, 0, 1);
    ref_set(127, 0, 1);
    ref_set(0, 63, 1);
    ref_set(127, 63, 1);
    CHECK_EQ_INT(frame_diff(), 0);
    CHECK_EQ_INT(frame_count(got), 4);
}

static void test_gfx_page_beyond_last_draws_nothing(void)
{
    gfx_page_t pg;
    gfx_page_begin(&pg, 8u);
    gfx_fill_rect(&pg, -10, -10, 200, 200, true);
    gfx_pixel(&pg, 5, 63, true);
    gfx_text(&pg, 0, 56, "Hi", 4u);
    gfx_page_begin(&pg, 255u);
    gfx_fill_rect(&pg, 0, 0, 128, 64, true);
    gfx_line(&pg, 0, 0, 127, 63, true);
    gfx_circle(&pg, 64, 32, 40, true);
    for (int x = 0; x < GFX_WIDTH; x++) {
        CHECK_EQ_INT(pg.buf[x], 0);
    }
}

/* ------------------------------------------------------------------ spans and rectangles */

static void scene_spans(gfx_page_t *pg)
{
    gfx_vline(pg, 3, 5, 6, true);               /* rows 5..10: across pages 0/1 */
    gfx_vline(pg, 4, -3, 70, true);             /* whole height, both ends clipped */
    gfx_vline(pg, 5, 16, 8, true);              /* exactly page 2 */
    gfx_vline(pg, 6, 15, 10, true);             /* page 2 plus one row each side */
    gfx_hline(pg, -5, 20, 10, true);            /* columns 0..4 */
    gfx_hline(pg, 120, 21, 100, true);          /* columns 120..127 */
    gfx_hline(pg, -32000, 22, 32127, true);     /* columns 0..126 */
    gfx_hline(pg, INT16_MAX - 1, 23, INT16_MAX, true);
    gfx_hline(pg, INT16_MIN, 24, INT16_MAX, true);   /* ends at -1 */
    gfx_vline(pg, 50, INT16_MIN, INT16_MAX, true);   /* ends at -1 */
    gfx_vline(pg, 51, 60, INT16_MAX, true);          /* rows 60..63 */
    gfx_hline(pg, 10, 30, 0, true);
    gfx_hline(pg, 10, 31, -4, true);
    gfx_vline(pg, 60, 40, 0, true);
    gfx_hline(pg, 0, 64, 128, true);
    gfx_hline(pg, 0, -1, 128, true);
    gfx_vline(pg, 128, 0, 64, true);
    gfx_vline(pg, -1, 0, 64, true);
}

static void test_gfx_hline_vline_clip_to_page_and_screen(void)
{
    render(scene_spans, got);
    ref_clear();
    for (int y = 5; y <= 10; y++) {
        ref_set(3, y, 1);
    }
    for (int y = 0; y < 64; y++) {
        ref_set(4, y, 1);
    }
    for (int y = 16; y <= 23; y++) {
        ref_set(5, y, 1);
    }
    for (int y = 15; y <= 24; y++) {
        ref_set(6, y, 1);
    }
    for (int x = 0; x <= 4; x++) {
        ref_set(x, 20, 1);
    }
    for (int x = 120; x <= 127; x++) {
        ref_set(x, 21, 1);
    }
    for (int x = 0; x <= 126; x++) {
        ref_set(x, 22, 1);
    }
    for (int y = 60; y <= 63; y++) {
        ref_set(51, y, 1);
    }
    CHECK_EQ_INT(frame_diff(), 0);
}

static void scene_spans_clear(gfx_page_t *pg)
{
    gfx_fill_rect(pg, 0, 0, 128, 64, true);
    gfx_hline(pg, 10, 7, 20, false);
    gfx_vline(pg, 40, 6, 4, false);
    gfx_fill_rect(pg, 60, 14, 5, 5, false);
}

static void test_gfx_spans_with_on_false_clear_pixels(void)
{
    render(scene_spans_clear, got);
    memset(want, 1, sizeof want);
    for (int x = 10; x < 30; x++) {
        ref_set(x, 7, 0);
    }
    for (int y = 6; y < 10; y++) {
        ref_set(40, y, 0);
    }
    for (int y = 14; y < 19; y++) {
        for (int x = 60; x < 65; x++) {
            ref_set(x, y, 0);
        }
    }
    CHECK_EQ_INT(frame_diff(), 0);
}

static void scene_rect(gfx_page_t *pg)
{
    gfx_rect(pg, s_a, s_b, s_c, s_d, true);
}

static void scene_fill_rect(gfx_page_t *pg)
{
    gfx_fill_rect(pg, s_a, s_b, s_c, s_d, true);
}

static void test_gfx_rect_and_fill_rect_match_reference_when_clipped(void)
{
    static const int16_t cases[][4] = {
        {10, 5, 20, 12}, {-5, -5, 20, 20}, {120, 58, 20, 20}, {0, 0, 128, 64}, {30, 7, 1, 1},
        {30, 7, 1, 9}, {30, 7, 9, 1}, {40, 7, 2, 2}, {50, 7, 3, 3}, {-200, 30, 1000, 3},
        {5, 5, 0, 10}, {5, 5, 10, -1}, {100, 8, 8, 8}, {100, 15, 8, 2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        s_a = cases[i][0];
        s_b = cases[i][1];
        s_c = cases[i][2];
        s_d = cases[i][3];
        ref_clear();
        for (long y = s_b; y < (long)s_b + s_d; y++) {
            for (long x = s_a; x < (long)s_a + s_c; x++) {
                const bool edge = (x == s_a || y == s_b || x == s_a + s_c - 1
                                   || y == s_b + s_d - 1);
                ref_set(x, y, edge);
            }
        }
        render(scene_rect, got);
        CHECK_EQ_INT(frame_diff(), 0);
        for (long y = s_b; y < (long)s_b + s_d; y++) {
            for (long x = s_a; x < (long)s_a + s_c; x++) {
                ref_set(x, y, 1);
            }
        }
        render(scene_fill_rect, got);
        CHECK_EQ_INT(frame_diff(), 0);
    }
}

static void scene_invert(gfx_page_t *pg)
{
    gfx_fill_rect(pg, 10, 10, 30, 10, true);
    gfx_invert_rect(pg, 20, 5, 40, 10);
    if (s_on) {
        gfx_invert_rect(pg, 20, 5, 40, 10);
    }
}

static void test_gfx_invert_rect_xors_and_twice_restores(void)
{
    s_on = false;
    render(scene_invert, got);
    ref_clear();
    for (int y = 0; y < 64; y++) {
        for (int x = 0; x < 128; x++) {
            const int a = (x >= 10 && x < 40 && y >= 10 && y < 20);
            const int b = (x >= 20 && x < 60 && y >= 5 && y < 15);
            ref_set(x, y, a ^ b);
        }
    }
    CHECK_EQ_INT(frame_diff(), 0);
    s_on = true;
    render(scene_invert, got);
    ref_clear();
    for (int y = 10; y < 20; y++) {
        for (int x = 10; x < 40; x++) {
            ref_set(x, y, 1);
        }
    }
    CHECK_EQ_INT(frame_diff(), 0);
}

/* ------------------------------------------------------------------ lines */

/* Reference: every point of the textbook all-octant Bresenham walk, from the upper end to the
 * lower one (left to right when level), the order gfx_line documents. */
static void ref_line(long x0, long y0, long x1, long y1)
{
    if (y0 > y1 || (y0 == y1 && x0 > x1)) {
        long t = x0;
        x0 = x1;
        x1 = t;
        t = y0;
        y0 = y1;
        y1 = t;
    }
    const long dx = labs(x1 - x0);
    const long sx = x0 < x1 ? 1 : -1;
    const long dy = -labs(y1 - y0);
    const long sy = y0 < y1 ? 1 : -1;
    long err = dx + dy;
    for (;;) {
        ref_set(x0, y0, 1);
        if (x0 == x1 && y0 == y1) {
            break;
        }
        const long e2 = 2 * err;
        if (e2 >= dy) {
            err += dy;
            x0 += sx;
        }
        if (e2 <= dx) {
            err += dx;
            y0 += sy;
        }
    }
}

static void scene_line(gfx_page_t *pg)
{
    gfx_line(pg, s_a, s_b, s_c, s_d, true);
}

static void scene_line_reversed(gfx_page_t *pg)
{
    gfx_line(pg, s_c, s_d, s_a, s_b, true);
}

static void test_gfx_line_across_pages_matches_reference(void)
{
    static const int16_t cases[][4] = {
        {0, 0, 127, 63}, {127, 0, 0, 63}, {0, 63, 127, 0}, {5, 3, 9, 60}, {64, 0, 65, 63},
        {0, 7, 127, 8}, {0, 8, 127, 7}, {10, 10, 10, 10}, {3, 30, 90, 30}, {50, 2, 50, 61},
        {-40, -20, 200, 90}, {-100, 32, 300, 33}, {20, -50, 30, 120}, {200, 5, 300, 60},
        {-300, -300, -1, -1}, {127, 63, 128, 64}, {-8192, -8192, 8191, 8191},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        s_a = cases[i][0];
        s_b = cases[i][1];
        s_c = cases[i][2];
        s_d = cases[i][3];
        ref_clear();
        ref_line(s_a, s_b, s_c, s_d);
        render(scene_line, got);
        CHECK_EQ_INT(frame_diff(), 0);
    }
    for (int i = 0; i < 400; i++) {
        s_a = rnd(-40, 167);
        s_b = rnd(-30, 93);
        s_c = rnd(-40, 167);
        s_d = rnd(-30, 93);
        ref_clear();
        ref_line(s_a, s_b, s_c, s_d);
        render(scene_line, got);
        CHECK_EQ_INT(frame_diff(), 0);
        render(scene_line_reversed, got);
        CHECK_EQ_INT(frame_diff(), 0);
    }
}

/* Independent of any Bresenham code: an on-screen line lights one pixel per step of its
 * major axis, includes both ends, and stays within half a pixel of the ideal line. */
static void test_gfx_line_is_one_pixel_per_major_step_within_half_pixel(void)
{
    for (int i = 0; i < 300; i++) {
        s_a = rnd(0, 127);
        s_b = rnd(0, 63);
        s_c = rnd(0, 127);
        s_d = rnd(0, 63);
        render(scene_line, got);
        const long dx = s_c - s_a;
        const long dy = s_d - s_b;
        const long major = labs(dx) > labs(dy) ? labs(dx) : labs(dy);
        CHECK_EQ_INT(frame_count(got), major + 1);
        CHECK_EQ_INT(got[s_b][s_a], 1);
        CHECK_EQ_INT(got[s_d][s_c], 1);
        for (int y = 0; y < GFX_HEIGHT; y++) {
            for (int x = 0; x < GFX_WIDTH; x++) {
                if (!got[y][x]) {
                    continue;
                }
                /* distance along the minor axis = |cross| / major; allow 1/2 */
                const long cross = labs((x - s_a) * dy - (y - s_b) * dx);
                CHECK(2 * cross <= major);
            }
        }
    }
}

static void scene_line_limits(gfx_page_t *pg)
{
    gfx_line(pg, -8193, 10, 100, 10, true);   /* outside the documented range: nothing */
    gfx_line(pg, 10, 8192, 10, 0, true);
    gfx_line(pg, INT16_MIN, INT16_MIN, INT16_MAX, INT16_MAX, true);
}

static void test_gfx_line_outside_coordinate_range_draws_nothing(void)
{
    render(scene_line_limits, got);
    CHECK_EQ_INT(frame_count(got), 0);
}

/* ------------------------------------------------------------------ circles */

/* Reference: for each row y of the first octant, the largest x whose midpoint (x - 1/2, y)
 * is inside or on the circle, found directly (no incremental error), mirrored 8 ways. */
static void ref_circle(long cx, long cy, long r)
{
    long x = r;
    for (long y = 0; y <= x; y++) {
        while (x > 0 && 4 * x * x - 4 * x + 1 + 4 * y * y > 4 * r * r) {
            x--;
        }
        if (y > x) {
            break;
        }
        ref_set(cx + x, cy + y, 1);
        ref_set(cx - x, cy + y, 1);
        ref_set(cx + x, cy - y, 1);
        ref_set(cx - x, cy - y, 1);
        ref_set(cx + y, cy + x, 1);
        ref_set(cx - y, cy + x, 1);
        ref_set(cx + y, cy - x, 1);
        ref_set(cx - y, cy - x, 1);
    }
}

static void scene_circle(gfx_page_t *pg)
{
    gfx_circle(pg, s_a, s_b, s_c, true);
}

static void scene_fill_circle(gfx_page_t *pg)
{
    gfx_fill_circle(pg, s_a, s_b, s_c, true);
}

static void test_gfx_circle_matches_midpoint_reference(void)
{
    for (int16_t r = 0; r <= 40; r++) {
        s_a = 64;
        s_b = 31;
        s_c = r;
        ref_clear();
        ref_circle(s_a, s_b, s_c);
        render(scene_circle, got);
        CHECK_EQ_INT(frame_diff(), 0);
    }
    for (int i = 0; i < 100; i++) {
        s_a = rnd(-30, 157);
        s_b = rnd(-30, 93);
        s_c = rnd(0, 70);
        ref_clear();
        ref_circle(s_a, s_b, s_c);
        render(scene_circle, got);
        CHECK_EQ_INT(frame_diff(), 0);
    }
}

static void test_gfx_circle_is_symmetric_and_near_radius(void)
{
    for (int16_t r = 0; r <= 31; r++) {
        s_a = 63;
        s_b = 31;   /* centre on a page's last row, so the circle straddles every boundary */
        s_c = r;
        render(scene_circle, got);
        CHECK(frame_count(got) > 0);
        for (int y = 0; y < GFX_HEIGHT; y++) {
            for (int x = 0; x < GFX_WIDTH; x++) {
                if (!got[y][x]) {
                    continue;
                }
                const int u = x - s_a;
                const int v = y - s_b;
                CHECK_EQ_INT(got[s_b + v][s_a - u], 1);   /* mirror left/right */
                CHECK_EQ_INT(got[s_b - v][s_a + u], 1);   /* mirror up/down */
                CHECK_EQ_INT(got[s_b + u][s_a + v], 1);   /* mirror in the diagonal */
                const int d2 = u * u + v * v;
                CHECK(r == 0 ? d2 == 0 : ((r - 1) * (r - 1) < d2 && d2 < (r + 1) * (r + 1)));
            }
        }
    }
}

/* Per screen row, the leftmost and rightmost column of the reference outline (unclipped). */
static void ref_circle_row_ends(long cx, long cy, long r, long lo[GFX_HEIGHT],
                                long hi[GFX_HEIGHT])
{
    for (int y = 0; y < GFX_HEIGHT; y++) {
        lo[y] = 1L << 20;
        hi[y] = -(1L << 20);
    }
    long x = r;
    for (long y = 0; y <= x; y++) {
        while (x > 0 && 4 * x * x - 4 * x + 1 + 4 * y * y > 4 * r * r) {
            x--;
        }
        if (y > x) {
            break;
        }
        const long pts[4][2] = {{cy + y, x}, {cy - y, x}, {cy + x, y}, {cy - x, y}};
        for (int k = 0; k < 4; k++) {
            const long row = pts[k][0];
            if (row >= 0 && row < GFX_HEIGHT) {
                lo[row] = (cx - pts[k][1] < lo[row]) ? cx - pts[k][1] : lo[row];
                hi[row] = (cx + pts[k][1] > hi[row]) ? cx + pts[k][1] : hi[row];
            }
        }
    }
}

static void test_gfx_fill_circle_is_the_outline_and_its_inside(void)
{
    static frame_t outline;
    long lo[GFX_HEIGHT];
    long hi[GFX_HEIGHT];
    for (int i = 0; i < 120; i++) {
        s_a = rnd(-20, 147);
        s_b = rnd(-20, 83);
        s_c = (int16_t)(i < 20 ? i : rnd(0, 60));
        render(scene_circle, outline);
        render(scene_fill_circle, got);
        ref_clear();
        ref_circle_row_ends(s_a, s_b, s_c, lo, hi);
        for (int y = 0; y < GFX_HEIGHT; y++) {
            for (long x = lo[y]; x <= hi[y]; x++) {
                ref_set(x, y, 1);
            }
        }
        CHECK_EQ_INT(frame_diff(), 0);
        for (int y = 0; y < GFX_HEIGHT; y++) {
            for (int x = 0; x < GFX_WIDTH; x++) {
                if (outline[y][x]) {
                    CHECK_EQ_INT(got[y][x], 1);
                }
            }
        }
    }
}

static void scene_circle_limits(gfx_page_t *pg)
{
    gfx_circle(pg, 64, 32, -1, true);
    gfx_fill_circle(pg, 64, 32, -5, true);
    gfx_circle(pg, 64, 32, 8192, true);
    gfx_fill_circle(pg, 8192, 32, 10, true);
    gfx_circle(pg, 64, INT16_MIN, 10, true);
}

static void test_gfx_circle_negative_or_huge_radius_draws_nothing(void)
{
    render(scene_circle_limits, got);
    CHECK_EQ_INT(frame_count(got), 0);
}

/* ------------------------------------------------------------------ font and text */

/* Whether code c has a glyph of its own ('?' has). */
static bool font_has(int c)
{
    return c == '?' || gfx_glyph_P((uint8_t)c) != gfx_glyph_P('?');
}

static void test_gfx_font_table_is_well_formed(void)
{
    int stored = 0;
    for (int c = GFX_FONT_FIRST; c <= GFX_FONT_LAST; c++) {
        if (!font_has(c)) {
            continue;
        }
        /* stored in code order, one after the other */
        CHECK(gfx_glyph_P((uint8_t)c) == &gfx_font5x7[stored * GFX_FONT_W]);
        stored++;
        int ink = 0;
        for (int col = 0; col < GFX_FONT_W; col++) {
            CHECK_EQ_INT(font_col((uint8_t)c, col) & 0x80, 0);   /* 7 rows only */
            ink += font_col((uint8_t)c, col) != 0;
        }
        CHECK(c == ' ' ? ink == 0 : ink > 0);
        for (int d = GFX_FONT_FIRST; d < c; d++) {
            if (font_has(d)) {
                CHECK(memcmp(gfx_glyph_P((uint8_t)c), gfx_glyph_P((uint8_t)d), GFX_FONT_W) != 0);
            }
        }
    }
    CHECK_EQ_INT(stored, GFX_FONT_STORED);
    CHECK_EQ_INT(GFX_CHAR_DEGREE, GFX_FONT_LAST);
    CHECK_EQ_INT((uint8_t)GFX_STR_DEGREE[0], GFX_CHAR_DEGREE);
}

/* Every character of every text the screens show (display.c, compass.c, the IMU and face
 * names, the version) has its own glyph; a character the font leaves out draws as '?'. */
static void test_gfx_font_holds_every_shown_character(void)
{
    static const char *const shown[] = {
        "marg-firmware", FW_VERSION, "IMU", "MAG", "CAL", "none", "loaded", "invalid",
        "mpu9250", "mpu9255", "mpu6500", "ak8963", "check wiring", "CAL GYRO", "CAL ACCEL",
        "CAL MAG", "keep still", "each face still", "tumble", "left", "x+x-y+y-z+z-", "UNCAL",
        "!", "S", "---", "0123456789", GFX_STR_DEGREE, "R", "P", ".", "NESW",
    };
    for (size_t i = 0; i < sizeof shown / sizeof shown[0]; i++) {
        for (const char *p = shown[i]; *p != '\0'; p++) {
            CHECK(font_has((uint8_t)*p));
        }
    }
    CHECK(!font_has('#'));
    CHECK(gfx_glyph_P('#') == gfx_glyph_P('?'));
    CHECK(gfx_glyph_P('\x80') == gfx_glyph_P('?'));
    CHECK(gfx_glyph_P('\0') == gfx_glyph_P('?'));
}

static void test_gfx_text_width_is_advance_times_scale(void)
{
    CHECK_EQ_INT(gfx_text_width("", 1u), 0);
    CHECK_EQ_INT(gfx_text_width("A", 1u), 6);
    CHECK_EQ_INT(gfx_text_width("abc", 1u), 18);
    CHECK_EQ_INT(gfx_text_width("abc", 2u), 36);
    CHECK_EQ_INT(gfx_text_width("359" GFX_STR_DEGREE, 3u), 72);
    CHECK_EQ_INT(gfx_text_width("abc", 0u), 18);     /* scale 0 counts as 1 */
    CHECK_EQ_INT(gfx_text_width("abc", 9u), 72);     /* clamped to 4 */
    CHECK_EQ_INT(gfx_text_width("0123456789012345678901234567890123456789012", 1u), 255);
    CHECK_EQ_INT(gfx_text_width("0123456789012345678901234567890123456789ab", 1u), 252);
    CHECK_EQ_INT(gfx_text_width_P(PSTR("Heading"), 2u), 84);
}

static void scene_text(gfx_page_t *pg)
{
    s_ret = gfx_text(pg, s_a, s_b, s_str, s_scale);
}

static void scene_text_P(gfx_page_t *pg)
{
    s_ret = gfx_text_P(pg, s_a, s_b, s_str, s_scale);
}

/* Every glyph position of a string checked against the font table, with the blank column. */
static void check_text(int16_t x, int16_t y, const char *s, uint8_t scale)
{
    s_a = x;
    s_b = y;
    s_str = s;
    s_scale = scale;
    ref_clear();
    long cx = x;
    for (const char *p = s; *p != '\0'; p++) {
        uint8_t c = (uint8_t)*p;
        if (c < GFX_FONT_FIRST || c > GFX_FONT_LAST) {
            c = '?';
        }
        ref_glyph(cx, y, c, scale);
        cx += GFX_FONT_ADVANCE * scale;
    }
    render(scene_text, got);
    CHECK_EQ_INT(frame_diff(), 0);
    CHECK_EQ_INT(s_ret, gfx_text_width(s, scale));
}

static void test_gfx_text_glyph_at_scale_1_matches_font_table(void)
{
    s_a = 10;
    s_b = 16;   /* exactly page 2 */
    s_str = "A";
    s_scale = 1u;
    render(scene_text, got);
    CHECK_EQ_INT(s_ret, 6);
    int n = 0;
    for (int col = 0; col < GFX_FONT_W; col++) {
        for (int row = 0; row < GFX_FONT_H; row++) {
            const int bit = (font_col('A', col) >> row) & 1;
            CHECK_EQ_INT(got[16 + row][10 + col], bit);
            n += bit;
        }
        CHECK_EQ_INT(got[23][10 + col], 0);   /* the row below the cell stays clear */
    }
    CHECK_EQ_INT(frame_count(got), n);       /* nothing outside the glyph, blank column 15 */
    check_text(0, 0, "Hello, World! 0123456789", 1u);
    check_text(2, 40, "abcdefghijklmnopqrstu", 1u);
    check_text(2, 48, "vwxyz {|}~ -12.5" GFX_STR_DEGREE "C", 1u);
}

static void test_gfx_text_glyph_at_scale_2_matches_font_table(void)
{
    s_a = 20;
    s_b = 8;
    s_str = "g";
    s_scale = 2u;
    render(scene_text, got);
    CHECK_EQ_INT(s_ret, 12);
    for (int col = 0; col < GFX_FONT_W; col++) {
        for (int row = 0; row < GFX_FONT_H; row++) {
            const int bit = (font_col('g', col) >> row) & 1;
            for (int i = 0; i < 2; i++) {
                for (int j = 0; j < 2; j++) {
                    CHECK_EQ_INT(got[8 + row * 2 + j][20 + col * 2 + i], bit);
                }
            }
        }
    }
    check_text(1, 3, "Az9" GFX_STR_DEGREE, 2u);
    check_text(0, 30, "-180", 3u);
    check_text(5, 1, "W8", 4u);
}

static void test_gfx_text_glyph_straddling_pages_renders_both_halves(void)
{
    /* y = 5: rows 5..7 on page 0, rows 8..11 on page 1 */
    check_text(30, 5, "B", 1u);
    int top_half = 0;
    int bottom_half = 0;
    for (int x = 30; x < 35; x++) {
        for (int y = 5; y < 8; y++) {
            top_half += got[y][x];
        }
        for (int y = 8; y < 12; y++) {
            bottom_half += got[y][x];
        }
    }
    CHECK(top_half > 0);
    CHECK(bottom_half > 0);
    for (int16_t y = -7; y <= 64; y++) {
        check_text(40, y, "Mg%", 1u);
    }
    for (int16_t y = -21; y <= 63; y += 5) {
        check_text(7, y, "47" GFX_STR_DEGREE, 3u);   /* spans up to 4 pages */
    }
}

static void test_gfx_text_clips_at_screen_edges(void)
{
    check_text(-3, 10, "XYZ", 1u);
    check_text(-17, 10, "XYZ", 1u);
    check_text(123, 20, "XYZ", 1u);
    check_text(127, 20, "XYZ", 2u);
    check_text(60, -3, "qjy", 1u);
    check_text(60, 60, "Tall", 2u);
    check_text(-200, 30, "0123456789012345678901234567890123456789", 1u);
    check_text(INT16_MIN, 30, "abc", 1u);
    check_text(INT16_MAX, 30, "abc", 4u);
    check_text(10, INT16_MIN, "abc", 4u);
    check_text(10, INT16_MAX, "abc", 4u);
}

static void test_gfx_text_nonprintable_bytes_draw_as_question_mark(void)
{
    check_text(0, 0, "a\tb\x1f\x80\xff", 1u);
    s_a = 0;
    s_b = 0;
    s_str = "\x01";
    s_scale = 1u;
    render(scene_text, got);
    ref_clear();
    ref_glyph(0, 0, '?', 1);
    CHECK_EQ_INT(frame_diff(), 0);
}

static void test_gfx_text_P_draws_like_text(void)
{
    static const char msg[] PROGMEM = "Cal 3/6 " GFX_STR_DEGREE;
    check_text(4, 19, "Cal 3/6 " GFX_STR_DEGREE, 2u);
    static frame_t ram;
    memcpy(ram, got, sizeof ram);
    s_str = msg;
    render(scene_text_P, got);
    CHECK(memcmp(ram, got, sizeof ram) == 0);
    CHECK_EQ_INT(s_ret, 108);   /* 9 characters x 6 x 2 */
}

/* ------------------------------------------------------------------ showcase frames */

static void scene_charset(gfx_page_t *pg)
{
    char line[22];
    int c = GFX_FONT_FIRST;
    for (int16_t row = 0; c <= GFX_FONT_LAST; row++) {
        int n = 0;
        while (n < 21 && c <= GFX_FONT_LAST) {
            line[n++] = (char)c++;
        }
        line[n] = '\0';
        gfx_text(pg, 1, (int16_t)(1 + row * 9), line, 1u);
    }
    gfx_text(pg, 1, 47, "-12.5" GFX_STR_DEGREE "C", 2u);
    gfx_text(pg, 87, 51, "OK 90%", 1u);
    gfx_invert_rect(pg, 84, 46, 44, 16);   /* white-on-black label: text first, then XOR */
}

static void scene_digits(gfx_page_t *pg)
{
    gfx_text(pg, 1, 1, "01234", 3u);
    gfx_text(pg, 1, 25, "56789", 3u);
    gfx_text(pg, 1, 49, "359" GFX_STR_DEGREE " N", 2u);
    gfx_circle(pg, 110, 53, 10, true);
    gfx_line(pg, 110, 53, 116, 45, true);
    gfx_fill_circle(pg, 110, 53, 2, true);
}

static void write_pbm(const char *path, frame_t a, frame_t b)
{
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        printf("  cannot write %s\n", path);
        return;
    }
    fprintf(f, "P1\n%d %d\n", GFX_WIDTH, 2 * GFX_HEIGHT + 4);
    for (int y = 0; y < 2 * GFX_HEIGHT + 4; y++) {
        for (int x = 0; x < GFX_WIDTH; x++) {
            int v = 0;
            if (y < GFX_HEIGHT) {
                v = a[y][x];
            } else if (y >= GFX_HEIGHT + 4) {
                v = b[y - GFX_HEIGHT - 4][x];
            }
            fputc(v ? '1' : '0', f);
        }
        fputc('\n', f);
    }
    fclose(f);
}

static void test_gfx_charset_frame_shows_every_glyph(void)
{
    static frame_t charset;
    render(scene_charset, charset);
    for (int c = GFX_FONT_FIRST; c <= GFX_FONT_LAST; c++) {
        const int i = c - GFX_FONT_FIRST;
        const int x0 = 1 + (i % 21) * GFX_FONT_ADVANCE;
        const int y0 = 1 + (i / 21) * 9;
        for (int col = 0; col < GFX_FONT_W; col++) {
            for (int row = 0; row < GFX_FONT_H; row++) {
                CHECK_EQ_INT(charset[y0 + row][x0 + col], (font_col((uint8_t)c, col) >> row) & 1);
            }
        }
    }
    render(scene_digits, got);
    CHECK(frame_count(got) > 0);
    const char *path = getenv("GFX_FRAME_PBM");
    if (path != NULL && path[0] != '\0') {
        write_pbm(path, charset, got);
    }
}

int main(void)
{
    RUN(test_gfx_page_begin_clears_buffer_and_sets_page);
    RUN(test_gfx_pixel_sets_column_byte_bit_of_its_row);
    RUN(test_gfx_pixel_clips_at_screen_edges);
    RUN(test_gfx_page_beyond_last_draws_nothing);
    RUN(test_gfx_hline_vline_clip_to_page_and_screen);
    RUN(test_gfx_spans_with_on_false_clear_pixels);
    RUN(test_gfx_rect_and_fill_rect_match_reference_when_clipped);
    RUN(test_gfx_invert_rect_xors_and_twice_restores);
    RUN(test_gfx_line_across_pages_matches_reference);
    RUN(test_gfx_line_is_one_pixel_per_major_step_within_half_pixel);
    RUN(test_gfx_line_outside_coordinate_range_draws_nothing);
    RUN(test_gfx_circle_matches_midpoint_reference);
    RUN(test_gfx_circle_is_symmetric_and_near_radius);
    RUN(test_gfx_fill_circle_is_the_outline_and_its_inside);
    RUN(test_gfx_circle_negative_or_huge_radius_draws_nothing);
    RUN(test_gfx_font_table_is_well_formed);
    RUN(test_gfx_font_holds_every_shown_character);
    RUN(test_gfx_text_width_is_advance_times_scale);
    RUN(test_gfx_text_glyph_at_scale_1_matches_font_table);
    RUN(test_gfx_text_glyph_at_scale_2_matches_font_table);
    RUN(test_gfx_text_glyph_straddling_pages_renders_both_halves);
    RUN(test_gfx_text_clips_at_screen_edges);
    RUN(test_gfx_text_nonprintable_bytes_draw_as_question_mark);
    RUN(test_gfx_text_P_draws_like_text);
    RUN(test_gfx_charset_frame_shows_every_glyph);
    return unit_summary();
}
