/**
 * @file ssd1306.c
 * @brief SSD1306 commands (datasheet rev 1.1 section 10; HARDWARE.md 4.2-4.3).
 */
#include "ssd1306.h"
#include "pgm.h"

#include <string.h>

/* Control byte 0x00 (all commands), then one command and its arguments per line. Start line
 * (0x40) is left at its reset value 0 and never sent. */
static const uint8_t INIT_SEQ[] PROGMEM = {
    0x00u,             /* control: command stream */
    0xAEu,             /* display off while configuring */
    0xD5u, 0x80u,      /* clock: divide ratio 1, oscillator 8 (reset value) */
    0xA8u, 0x3Fu,      /* multiplex ratio 64 */
    0xD3u, 0x00u,      /* no vertical offset */
    0x8Du, 0x14u,      /* charge pump on (must precede 0xAF) */
    0x20u, 0x02u,      /* page addressing mode, stated explicitly: parts differ at reset */
    0xA1u,             /* column 127 -> SEG0 and ... */
    0xC8u,             /* ... COM scan reversed: upright picture on common modules */
    0xDAu, 0x12u,      /* alternative COM pins for 128x64 */
    0x81u, 0xCFu,      /* contrast */
    0xD9u, 0xF1u,      /* pre-charge for the internal charge pump */
    0xDBu, 0x40u,      /* VCOMH deselect level used by common modules */
    0xA4u,             /* display follows RAM */
    0xA6u,             /* normal, not inverted */
    0x2Eu,             /* scrolling off */
    0xAFu,             /* display on */
};

status_t ssd1306_init(const i2c_bus_t *bus)
{
    SAVE_RUN("r15");
    uint8_t seq[sizeof INIT_SEQ];
    memcpy_P(seq, INIT_SEQ, sizeof seq);
    return bus->transfer(bus->ctx, SSD1306_ADDR, seq, (uint8_t)sizeof seq, 0, 0u);
}

status_t ssd1306_select_page(const i2c_bus_t *bus, uint8_t page)
{
    uint8_t cmd[SSD1306_SELECT_LEN];
    ssd1306_select_cmd(cmd, page);
    return bus->transfer(bus->ctx, SSD1306_ADDR, cmd, SSD1306_SELECT_LEN, 0, 0u);
}

status_t ssd1306_write_page(const i2c_bus_t *bus, uint8_t page, const uint8_t *ctrl_and_data)
{
    status_t st = ssd1306_select_page(bus, page);
    if (st == STATUS_OK) {
        st = bus->transfer(bus->ctx, SSD1306_ADDR, ctrl_and_data, 129u, 0, 0u);
    }
    return st;
}
