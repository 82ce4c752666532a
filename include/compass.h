/**
 * @file compass.h
 * @brief The compass screen as a page scene: a rose whose card turns with the heading, the
 * heading in large digits, roll and pitch, and status marks.
 *
 * Layout (128 x 64): the rose fills the left half (circle of radius COMPASS_ROSE_R around
 * (COMPASS_CX, COMPASS_CY)); the top of the screen is the board's nose, marked by a fixed tick
 * at the top of the circle. The card (N, E, S, W letters and a needle from the centre towards
 * north) is turned by minus the heading, so with the board facing east (90 deg) the needle and
 * the N point left. The right half holds, top to bottom: status marks, the heading as three
 * digits ("037") at scale 3 with a small degree sign, "R" roll and "P" pitch with one decimal,
 * right-aligned so that the decimal points line up.
 *
 * The positions below are part of the interface so that tests (and other screens) can place
 * reference text exactly where the scene puts it.
 */
#ifndef COMPASS_H
#define COMPASS_H

#include <stdint.h>

#include "gfx.h"

/** @name Status flags of compass_view_t::flags */
/** @{ */
#define COMPASS_CAL    0x01u  /**< every sensor calibrated: "CAL", else "UNCAL" */
#define COMPASS_FAULT  0x02u  /**< a sensor fault: an inverted "!" */
#define COMPASS_STREAM 0x04u  /**< a serial stream is on: "S" */
#define COMPASS_NO_MAG 0x08u  /**< no magnetometer: the heading is unknown whatever its value */
/** @} */

/** @name Layout (screen pixels) */
/** @{ */
#define COMPASS_CX        31   /**< rose centre, column */
#define COMPASS_CY        31   /**< rose centre, row */
#define COMPASS_ROSE_R    30   /**< rose circle radius */
#define COMPASS_LETTER_R  22   /**< radius of the centres of the N/E/S/W letters */
#define COMPASS_NEEDLE_R  15   /**< needle length, centre to tip */
#define COMPASS_PANEL_X   66   /**< left edge of the right-hand text */
#define COMPASS_STATUS_Y  0    /**< top row of the status marks */
#define COMPASS_FAULT_X   108  /**< the fault mark's glyph cell, inverted with a 1 px margin */
#define COMPASS_STREAM_X  121  /**< the stream mark's glyph cell */
#define COMPASS_HDG_Y     12   /**< top row of the heading digits */
#define COMPASS_HDG_SCALE 3u   /**< scale of the heading digits (21 px high) */
#define COMPASS_DEG_X     (COMPASS_PANEL_X + 3 * GFX_FONT_ADVANCE * 3)  /**< degree sign */
#define COMPASS_ROLL_Y    40   /**< top row of the roll line */
#define COMPASS_PITCH_Y   52   /**< top row of the pitch line */
/** @} */

/** What the compass screen shows; filled by the caller from the attitude estimate. */
typedef struct {
    int16_t heading_d10;  /**< true heading, tenths of a degree, 0..3599 (larger values wrap
                               modulo 3600); negative = unknown: "---", no card */
    int16_t roll_d10;     /**< roll, tenths of a degree, -1800..1800 */
    int16_t pitch_d10;    /**< pitch, tenths of a degree, -900..900 */
    uint8_t flags;        /**< COMPASS_CAL | COMPASS_FAULT | COMPASS_STREAM | COMPASS_NO_MAG */
    const char *fault_P;  /**< with COMPASS_FAULT: the device in fault (flash), shown in place
                               of the calibration mark; NULL: the mark alone */
} compass_view_t;

/**
 * @brief Draw the compass screen into one page. Run it once per page 0..GFX_PAGES-1 (it keeps
 * no state, so any page can be drawn alone and the pages add up to the whole picture).
 * @param pg the page being drawn (gfx_page_begin() done)
 * @param v  what to show; any int16_t values are drawn without leaving the layout (roll and
 *           pitch outside their ranges are printed as they are)
 */
void compass_scene(gfx_page_t *pg, const compass_view_t *v);

/**
 * @brief gfx_text_P() at scale 1 with the position in bytes (the screens' fixed texts share
 * this one call: each caller then loads three bytes less).
 */
void compass_text_P(gfx_page_t *pg, uint8_t x, uint8_t y, const char *s);

#endif /* COMPASS_H */
