/**
 * @file fuzz_serial.c
 * @brief libFuzzer target: the serial input (line reader, every command handler, MotionCal's
 * binary packet) and the sensor samples of the application, on the host core of src/.
 *
 * The input is a script of steps:
 *   0xF0 + 19 bytes   one raw sample to app_on_sample() (accel, gyro, field as 9 int16 little
 *                     endian, then a flag byte: bit 0 fresh, bit 1 field new, bit 2 overflow),
 *                     1 ms later than the last; every APP_WINDOW samples app_tick() runs
 *   0xF1 + 1 byte n   n milliseconds pass, app_tick() once a millisecond
 *   0xF2 + 1 byte c   the byte c arrives on the serial port (c may be 0xF0..0xF2)
 *   0xF3 + 1 byte k   a power cycle: app_init() again over the same EEPROM; k selects the
 *                     board (no IMU, MPU9250 without or with magnetometer)
 *   any other byte    arrives on the serial port
 * Besides the sanitizers' findings, the target aborts when an output byte is not printable
 * text or a line break, when a line is longer than the protocol's records can be, or when a
 * number prints as "nan" (no NaN may ever reach an output).
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "app.h"
#include "term.h"

static mpu9250_t dev;
static app_t app;
static uint8_t eeprom[1024];

static void mem_read(void *ctx, uint16_t addr, void *dst, uint16_t len)
{
    (void)ctx;
    if ((uint32_t)addr + len > sizeof eeprom) {
        abort();   /* the firmware must stay inside the ATmega328P's 1 KB */
    }
    memcpy(dst, &eeprom[addr], len);
}

static void mem_write(void *ctx, uint16_t addr, const void *src, uint16_t len)
{
    (void)ctx;
    if ((uint32_t)addr + len > sizeof eeprom) {
        abort();
    }
    memcpy(&eeprom[addr], src, len);
}

static const nvm_if_t nvm = { mem_read, mem_write, 0 };

/* the current output line, for the checks */
static char line[256];
static size_t line_len;

static void sink(char c)
{
    if (c == '\n') {
        line[line_len] = '\0';
        if (strstr(line, "nan") != NULL) {
            fprintf(stderr, "NaN in output: %s\n", line);
            abort();
        }
        line_len = 0u;
        return;
    }
    if (!((c >= 0x20 && c <= 0x7E) || c == '\r')) {
        fprintf(stderr, "byte 0x%02X in output\n", (unsigned)(uint8_t)c);
        abort();
    }
    if (line_len + 1u >= sizeof line) {
        fprintf(stderr, "output line longer than %zu bytes\n", sizeof line - 1u);
        abort();
    }
    line[line_len++] = c;
}

static void board(uint8_t kind)
{
    memset(&dev, 0, sizeof dev);
    dev.imu = (kind % 3u == 0u) ? IMU_NONE : IMU_MPU9250;
    dev.has_mag = (kind % 3u) == 2u;
    dev.asa[0] = (uint8_t)(100u + kind);
    dev.asa[1] = 128u;
    dev.asa[2] = (uint8_t)(200u - kind);
    dev.cfg = MPU9250_CONFIG_DEFAULT;
    line_len = 0u;
    term_init(sink);
    app_init(&app, &dev, &nvm);
}

static int16_t le16(const uint8_t *p)
{
    return (int16_t)(uint16_t)((uint16_t)p[0] | ((uint16_t)p[1] << 8));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    memset(eeprom, 0xFF, sizeof eeprom);
    board(2u);
    uint32_t now = 0u;
    unsigned samples = 0u;
    size_t i = 0u;
    while (i < size) {
        const uint8_t op = data[i++];
        if (op == 0xF0u && size - i >= 19u) {
            mpu9250_raw_t raw;
            memset(&raw, 0, sizeof raw);
            const uint8_t *p = &data[i];
            for (unsigned k = 0u; k < 3u; k++) {
                raw.accel[k] = le16(p + 2u * k);
                raw.gyro[k] = le16(p + 6u + 2u * k);
                raw.mag[k] = le16(p + 12u + 2u * k);
            }
            raw.fresh = (p[18] & 1u) != 0u;
            raw.mag_new = (p[18] & 2u) != 0u;
            raw.mag_overflow = (p[18] & 4u) != 0u;
            i += 19u;
            now++;
            if (app_sample_room(&app, 1u)) {
                app_on_sample(&app, &raw, now);
            }
            if (++samples % APP_WINDOW == 0u) {
                app_tick(&app, now);
            }
        } else if (op == 0xF1u && i < size) {
            const uint8_t n = data[i++];
            for (uint8_t k = 0u; k < n; k++) {
                app_tick(&app, ++now);
            }
        } else if (op == 0xF2u && i < size) {
            app_feed_byte(&app, data[i++]);
        } else if (op == 0xF3u && i < size) {
            board(data[i++]);
        } else {
            app_feed_byte(&app, op);
        }
    }
    app_tick(&app, now + 1000u);
    return 0;
}
