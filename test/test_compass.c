/**
 * @file test_compass.c
 * @brief The compass screen, rendered page by page into a host 128x64 frame: the card turns
 * the right way (checked against float trigonometry here on the host), the text regions equal
 * reference renderings of the expected strings, and no input draws outside the layout.
 *
 * With COMPASS_FRAME_PBM=<file> in the environment, two sample frames are written as a PBM
 * (tools/gen_font.py --png OUT --pbm FILE turns it into a PNG).
 */
#include <stdlib.h>
#include <string.h>

#include "compass.h"
#include "gfx.h"
#include "unit.h"

typedef uint8_t frame_t[GFX_HEIGHT][GFX_WIDTH];   /* 0/1 per pixel, [y][x] */

static frame_t got;
static frame_t want;

/* Tolerances of the card geometry against exact trigonometry. */
#define NEEDLE_SECTOR_DEG 10.0   /* needle pixels 6..15 px out lie within this of north */
#define NEEDLE_TIP_PX     1.5    /* a lit pixel this close to the ideal tip */
#define LETTER_SLACK_PX   1      /* letter cell within this of the ideal place, each axis */
/* The letters' placement error bound: half a pixel of rounding plus the table's 1.5-degree
 * worst case at the letter radius, 22 * sin(1.5 deg) = 0.58 px, plus its 1/255 quantisation. */
#define LETTER_MAX_ERR_PX (0.5 + 0.58 + 0.05)
/* A line lights one pixel per step of its major axis: 6..15 px out along a diagonal that is
 * (15 - 6) / sqrt(2), so at least 6 pixels whatever the heading. */
#define NEEDLE_MIN_PIXELS 6

/* ------------------------------------------------------------------ helpers */

typedef void (*scene_fn)(gfx_page_t *pg);

static compass_view_t s_view;

static void scene_compass(gfx_page_t *pg)
{
    compass_scene(pg, &s_view);
}

static void unpack(const gfx_page_t *pg, uint8_t p, frame_t out)
{
    for (int x = 0; x < GFX_WIDTH; x++) {
        for (int b = 0; b < 8; b++) {
            out[p * 8 + b][x] = (uint8_t)((pg->buf[x] >> b) & 1u);
        }
    }
}

/* The picture loop: run the scene once per page, unpack each page into the frame. */
static void render_scene(scene_fn scene, frame_t out)
{
    gfx_page_t pg;
    for (uint8_t p = 0u; p < GFX_PAGES; p++) {
        gfx_page_begin(&pg, p);
        scene(&pg);
        CHECK_EQ_INT(pg.page, p);
        unpack(&pg, p, out);
    }
}

static void render(int16_t heading_d10, int16_t roll_d10, int16_t pitch_d10, uint8_t flags,
                   frame_t out)
{
    s_view.heading_d10 = heading_d10;
    s_view.roll_d10 = roll_d10;
    s_view.pitch_d10 = pitch_d10;
    s_view.flags = flags;
    render_scene(scene_compass, out);
}

