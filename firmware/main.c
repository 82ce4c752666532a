/**
 * @file main.c
 * @brief Binds the portable core to the ATmega328P: set-up, then a loop that never blocks for
 * long: serial bytes to the command parser, IMU bursts in the background on data-ready (or by
 * polling when the INT line is not wired), data records when due.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdbool.h>

#include <avr/avr_mcu_section.h>

#include "app.h"
#include "board.h"
#include "display.h"
#include "extint.h"
#include "mpu9250.h"
#include "nvm.h"
#include "pgm.h"
#include "term.h"
#include "timebase.h"
#include "twi.h"
#include "uart.h"
#include "wdt.h"

/* Tells simavr the MCU and clock (SIMAVR.md "Building against it"); kept out of flash by the
 * linker script's .mmcu section address. */
AVR_MCU(F_CPU, "atmega328p");

static void delay_ms_kicking(void *ctx, uint16_t ms)
{
    (void)ctx;
    while (ms > 0u) {
        wdt_kick();
        timebase_delay_ms(1u);
        ms--;
    }
}

static status_t bus_recover(void *ctx)
{
    (void)ctx;
    return twi_recover();
}

static const i2c_bus_t bus = { twi_transfer, delay_ms_kicking, bus_recover, 0 };
static mpu9250_t imu;
static app_t app;
static display_t display;

static bool between_pages(void);
static status_t display_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                                 uint8_t *rdata, uint8_t rlen);
/* The OLED's bus once the firmware runs: its transfers wait by serving the sensor and the
 * serial line (set-up and the calibration screens use the plain blocking bus). */
static const i2c_bus_t display_bus = { display_transfer, delay_ms_kicking, bus_recover, 0 };

static const char *reset_name_P(reset_cause_t cause)
{
    switch (cause) {
    case RESET_POWER:
        return PSTR("power");
    case RESET_BROWNOUT:
        return PSTR("brownout");
    case RESET_WDT:
        return PSTR("wdt");
    default:
        return PSTR("external");
    }
}

static void eeprom_read(void *ctx, uint16_t addr, void *dst, uint16_t len)
{
    (void)ctx;
    nvm_read(addr, dst, len);
}

static void eeprom_write(void *ctx, uint16_t addr, const void *src, uint16_t len)
{
    (void)ctx;
    (void)nvm_update(addr, src, len);
}

static const nvm_if_t eeprom = { eeprom_read, eeprom_write, 0 };

static void uart_sink(char c)
{
    uart_putc(c);
}

/* Background IMU reads: one burst from INT_STATUS per data-ready. */
typedef struct {
    bool polling;           /* the INT line gave no edge: read on a timer instead */
    bool due;               /* a data-ready edge waits for the bus */
    bool busy;              /* a burst is running */
    uint32_t started_ms;
    uint32_t last_poll_ms;
    uint8_t reg;
    uint8_t buf[MPU9250_BURST_LEN];
} reader_t;

static reader_t reader;

static void reader_step(uint32_t now)
{
    if (imu.imu == IMU_NONE) {
        return;
    }
    if (reader.busy) {
        if (twi_is_busy()) {
            if (now - reader.started_ms > BOARD_READ_LIMIT_MS) {
                /* bounded: aborts and resets the TWI on time-out; the sample is lost (the
                 * driver counts it in twi_error_count) */
                const status_t st = twi_wait();
                (void)st;
                reader.busy = false;
            }
            return;
        }
        reader.busy = false;
        if (twi_result() == STATUS_OK) {
            mpu9250_raw_t raw;
            mpu9250_decode(&imu, reader.buf, &raw);
            if (raw.fresh) {
                app_on_sample(&app, &raw, now);
            }
        }
        return;
    }
    if (reader.polling) {
        reader.due = (now - reader.last_poll_ms) >= BOARD_POLL_PERIOD_MS;
    } else if (extint_take()) {
        reader.due = true;   /* kept until the bus is free: a display chunk may hold it */
    }
    if (reader.due && !twi_is_busy()) {
        reader.due = false;
        reader.reg = 0x3Au;  /* INT_STATUS, first byte of the burst */
        if (twi_start(MPU9250_ADDR, &reader.reg, 1u, reader.buf, mpu9250_burst_len(&imu)) ==
            STATUS_OK) {
            reader.busy = true;
            reader.started_ms = now;
            reader.last_poll_ms = now;
        }
    }
}

/* The sensor alone: start a burst that is due, hand a finished one to the app (the per-sample
 * prediction and window sums; the window's heavier work waits for app_tick()). */
static NOINLINE void serve_sensor(void)
{
    wdt_kick();
    reader_step(timebase_ms());
}

