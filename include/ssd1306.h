/**
 * @file ssd1306.h
 * @brief SSD1306 128x64 OLED over the abstract I2C bus, written one 128-byte page at a time.
 */
#ifndef SSD1306_H
#define SSD1306_H

#include <stdint.h>
#include "i2c_bus.h"
#include "status.h"

#define SSD1306_ADDR 0x3Cu      /**< SA0 low (most modules) */
#define SSD1306_CTRL_DATA 0x40u /**< control byte: GDDRAM data follows (Co = 0, D/C# = 1) */

/** @brief Send the power-up sequence (page addressing mode, charge pump on, display on). */
status_t ssd1306_init(const i2c_bus_t *bus) WARN_UNUSED;

/** Bytes of the page selection: control byte, page start, column low and high nibbles. */
#define SSD1306_SELECT_LEN 4u

/**
 * @brief The ssd1306_select_page() transfer written into @p cmd, for a caller that keeps it
 * in a buffer of its own (the control byte, 0x00, first).
 */
static inline void ssd1306_select_cmd(uint8_t cmd[SSD1306_SELECT_LEN], uint8_t page)
{
    cmd[0] = 0x00u;                          /* control: commands */
    cmd[1] = (uint8_t)(0xB0u | (page & 7u)); /* page start */
    cmd[2] = 0x00u;                          /* column low nibble 0 */
    cmd[3] = 0x10u;                          /* column high nibble 0 */
}

/**
 * @brief Point the RAM cursor at column 0 of @p page (page addressing mode).
 */
status_t ssd1306_select_page(const i2c_bus_t *bus, uint8_t page) WARN_UNUSED;

/**
 * @brief Write one page: @p ctrl_and_data is SSD1306_CTRL_DATA followed by 128 column bytes
 * (129 bytes, so that the whole page goes in one bus transfer without a copy).
 */
status_t ssd1306_write_page(const i2c_bus_t *bus, uint8_t page, const uint8_t *ctrl_and_data)
    WARN_UNUSED;

#endif /* SSD1306_H */