/* Pixels that differ between a and b inside the box [x0, x1] x [y0, y1]; prints the first. */
static int box_diff(const frame_t a, const frame_t b, int x0, int y0, int x1, int y1)
{
    int n = 0;
    for (int y = y0; y <= y1; y++) {
        for (int x = x0; x <= x1; x++) {
            if (a[y][x] != b[y][x]) {
                if (n == 0) {
                    printf("  first difference at (%d, %d): got %d want %d\n", x, y, a[y][x],
                           b[y][x]);
                }
                n++;
            }
        }
    }
    return n;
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

/* Distance and clockwise-from-up bearing (degrees) of a pixel from the rose centre. */
static double dist(int x, int y)
{
    return hypot((double)(x - COMPASS_CX), (double)(y - COMPASS_CY));
}

static double bearing_deg(int x, int y)
{
    return atan2((double)(x - COMPASS_CX), (double)(COMPASS_CY - y)) * 180.0 / M_PI;
}

/* a - b folded into -180..180. */
static double angle_diff(double a, double b)
{
    double d = fmod(a - b, 360.0);
    if (d > 180.0) {
        d -= 360.0;
    } else if (d < -180.0) {
        d += 360.0;
    }
    return d;
}

/* Reference scene: up to four text items and an optional inverted box, from the parameters. */
typedef struct {
    int16_t x, y;
    const char *s;
    uint8_t scale;
} text_item_t;

static text_item_t r_items[4];
static int r_nitems;
static bool r_invert;
static int16_t r_inv[4];

static void ref_reset(void)
{
    r_nitems = 0;
    r_invert = false;
}

static void ref_add(int16_t x, int16_t y, const char *s, uint8_t scale)
{
    r_items[r_nitems].x = x;
    r_items[r_nitems].y = y;
    r_items[r_nitems].s = s;
    r_items[r_nitems].scale = scale;
    r_nitems++;
}

static void scene_ref(gfx_page_t *pg)
{
    for (int i = 0; i < r_nitems; i++) {
        gfx_text(pg, r_items[i].x, r_items[i].y, r_items[i].s, r_items[i].scale);
    }
    if (r_invert) {
        gfx_invert_rect(pg, r_inv[0], r_inv[1], r_inv[2], r_inv[3]);
    }
}

/* Whether the 5x7 glyph of c sits exactly with its cell's top-left corner at (x, y). */
static bool glyph_at(const frame_t f, int x, int y, char c)
{
    if (x < 0 || y < 0 || x + GFX_FONT_W > GFX_WIDTH || y + GFX_FONT_H > GFX_HEIGHT) {
        return false;
    }
    const uint8_t *g = gfx_glyph_P((uint8_t)c);
    for (int col = 0; col < GFX_FONT_W; col++) {
        for (int row = 0; row < GFX_FONT_H; row++) {
            if (f[y + row][x + col] != ((g[col] >> row) & 1u)) {
                return false;
            }
        }
    }
    return true;
}

/* Whether the glyph of c is found centred within LETTER_SLACK_PX of the point at bearing
 * b_deg and radius r of the rose. */
static bool glyph_near(const frame_t f, double b_deg, double r, char c)
{
    const double rad = b_deg * M_PI / 180.0;
    const int cx = (int)lround(COMPASS_CX + r * sin(rad));
    const int cy = (int)lround(COMPASS_CY - r * cos(rad));
    for (int dy = -LETTER_SLACK_PX; dy <= LETTER_SLACK_PX; dy++) {
        for (int dx = -LETTER_SLACK_PX; dx <= LETTER_SLACK_PX; dx++) {
            if (glyph_at(f, cx - 2 + dx, cy - 3 + dy, c)) {
                return true;
            }
        }
    }
    return false;
}

/* The needle in frame f points at bearing north_deg: its pixels 6..15 px out lie within
 * NEEDLE_SECTOR_DEG of it, there are enough of them, one is at the tip, and nothing lies
 * 4..16 px out in the opposite half. Returns the number of failed conditions. */
static int needle_errors(const frame_t f, double north_deg)
{
    int errors = 0;
    int along = 0;
    bool tip = false;
    const double rad = north_deg * M_PI / 180.0;
    const double tx = COMPASS_CX + COMPASS_NEEDLE_R * sin(rad);
    const double ty = COMPASS_CY - COMPASS_NEEDLE_R * cos(rad);
    for (int y = 0; y < GFX_HEIGHT; y++) {
        for (int x = 0; x < 64; x++) {
            if (!f[y][x]) {
                continue;
            }
            const double d = dist(x, y);
            const double off = fabs(angle_diff(bearing_deg(x, y), north_deg));
            if (d >= 6.0 && d <= COMPASS_NEEDLE_R + 0.5) {
                if (off > NEEDLE_SECTOR_DEG) {
                    errors++;
                }
                along++;
            }
            if (d >= 4.0 && d <= COMPASS_NEEDLE_R + 1.0 && off > 90.0) {
                errors++;
            }
            if (hypot(x - tx, y - ty) <= NEEDLE_TIP_PX) {
                tip = true;
            }
        }
    }
    if (along < NEEDLE_MIN_PIXELS) {
        errors++;
    }
    if (!tip) {
        errors++;
    }
    return errors;
}

/* ------------------------------------------------------------------ the card */

static void test_compass_needle_points_north_for_cardinal_and_odd_headings(void)
{
    static const int16_t headings[] = { 0, 900, 1800, 2700, 375, 1234, 3599 };
    for (size_t i = 0; i < sizeof headings / sizeof headings[0]; i++) {
        render(headings[i], 0, 0, COMPASS_CAL, got);
        const double north = -headings[i] / 10.0;
        CHECK_EQ_INT(needle_errors(got, north), 0);
        /* the wrong way round (north at +H) must fail the same check, where that differs */
        if (fabs(angle_diff(north, -north)) > 2.0 * NEEDLE_SECTOR_DEG) {
            CHECK(needle_errors(got, -north) > 0);
        }
        CHECK(needle_errors(got, north + 180.0) > 0);
    }
    /* spelled out: facing east the needle points left, facing south down, facing west right */
    int left = 0;
    int right = 0;
    render(900, 0, 0, 0u, got);
    for (int y = COMPASS_CY - 16; y <= COMPASS_CY + 16; y++) {
        for (int x = COMPASS_CX - 16; x <= COMPASS_CX + 16; x++) {
            if (got[y][x] && dist(x, y) > 3.0) {
                left += x < COMPASS_CX;
                right += x > COMPASS_CX;
            }
        }
    }
    CHECK(left >= 10);
    CHECK_EQ_INT(right, 0);
}

static void test_compass_letters_sit_at_turned_cardinal_points(void)
{
    static const int16_t headings[] = { 0, 900, 1800, 2700, 375, 2963 };
    static const char letters[] = "NESW";
    for (size_t i = 0; i < sizeof headings / sizeof headings[0]; i++) {
        render(headings[i], 0, 0, 0u, got);
        for (int k = 0; k < 4; k++) {
            const double b = k * 90.0 - headings[i] / 10.0;
            CHECK(glyph_near(got, b, COMPASS_LETTER_R, letters[k]));
            CHECK(!glyph_near(got, b + 180.0, COMPASS_LETTER_R, letters[k]));
        }
    }
    /* facing east, N is on the left of the centre */
    render(900, 0, 0, 0u, got);
    CHECK(glyph_at(got, COMPASS_CX - COMPASS_LETTER_R - 2, COMPASS_CY - 3, 'N'));
}

static void test_compass_card_follows_a_full_turn(void)
{
    for (int16_t h = 0; h < 3600; h += 15) {
        render(h, 0, 0, 0u, got);
        const double north = -h / 10.0;
        CHECK_EQ_INT(needle_errors(got, north), 0);
        CHECK(glyph_near(got, north, COMPASS_LETTER_R, 'N'));
        CHECK(glyph_near(got, north + 180.0, COMPASS_LETTER_R, 'S'));
    }
}

/* The centre column and row of glyph c, found within 2 px of (ex, ey); false if it is not. */
static bool find_glyph_centre(const frame_t f, double ex, double ey, char c, int *gx, int *gy)
{
    const int x0 = (int)lround(ex);
    const int y0 = (int)lround(ey);
    for (int dy = -2; dy <= 2; dy++) {
        for (int dx = -2; dx <= 2; dx++) {
            if (glyph_at(f, x0 + dx - 2, y0 + dy - 3, c)) {
                *gx = x0 + dx;
                *gy = y0 + dy;
                return true;
            }
        }
    }
    return false;
}

static void test_compass_letter_placement_error_is_within_table_bound(void)
{
    double worst = 0.0;
    for (int16_t h = 0; h < 3600; h += 2) {
        render(h, 0, 0, 0u, got);
        const double rad = -h / 10.0 * M_PI / 180.0;
        const double ex = COMPASS_CX + COMPASS_LETTER_R * sin(rad);
        const double ey = COMPASS_CY - COMPASS_LETTER_R * cos(rad);
        int gx = 0;
        int gy = 0;
        CHECK(find_glyph_centre(got, ex, ey, 'N', &gx, &gy));
        const double e = fmax(fabs(gx - ex), fabs(gy - ey));
        worst = fmax(worst, e);
    }
    CHECK(worst <= LETTER_MAX_ERR_PX);
    printf("  worst letter placement error %.2f px (bound %.2f)\n", worst, LETTER_MAX_ERR_PX);
}

static void test_compass_needle_of_h_mirrors_needle_of_minus_h(void)
{
    static frame_t mirror;
    for (int16_t h = 5; h < 1800; h += 35) {
        render(h, 0, 0, 0u, got);
        render((int16_t)(3600 - h), 0, 0, 0u, mirror);
        int n = 0;
        for (int y = COMPASS_CY - 16; y <= COMPASS_CY + 16; y++) {
            for (int x = COMPASS_CX - 16; x <= COMPASS_CX + 16; x++) {
                if (dist(x, y) <= 16.0) {
                    n += got[y][x] != mirror[y][2 * COMPASS_CX - x];
                }
            }
        }
        CHECK_EQ_INT(n, 0);
    }
}

/* ------------------------------------------------------------------ text */

/* The heading band of the panel (between the status marks and the roll line). */
#define HDG_BOX COMPASS_PANEL_X - 2, COMPASS_STATUS_Y + 9, GFX_WIDTH - 1, COMPASS_ROLL_Y - 2

static void test_compass_heading_digits_equal_reference_text(void)
{
    static const struct {
        int16_t h;
        const char *text;
    } cases[] = {
        { 375, "038" }, { 374, "037" }, { 0, "000" }, { 4, "000" }, { 5, "001" },
        { 900, "090" }, { 1800, "180" }, { 2700, "270" }, { 3594, "359" }, { 3595, "000" },
        { 3599, "000" }, { 3600, "000" }, { 9999, "280" }, { INT16_MAX, "037" },
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        render(cases[i].h, 0, 0, COMPASS_CAL, got);
        ref_reset();
        ref_add(COMPASS_PANEL_X, COMPASS_HDG_Y, cases[i].text, COMPASS_HDG_SCALE);
        ref_add(COMPASS_DEG_X, COMPASS_HDG_Y, GFX_STR_DEGREE, 1u);
        render_scene(scene_ref, want);
        CHECK_EQ_INT(box_diff(got, want, HDG_BOX), 0);
    }
    /* the digits are large: scale 3, 21 rows */
    render(888, 0, 0, 0u, got);
    int rows = 0;
    for (int y = 0; y < GFX_HEIGHT; y++) {
        int lit = 0;
        for (int x = COMPASS_PANEL_X; x < COMPASS_DEG_X; x++) {
            lit += got[y][x];
        }
        rows += lit > 0 && y > COMPASS_STATUS_Y + 8 && y < COMPASS_ROLL_Y;
    }
    CHECK_EQ_INT(rows, 7 * 3);
}

static void test_compass_unknown_heading_shows_dashes_and_no_card(void)
{
    static frame_t no_mag;
    static const int16_t headings[] = { -5, -1, INT16_MIN };
    for (size_t i = 0; i < sizeof headings / sizeof headings[0]; i++) {
        render(headings[i], 12, -34, COMPASS_CAL, got);
        ref_reset();
        ref_add(COMPASS_PANEL_X, COMPASS_HDG_Y, "---", COMPASS_HDG_SCALE);
        render_scene(scene_ref, want);
        CHECK_EQ_INT(box_diff(got, want, HDG_BOX), 0);
        int inside = 0;
        int ring = 0;
        for (int y = 0; y < GFX_HEIGHT; y++) {
            for (int x = 0; x < 64; x++) {
                inside += got[y][x] && dist(x, y) < COMPASS_ROSE_R - 4;
                ring += got[y][x] && fabs(dist(x, y) - COMPASS_ROSE_R) < 1.0;
            }
        }
        CHECK_EQ_INT(inside, 0);     /* no needle, no letters */
        CHECK(ring > 150);           /* the rose itself stays */
    }
    /* no magnetometer: the same screen whatever the heading says */
    render(900, 12, -34, COMPASS_CAL | COMPASS_NO_MAG, no_mag);
    render(-1, 12, -34, COMPASS_CAL | COMPASS_NO_MAG, got);
    CHECK_EQ_INT(box_diff(got, no_mag, 0, 0, GFX_WIDTH - 1, GFX_HEIGHT - 1), 0);
    CHECK_EQ_INT(box_diff(got, want, HDG_BOX), 0);
}

/* Roll and pitch lines: label at the panel edge, value and degree sign on the right edge. */
static void expect_angle_lines(const char *roll, const char *pitch)
{
    static char r_buf[16];
    static char p_buf[16];
    snprintf(r_buf, sizeof r_buf, "%s" GFX_STR_DEGREE, roll);
    snprintf(p_buf, sizeof p_buf, "%s" GFX_STR_DEGREE, pitch);
    ref_reset();
    ref_add(COMPASS_PANEL_X, COMPASS_ROLL_Y, "R", 1u);
    ref_add((int16_t)(GFX_WIDTH - gfx_text_width(r_buf, 1u)), COMPASS_ROLL_Y, r_buf, 1u);
    ref_add(COMPASS_PANEL_X, COMPASS_PITCH_Y, "P", 1u);
    ref_add((int16_t)(GFX_WIDTH - gfx_text_width(p_buf, 1u)), COMPASS_PITCH_Y, p_buf, 1u);
    render_scene(scene_ref, want);
}

static void test_compass_roll_and_pitch_show_sign_and_one_decimal(void)
{
    static const struct {
        int16_t v;
        const char *text;
    } cases[] = {
        { -123, "-12.3" }, { 45, "4.5" }, { -5, "-0.5" }, { 5, "0.5" }, { 0, "0.0" },
        { -10, "-1.0" }, { 1800, "180.0" }, { -1800, "-180.0" }, { 900, "90.0" },
        { -900, "-90.0" }, { -1, "-0.1" }, { INT16_MIN, "-3276.8" }, { INT16_MAX, "3276.7" },
    };
    const size_t n = sizeof cases / sizeof cases[0];
    for (size_t i = 0; i < n; i++) {
        const size_t j = (i + 1u) % n;   /* pitch takes another case: no mix-up between them */
        render(375, cases[i].v, cases[j].v, COMPASS_CAL, got);
        expect_angle_lines(cases[i].text, cases[j].text);
        CHECK_EQ_INT(box_diff(got, want, COMPASS_PANEL_X - 2, COMPASS_ROLL_Y - 1, GFX_WIDTH - 1,
                              GFX_HEIGHT - 1), 0);
    }
}

static void test_compass_status_marks_follow_flags(void)
{
    for (uint8_t flags = 0u; flags < 16u; flags++) {
        render(375, 0, 0, flags, got);
        ref_reset();
        ref_add(COMPASS_PANEL_X, COMPASS_STATUS_Y, (flags & COMPASS_CAL) ? "CAL" : "UNCAL", 1u);
        if (flags & COMPASS_FAULT) {
            ref_add(COMPASS_FAULT_X, COMPASS_STATUS_Y, "!", 1u);
            r_invert = true;
            r_inv[0] = COMPASS_FAULT_X - 1;
            r_inv[1] = COMPASS_STATUS_Y;
            r_inv[2] = GFX_FONT_W + 2;
            r_inv[3] = GFX_FONT_H + 1;
        }
        if (flags & COMPASS_STREAM) {
            ref_add(COMPASS_STREAM_X, COMPASS_STATUS_Y, "S", 1u);
        }
        render_scene(scene_ref, want);
        CHECK_EQ_INT(box_diff(got, want, COMPASS_PANEL_X - 2, 0, GFX_WIDTH - 1,
                              COMPASS_STATUS_Y + 8), 0);
        /* independent of the reference: the fault box is lit where the glyph is not */
        CHECK_EQ_INT(got[COMPASS_STATUS_Y][COMPASS_FAULT_X - 1], (flags & COMPASS_FAULT) != 0);
    }
}

/* ------------------------------------------------------------------ robustness */

/* Every lit pixel is on the rose or in one of the panel's bands. */
static int pixels_outside_layout(const frame_t f)
{
    int n = 0;
    for (int y = 0; y < GFX_HEIGHT; y++) {
        for (int x = 0; x < GFX_WIDTH; x++) {
            if (!f[y][x]) {
                continue;
            }
            const bool rose = dist(x, y) <= COMPASS_ROSE_R + 0.5;
            const bool panel = x >= COMPASS_PANEL_X - 1
                && ((y >= COMPASS_STATUS_Y && y < COMPASS_STATUS_Y + 8)
                    || (y >= COMPASS_HDG_Y && y < COMPASS_HDG_Y + 7 * 3)
                    || (y >= COMPASS_ROLL_Y && y < COMPASS_ROLL_Y + 7)
                    || (y >= COMPASS_PITCH_Y && y < COMPASS_PITCH_Y + 7));
            n += !rose && !panel;
        }
    }
    return n;
}

static void test_compass_out_of_range_inputs_stay_inside_the_layout(void)
{
    static const int16_t headings[] = { 3600, 9999, INT16_MAX, -5, INT16_MIN, 0, 3599 };
    static const int16_t angles[] = { 1800, -1800, 900, -900, INT16_MIN, INT16_MAX, -5 };
    static const uint8_t flags[] = { 0u, 0x0Fu, 0xFFu };
    for (size_t h = 0; h < sizeof headings / sizeof headings[0]; h++) {
        for (size_t a = 0; a < sizeof angles / sizeof angles[0]; a++) {
            for (size_t f = 0; f < sizeof flags / sizeof flags[0]; f++) {
                render(headings[h], angles[a], angles[(a + 3u) % 7u], flags[f], got);
                CHECK_EQ_INT(pixels_outside_layout(got), 0);
            }
        }
    }
    /* headings past a full turn wrap */
    static frame_t wrapped;
    render(0, 0, 0, 0u, want);
    render(3600, 0, 0, 0u, got);
    CHECK_EQ_INT(box_diff(got, want, 0, 0, GFX_WIDTH - 1, GFX_HEIGHT - 1), 0);
    render(2799, 0, 0, 0u, want);
    render(9999, 0, 0, 0u, wrapped);
    CHECK_EQ_INT(box_diff(wrapped, want, 0, 0, GFX_WIDTH - 1, GFX_HEIGHT - 1), 0);
}

static void test_compass_each_page_renders_alone(void)
{
    static frame_t full;
    static frame_t alone;
    static const int16_t headings[] = { 375, -1, 2222 };
    for (size_t i = 0; i < sizeof headings / sizeof headings[0]; i++) {
        render(headings[i], -123, 45, COMPASS_FAULT | COMPASS_STREAM, full);
        memset(alone, 0, sizeof alone);
        gfx_page_t pg;
        for (int p = GFX_PAGES - 1; p >= 0; p--) {   /* backwards, each page on its own */
            memset(&pg, 0xA5, sizeof pg);
            gfx_page_begin(&pg, (uint8_t)p);
            compass_scene(&pg, &s_view);
            unpack(&pg, (uint8_t)p, alone);
        }
        CHECK_EQ_INT(box_diff(alone, full, 0, 0, GFX_WIDTH - 1, GFX_HEIGHT - 1), 0);
        /* page 5 alone, after drawing nothing else */
        gfx_page_begin(&pg, 5u);
        compass_scene(&pg, &s_view);
        memset(alone, 0, sizeof alone);
        unpack(&pg, 5u, alone);
        CHECK_EQ_INT(box_diff(alone, full, 0, 40, GFX_WIDTH - 1, 47), 0);
        /* a page beyond the screen stays blank */
        gfx_page_begin(&pg, GFX_PAGES);
        compass_scene(&pg, &s_view);
        int lit = 0;
        for (int x = 0; x < GFX_WIDTH; x++) {
            lit += pg.buf[x] != 0u;
        }
        CHECK_EQ_INT(lit, 0);
    }
    CHECK(frame_count(full) > 0);
}

/* ------------------------------------------------------------------ sample frames */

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

static void test_compass_sample_frames_render(void)
{
    static frame_t known;
    static frame_t unknown;
    render(375, -123, 45, COMPASS_CAL | COMPASS_STREAM, known);
    render(-1, 8, -5, COMPASS_FAULT | COMPASS_NO_MAG, unknown);
    CHECK(frame_count(known) > frame_count(unknown));   /* the card is only on the first */
    const char *path = getenv("COMPASS_FRAME_PBM");
    if (path != NULL && path[0] != '\0') {
        write_pbm(path, known, unknown);
    }
}

int main(void)
{
    RUN(test_compass_needle_points_north_for_cardinal_and_odd_headings);
    RUN(test_compass_letters_sit_at_turned_cardinal_points);
    RUN(test_compass_card_follows_a_full_turn);
    RUN(test_compass_letter_placement_error_is_within_table_bound);
    RUN(test_compass_needle_of_h_mirrors_needle_of_minus_h);
    RUN(test_compass_heading_digits_equal_reference_text);
    RUN(test_compass_unknown_heading_shows_dashes_and_no_card);
    RUN(test_compass_roll_and_pitch_show_sign_and_one_decimal);
    RUN(test_compass_status_marks_follow_flags);
    RUN(test_compass_out_of_range_inputs_stay_inside_the_layout);
    RUN(test_compass_each_page_renders_alone);
    RUN(test_compass_sample_frames_render);
    return unit_summary();
}