/* Everything but the display: the sensor, serial input, the window's work, the records. */
static NOINLINE void service(void)
{
    serve_sensor();
    int16_t c;
    while ((c = uart_getc()) >= 0) {
        app_feed_byte(&app, (uint8_t)c);
    }
    app_tick(&app, timebase_ms());
}

/* Between two pages of a compass frame: the rest of the work; a calibration that has just
 * been started stops the frame (its own screen follows). */
static bool between_pages(void)
{
    service();
    return !calp_is_running(&app.calp);
}

/* One display transfer that never makes the sensor wait longer than itself: a burst that is
 * due or running goes first, and the sensor is served while the chunk is on the bus. */
static status_t display_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                                 uint8_t *rdata, uint8_t rlen)
{
    (void)ctx;
    do {
        serve_sensor();
    } while (twi_is_busy() || reader.busy);
    status_t st = twi_start(addr, wdata, wlen, rdata, rlen);
    const uint32_t t0 = timebase_ms();
    while (st == STATUS_OK && twi_is_busy()) {
        serve_sensor();
        if (timebase_ms() - t0 > BOARD_READ_LIMIT_MS) {
            return twi_wait();   /* bounded: aborts and resets the TWI on time-out */
        }
    }
    return (st == STATUS_OK) ? twi_result() : st;
}

/* Set-up and the loop are kept out of main(): whatever gcc inlines into main() stays on the
 * stack for good (its frame was 159 bytes with everything folded in), while these frames are
 * gone once they return. */
#define NOINLINE __attribute__((noinline))

static NOINLINE void setup(void)
{
    timebase_init();
    uart_init();
    extint_init();
    twi_init();
    sei();
    wdt_start();
    term_init(uart_sink);

    term_puts_P(PSTR("# marg-firmware " FW_VERSION));
    term_eol();

    status_t st = mpu9250_init(&imu, &bus, &MPU9250_CONFIG_DEFAULT);
    if (st != STATUS_OK) {
        imu.imu = IMU_NONE;
        if ((st == STATUS_TIMEOUT || st == STATUS_BUS) && twi_recover() != STATUS_OK) {
            term_puts_P(PSTR("# I2C stuck: SDA low"));
            term_eol();
        }
    }
    display_init(&display, &bus);

    app_init(&app, &imu, &eeprom);
    app_report_boot(&app, reset_name_P(wdt_reset_cause()));
    if (imu.imu == IMU_NONE) {
        term_puts_P(PSTR("# no IMU at 0x68: check SDA A4, SCL A5, power"));
        term_eol();
    } else if (!imu.has_mag) {
        term_puts_P(PSTR("# no magnetometer: no heading"));
        term_eol();
    }
    display_show_boot(&display, &imu, app.cal);

    /* Data-ready: wait a little for the first INT edges; none means the line is not wired. */
    if (imu.imu != IMU_NONE) {
        const uint32_t t0 = timebase_ms();
        while (extint_count() == 0u && (timebase_ms() - t0) < BOARD_INT_SETTLE_MS) {
            wdt_kick();
        }
        reader.polling = (extint_count() == 0u);
        if (reader.polling) {
            term_puts_P(PSTR("# no data-ready on D2: polling"));
            term_eol();
        }
    }
    term_puts_P(PSTR("# type 'help' for the commands"));
    term_eol();
}

static uint16_t shown;     /* what the OLED shows: 0 = the compass */
static uint32_t frame_ms;  /* when the next compass frame is due */

/* One pass of the loop: the work, then the display when it is due. */
static NOINLINE void loop_once(void)
{
    {
        service();
        /* During a calibration the OLED shows its screen, redrawn only when its state changes;
         * otherwise the compass, a frame every BOARD_FRAME_MS, sent in chunks between sensor
         * bursts (display_transfer). */
        const calp_t *cp = &app.calp;
        const uint16_t state = (cp->sensor == CALP_IDLE) ? 0u :
            (uint16_t)(cp->sensor | ((uint16_t)cp->progress << 4));
        const uint32_t now = timebase_ms();
        if (state != 0u) {
            if (state != shown) {
                display_show_cal(&display, cp);
            }
        } else if ((int32_t)(now - frame_ms) >= 0) {
            frame_ms = now + BOARD_FRAME_MS;
            compass_view_t view;
            app_compass_view(&app, &view);
            display.bus = &display_bus;
            display.between_pages = between_pages;
            display_show_compass(&display, &view);
            display.bus = &bus;
        }
        shown = state;
    }
}

int main(void)
{
    setup();
    frame_ms = timebase_ms() + BOARD_BOOT_SCREEN_MS;
    for (;;) {
        loop_once();
    }
}
