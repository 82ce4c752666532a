/**
 * @file png_out.h
 * @brief What the SSD1306 module shows, read from simavr's part (vram[page][column]), as a
 * PNG (x4, with visible pixel gaps) or as text.
 *
 * Glass orientation is that of the common 0.96" 128x64 modules: with segment remap (0xA1)
 * and COM scan remapped (0xC8) the picture is upright, column 0 on the left and page 0 at the
 * top; with the reset defaults (0xA0, 0xC0) it shows rotated by 180 degrees, as on the module.
 */
#ifndef PNG_OUT_H
#define PNG_OUT_H

#include <stdbool.h>
#include <stdint.h>

#define OLED_W 128
#define OLED_H 64

struct ssd1306_t;

/** The picture on the glass. */
typedef struct {
    uint8_t px[OLED_H][OLED_W];  /**< 1 = lit, after orientation, inversion and on/off */
    bool on;                     /**< display on (0xAF) */
    uint8_t contrast;            /**< 0x81 setting, scales the brightness */
} oled_view_t;

/** @brief Read the part's state into a view. */
void oled_view_from_ssd1306(const struct ssd1306_t *ssd, oled_view_t *v);

/** @brief A dark view (no display fitted, or never powered). */
void oled_view_blank(oled_view_t *v);

/** @brief Number of lit pixels. */
uint32_t oled_view_lit(const oled_view_t *v);

/** @brief Write the view as an RGB PNG scaled x4 (written to a temporary, then renamed). */
int png_out_write(const char *path, const oled_view_t *v);

/** @brief Write the view as 64 lines of 128 characters, '#' lit, '.' dark. */
int png_out_write_text(const char *path, const oled_view_t *v);

#endif /* PNG_OUT_H */
