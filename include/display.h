/**
 * @file display.h
 * @brief What the OLED shows, drawn page by page through one 128-byte page buffer.
 */
#ifndef DISPLAY_H
#define DISPLAY_H

#include <stdbool.h>
#include "app.h"
#include "compass.h"
#include "gfx.h"
#include "i2c_bus.h"
#include "mpu9250.h"

typedef struct {
    const i2c_bus_t *bus;
    bool present;            /**< the SSD1306 acknowledged its set-up */
    /** Called between the pages of a compass frame, with no page buffer on the stack (NULL:
     *  none); false stops the frame. */
    bool (*between_pages)(void);
} display_t;

/** @brief Set up the SSD1306; without an answer the display is marked absent. */
void display_init(display_t *d, const i2c_bus_t *bus);

/** @brief Set the display up again on its bus (after it stopped answering): whether it did. */
bool display_probe(display_t *d);

/** @brief Boot screen: firmware version and what was detected. */
void display_show_boot(display_t *d, const mpu9250_t *imu, cal_status_t cal);

/** @brief Calibration screen: which procedure, what to do, what is left (faces, coverage). */
void display_show_cal(display_t *d, const calp_t *p);

/** @brief The compass: rose, heading digits, roll, pitch and status marks (compass.h). */
void display_show_compass(display_t *d, const compass_view_t *view);

#endif /* DISPLAY_H */
