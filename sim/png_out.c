/*
 * png_out.c - the OLED picture as PNG or text (see png_out.h).
 *
 * simavr's ssd1306_virt.c keeps flags for A0/A1 (SSD1306_FLAG_SEGMENT_REMAP_0 set = A0),
 * C0/C8 (SSD1306_FLAG_COM_SCAN_NORMAL set = C0), A6/A7 and AE/AF; start line and display
 * offset are ignored by the part and so here.
 */
#include "png_out.h"

#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <ssd1306_virt.h>

#define SCALE 4
#define BEZEL 8

void oled_view_blank(oled_view_t *v)
{
    memset(v, 0, sizeof(*v));
    v->contrast = 0x7F;
}

void oled_view_from_ssd1306(const struct ssd1306_t *ssd, oled_view_t *v)
{
    oled_view_blank(v);
    ssd1306_t *s = (ssd1306_t *)ssd;  /* the part's flag getter is not const-correct */
    v->on = ssd1306_get_flag(s, SSD1306_FLAG_DISPLAY_ON) != 0;
    v->contrast = ssd->contrast_register;
    bool seg_a0 = ssd1306_get_flag(s, SSD1306_FLAG_SEGMENT_REMAP_0) != 0;
    bool com_c0 = ssd1306_get_flag(s, SSD1306_FLAG_COM_SCAN_NORMAL) != 0;
    bool inverted = ssd1306_get_flag(s, SSD1306_FLAG_DISPLAY_INVERTED) != 0;
    if (!v->on) {
        return;
    }
    for (int y = 0; y < OLED_H; y++) {
        int row = com_c0 ? OLED_H - 1 - y : y;
        for (int x = 0; x < OLED_W; x++) {
            int col = seg_a0 ? OLED_W - 1 - x : x;
            uint8_t bit = (uint8_t)((ssd->vram[row / 8][col] >> (row % 8)) & 1u);
            v->px[y][x] = inverted ? (uint8_t)!bit : bit;
        }
    }
}

uint32_t oled_view_lit(const oled_view_t *v)
{
    uint32_t n = 0;
    for (int y = 0; y < OLED_H; y++) {
        for (int x = 0; x < OLED_W; x++) {
            n += v->px[y][x];
        }
    }
    return n;
}

static int write_tmp_and_rename(const char *path, const char *tmp)
{
    if (rename(tmp, path) != 0) {
        remove(tmp);
        return -1;
    }
    return 0;
}

int png_out_write(const char *path, const oled_view_t *v)
{
    const int w = OLED_W * SCALE + 2 * BEZEL;
    const int h = OLED_H * SCALE + 2 * BEZEL;
    char tmp[1024];
    snprintf(tmp, sizeof(tmp), "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (f == NULL) {
        return -1;
    }
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png != NULL ? png_create_info_struct(png) : NULL;
    uint8_t *row = malloc((size_t)w * 3u);
    if (png == NULL || info == NULL || row == NULL || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        free(row);
        fclose(f);
        remove(tmp);
        return -1;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);

    /* lit pixel colour: pale blue-white, dimmed by the contrast setting */
    double k = 0.55 + 0.45 * (double)v->contrast / 255.0;
    const uint8_t lit[3] = { (uint8_t)(190.0 * k + 40.0), (uint8_t)(215.0 * k + 30.0),
                             (uint8_t)(230.0 * k + 25.0) };
    const uint8_t dark[3] = { 20, 22, 28 };
    const uint8_t gap[3] = { 9, 10, 13 };
    const uint8_t bezel[3] = { 36, 36, 40 };
    for (int y = 0; y < h; y++) {
        for (int x = 0; x < w; x++) {
            const uint8_t *c = bezel;
            int gx = x - BEZEL;
            int gy = y - BEZEL;
            if (gx >= 0 && gy >= 0 && gx < OLED_W * SCALE && gy < OLED_H * SCALE) {
                int px = gx / SCALE;
                int py = gy / SCALE;
                bool in_gap = (gx % SCALE) == SCALE - 1 || (gy % SCALE) == SCALE - 1;
                c = in_gap ? gap : (v->px[py][px] ? lit : dark);
            }
            memcpy(&row[x * 3], c, 3);
        }
        png_write_row(png, row);
    }
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    free(row);
    if (fclose(f) != 0) {
        remove(tmp);
        return -1;
    }
    return write_tmp_and_rename(path, tmp);
}

int png_out_write_text(const char *path, const oled_view_t *v)
{
    char tmp[1024];
    snprintf(tmp, sizeof(tmp), "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (f == NULL) {
        return -1;
    }
    for (int y = 0; y < OLED_H; y++) {
        char line[OLED_W + 2];
        for (int x = 0; x < OLED_W; x++) {
            line[x] = v->px[y][x] ? '#' : '.';
        }
        line[OLED_W] = '\n';
        line[OLED_W + 1] = '\0';
        fputs(line, f);
    }
    if (fclose(f) != 0) {
        remove(tmp);
        return -1;
    }
    return write_tmp_and_rename(path, tmp);
}
