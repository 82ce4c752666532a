/**
 * @file main.c
 * @brief Binds the portable core to the ATmega328P: set-up, then a loop that never blocks for
 * long: serial bytes to the command parser, the IMU's FIFO read in the background, the window
 * work and the data records when due, and the OLED compass sent in chunks between them.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdbool.h>
#include <string.h>

#include <avr/avr_mcu_section.h>

#include "app.h"
#include "board.h"
#include "display.h"
#include "extint.h"
#include "fault.h"
#include "mpu9250.h"
#include "nvm.h"
#include "pgm.h"
#include "profile.h"
#include "term.h"
#include "timebase.h"
#include "twi.h"
#include "uart.h"
#include "wdt.h"
#include "status.h"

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

/* The fault events of this file as one byte: the device in bits 4-6, the reason in bits 0-3,
 * bit 7 to end it. One call with one argument instead of three at each of their places. */
#define EV(dev, reason) ((uint8_t)(((uint8_t)(dev) << 4) | (uint8_t)(reason)))
#define EV_END 0x80u
static NOINLINE void fault_event(uint8_t ev)
{
    const fault_dev_t dev = (fault_dev_t)((ev >> 4) & 7u);
    const fault_reason_t reason = (fault_reason_t)(ev & 15u);
    if ((ev & EV_END) != 0u) {
        fault_end(&app.fault, dev, reason);
    } else {
        fault_raise(&app.fault, dev, reason);
    }
}

static bool between_pages(void);
static status_t display_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                                 uint8_t *rdata, uint8_t rlen);
/* The OLED's bus once the firmware runs: its transfers wait by serving the sensor (the boot
 * screen, drawn before, uses the plain blocking bus). */
static const i2c_bus_t display_bus = { display_transfer, delay_ms_kicking, bus_recover, 0 };

/* The names in the order of reset_cause_t, 9 bytes apart. */
static const char RESET_NAMES[] PROGMEM = "power\0\0\0\0external\0brownout\0wdt";

static const char *reset_name_P(reset_cause_t cause)
{
    const uint8_t i = ((unsigned)cause <= (unsigned)RESET_WDT) ? (uint8_t)cause
                                                               : (uint8_t)RESET_EXTERNAL;
    return &RESET_NAMES[9u * i];
}

static const nvm_if_t eeprom = { nvm_read, nvm_update, 0 };

static void uart_sink(char c)
{
    uart_putc(c);
}

/*
 * Background IMU reads from its FIFO, which keeps every sample's accel and gyro (12 bytes at
 * 1 kHz, 42 ms of them): however long the loop is busy (a record, a correction, a compass
 * page), no sample is lost and each one is predicted. Asynchronous steps, one transfer at a
 * time: the count (every 2 ms), then
 * the samples two at a time, and every 10 ms the magnetometer's copy in EXT_SENS_DATA.
 */
enum { RD_IDLE = 0, RD_COUNT, RD_DATA, RD_MAG, RD_RESET };

#define READ_SAMPLES 2u          /* FIFO samples per transfer: 24 bytes of buffer */
#define FIFO_COUNT_MS 2u         /* between two FIFO counts (two samples at 1 kHz); on the
                                    timebase, not on data-ready edges, whose count saturates */
#define MAG_PERIOD_MS 10u        /* the AK8963's 100 Hz */

/* Field order: everything within 63 bytes of the start, so that through a pointer (OPAQUE in
 * serve_sensor) every access is a 2-byte ldd/std. The times are the low 16 bits of
 * timebase_ms(): they only measure intervals of a few milliseconds (the loop comes by every
 * few ms, the watchdog bites after 0.5 s), which 16-bit differences give exactly, at half the
 * code of 32-bit ones. */
typedef struct {
    uint8_t phase;          /* RD_*: the transfer on the bus */
    uint8_t left;           /* FIFO samples counted and not read yet (at most 41) */
    uint8_t fails;          /* IMU transfers failed in a row */
    uint16_t started_ms;
    uint16_t count_ms;
    uint16_t mag_ms;
    uint16_t samples_ms;    /* when the FIFO last held samples (or, after a set-up that gave
                               none, BOARD_RESTART_MS - BOARD_STOPPED_MS ahead: the next one) */
    uint16_t probe_ms;      /* the next bus clear or IMU probe while in fault */
    uint8_t reg[2];
    uint8_t buf[READ_SAMPLES * MPU9250_FIFO_SAMPLE];
    mpu9250_raw_t cur;      /* the latest sample: FIFO data, then the field */
} reader_t;

static reader_t reader;

/* The mag comparison in reader_done() reads the AK8963's little-endian bytes as int16_t. */
#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "reader_done() needs a little-endian target"
#endif

static void bus_failed(reader_t *r, status_t st);

/* Start the reader's transfer of @p phase from register @p reg: @p rlen bytes into buf, or
 * with rlen = 0 the one write of the reader, reg[0] and the value in reg[1] (the FIFO reset).
 * One copy for the four transfers; reader_step() has set started_ms to the time of the pass.
 * The phase is set first, so that nothing but the result is kept across the call. */
static NOINLINE bool reader_begin(uint8_t phase, uint8_t reg, uint8_t rlen)
{
    reader_t *r = &reader;
    OPAQUE(r);
    r->reg[0] = reg;
    r->phase = phase;
    const status_t st = twi_start(MPU9250_ADDR, r->reg, (rlen == 0u) ? 2u : 1u, r->buf, rlen);
    if (st != STATUS_OK) {
        reader.phase = RD_IDLE;
        bus_failed(&reader, st);
        return false;
    }
    return true;
}

/* The transfer that has just ended. */
static void reader_done(reader_t *r, uint32_t now)
{
    const uint8_t phase = r->phase;
    r->phase = RD_IDLE;
    const status_t st = twi_result();
    if (st != STATUS_OK) {
        r->left = 0u;   /* count again next time */
        bus_failed(r, st);
        return;
    }
    r->fails = 0u;
    mpu9250_raw_t *cur = &r->cur;
    if (phase == RD_COUNT) {
        PROFILE_MARK(PROFILE_READ);   /* counts the FIFO counts */
        PROFILE_MARK(PROFILE_READ | PROFILE_END);
        const uint16_t n = (uint16_t)(((uint16_t)(r->buf[0] & 0x1Fu) << 8) | r->buf[1]);
        /* Two samples or more: the IMU makes samples (one may wait for the next; a full
         * FIFO after a long wait elsewhere counts too). Fewer for BOARD_STOPPED_MS: it
         * does not (recover() sets it up again). */
        if (n >= READ_SAMPLES * MPU9250_FIFO_SAMPLE) {
            r->samples_ms = (uint16_t)now;
            fault_event(EV(FAULT_IMU, FAULT_STOPPED) | EV_END);
        } else if ((int16_t)(uint16_t)((uint16_t)now - r->samples_ms) >
                   (int16_t)BOARD_STOPPED_MS) {
            fault_event(EV(FAULT_IMU, FAULT_STOPPED));
        }
        /* n / 12 and n % 12 come from one division; with n % 12 = 0, n > 500 is n / 12 > 41 */
        const uint16_t samples = n / MPU9250_FIFO_SAMPLE;
        if (n % MPU9250_FIFO_SAMPLE != 0u ||
            samples > (MPU9250_FIFO_SIZE - MPU9250_FIFO_SAMPLE) / MPU9250_FIFO_SAMPLE) {
            /* full (samples were dropped) or out of step: empty it and start clean */
            r->reg[1] = mpu9250_fifo_reset_ctrl(&imu);
            PROFILE_MARK(PROFILE_FIFO_RESET);
            PROFILE_MARK(PROFILE_FIFO_RESET | PROFILE_END);
            /* counted by the profile marker */
            (void)reader_begin(RD_RESET, MPU9250_REG_USER_CTRL, 0u);
            return;
        }
        r->left = (uint8_t)samples;
    } else if (phase == RD_DATA) {
        PROFILE_MARK(PROFILE_FIFO_READ);
        for (const uint8_t *p = r->buf; p < r->buf + sizeof r->buf;
             p += MPU9250_FIFO_SAMPLE) {
            mpu9250_decode_fifo(p, cur);
            app_on_sample(&app, cur, now);
            cur->mag_new = false;   /* a field sample goes with one gyro sample only */
        }
        PROFILE_MARK(PROFILE_FIFO_READ | PROFILE_END);
    } else if (phase == RD_MAG && imu.has_mag) {   /* (only started with a magnetometer) */
        /* The MPU's master re-reads ST1..ST2 every sample, which clears DRDY within 1 ms of
         * a measurement: a new measurement is one whose values differ from the last. HXL..HZH
         * (buf[1..6]) are little-endian, the byte order of the AVR's int16_t, so the last
         * values are compared with the new bytes before these are decoded over them. */
        const bool changed = memcmp(cur->mag, &r->buf[1], sizeof cur->mag) != 0;
        mpu9250_decode_mag(&imu, r->buf, cur);
        if (changed) {
            cur->mag_new = true;
        }
    }
}

/*
 * Faults on the bus. A transfer that failed with a bus error (lost arbitration: SDA held low)
 * or ran out of time gets a bus clear at once; SDA still low after it is the bus's fault, and
 * until SDA comes back nothing else is tried. NACKs (and bus errors) of the IMU in a row are
 * the IMU's fault. Either way the samples stop: the app starts its estimates over when they
 * come back, rather than carry on from an attitude that missed the time between.
 */
static void bus_failed(reader_t *r, status_t st)
{
    if (st != STATUS_NACK && twi_recover() != STATUS_OK) {
        fault_event(EV(FAULT_I2C, FAULT_SDA_LOW));
        app_sensors_restarted(&app);
        return;
    }
    if (r != 0 && ++r->fails >= BOARD_IMU_FAILS && imu.imu != IMU_NONE) {
        fault_event(EV(FAULT_IMU, FAULT_NO_ANSWER));
        app_sensors_restarted(&app);
    }
}

/* The IMU's whole set-up again (a replugged chip is in its power-on state; one that only
 * missed some transfers is reset to a known one). The estimates start over either way (the
 * magnetometer may have come or gone); the calibration lives in the app, so it applies again
 * with the first sample. */
static void restart_imu(reader_t *r)
{
    if (mpu9250_init(&imu, &bus, &MPU9250_CONFIG_DEFAULT) == STATUS_OK) {
        fault_event(EV(FAULT_IMU, FAULT_NO_ANSWER) | EV_END);
    }
    app_sensors_restarted(&app);
    r->left = 0u;
    r->fails = 0u;
    r->samples_ms = (uint16_t)timebase_ms();
}

/* Whether the reader waits for recover(): no IMU found yet, SDA low, an IMU that does not
 * answer. (One that makes no samples is still read: its counts tell when they come back.) */
static bool in_fault(void)
{
    if (imu.imu == IMU_NONE || fault_on(&app.fault, FAULT_I2C)) {
        return true;
    }
    return app.fault.reason[FAULT_IMU] == FAULT_NO_ANSWER;
}

/* In fault (or with no IMU found yet), from the loop: every BOARD_PROBE_MS a bus clear while
 * SDA is low, else one read of WHO_AM_I, and the set-up once the IMU answers; an IMU that
 * answers but makes no samples (a reset of its own, a stuck chip) is set up again every
 * BOARD_RESTART_MS. The set-up blocks for about 20 ms (its resets' waits). */
static NOINLINE void recover(void)
{
    reader_t *r = &reader;
    const bool stopped = app.fault.reason[FAULT_IMU] == FAULT_STOPPED;
    if ((!in_fault() && !stopped) || twi_is_busy()) {
        return;
    }
    const uint16_t now = (uint16_t)timebase_ms();
    if ((int16_t)(uint16_t)(now - r->probe_ms) < 0) {
        return;
    }
    r->probe_ms = (uint16_t)(now + (stopped ? BOARD_RESTART_MS : BOARD_PROBE_MS));
    if (stopped) {
        restart_imu(r);
        return;
    }
    if (fault_on(&app.fault, FAULT_I2C)) {
        if (twi_recover() != STATUS_OK) {
            return;
        }
        fault_event(EV(FAULT_I2C, FAULT_SDA_LOW) | EV_END);
        if (imu.imu != IMU_NONE && !fault_on(&app.fault, FAULT_IMU)) {
            r->samples_ms = now;   /* a full FIFO is emptied by the count's check */
            return;
        }
    }
    if (mpu9250_probe(&bus) == STATUS_OK) {
        restart_imu(r);
    }
}

static void reader_step(reader_t *r, uint32_t now_ms)
{
    const uint16_t now = (uint16_t)now_ms;
    if (twi_is_busy()) {
        /* the reader's transfer, bounded (twi_wait() aborts and resets the TWI on time-out),
         * or the display's */
        if (r->phase != RD_IDLE && (uint16_t)(now - r->started_ms) > BOARD_READ_LIMIT_MS) {
            const status_t st = twi_wait();
            r->phase = RD_IDLE;
            r->left = 0u;
            bus_failed(r, st);
        }
        return;
    }
    r->started_ms = now;   /* for the transfer started below or by reader_done(), if one is */
    if (r->phase != RD_IDLE) {
        reader_done(r, now_ms);
    } else if (in_fault()) {
        /* recover() (from the loop, not from inside a display transfer) */
    } else if (r->left != 0u && !app_sample_room(&app, READ_SAMPLES)) {
        /* windows wait for app_tick(): the next samples wait in the FIFO */
    } else if (r->left != 0u) {
        if (r->left >= READ_SAMPLES &&
            reader_begin(RD_DATA, MPU9250_REG_FIFO_DATA, sizeof r->buf)) {
            r->left = (uint8_t)(r->left - READ_SAMPLES);
        } else if (r->left < READ_SAMPLES) {
            /* one sample left: read it with the next count (a transfer of a fixed size keeps
             * the buffer walk simple) */
            r->left = 0u;
        }
    } else if (imu.has_mag && (uint16_t)(now - r->mag_ms) >= MAG_PERIOD_MS) {
        if (reader_begin(RD_MAG, MPU9250_REG_MAG_DATA, MPU9250_MAG_DATA_LEN)) {
            r->mag_ms = now;
        }
    } else if ((uint16_t)(now - r->count_ms) >= FIFO_COUNT_MS) {
        if (reader_begin(RD_COUNT, MPU9250_REG_FIFO_COUNT, 2u)) {
            r->count_ms = now;
        }
    }
}

/* The sensor alone: start a burst that is due, hand a finished one to the app (the per-sample
 * prediction and window sums; the window's heavier work waits for app_tick()). */
static NOINLINE void serve_sensor(void)
{
    wdt_kick();
    reader_t *r = &reader;
    OPAQUE(r);
    reader_step(r, timebase_ms());
}

/* One line of text in flash (the boot messages, the overrun error). */
static NOINLINE void say_P(const char *s)
{
    term_puts_P(s);
    term_eol();
}

/* Everything but the display: the sensor, serial input, the window's work, the records. */
#define UART_LOST_MARK 0x15u   /* NAK */
static NOINLINE void service(void)
{
    serve_sensor();
    recover();
    int16_t c;
    while ((c = uart_getc()) >= 0) {
        app_feed_byte(&app, (uint8_t)c);
    }
    if (uart_rx_overflow_take()) {
        /* bytes were lost where the ring's bytes end: said at once, and a control byte in
         * their place, so that the line they belonged to is refused (it can never match a
         * command, and is ended after a silence) and a MotionCal packet fails its CRC */
        say_P(PSTR("! overrun input lost while busy: send it again"));
        app_feed_byte(&app, UART_LOST_MARK);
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

/* The sensor's transfers that are due or running, until the bus is free. */
static void serve_sensor_until_idle(void)
{
    do {
        serve_sensor();
    } while (twi_is_busy() || reader.phase != RD_IDLE);
}

/* One display transfer that never makes the sensor wait longer than itself: a burst that is
 * due or running goes before the chunk and after it. During the chunk nothing else may start
 * a transfer, so that the result taken is the chunk's own. */
static status_t display_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                                 uint8_t *rdata, uint8_t rlen)
{
    SAVE_RUN("r15");
    (void)ctx;
    serve_sensor_until_idle();
    status_t st = STATUS_BUS;   /* nothing goes out while SDA is held low */
    if (!fault_on(&app.fault, FAULT_I2C)) {
        st = twi_start(addr, wdata, wlen, rdata, rlen);
        if (st == STATUS_OK) {
            st = twi_wait();   /* bounded: aborts and resets the TWI on time-out */
            serve_sensor_until_idle();
        }
        if (st == STATUS_NACK) {
            /* (not while display_probe() looks for one that is missing) */
            if (display.present) {
                fault_event(EV(FAULT_OLED, FAULT_NO_ANSWER));
            }
        } else if (st != STATUS_OK) {
            bus_failed(0, st);
        }
    }
    return st;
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

    say_P(PSTR("# marg-firmware " FW_VERSION));

    /* the IMU driver's set-up is inlined here: its fields through a pointer are 2-byte std */
    mpu9250_t *dev = &imu;
    OPAQUE(dev);
    status_t st = mpu9250_init(dev, &bus, &MPU9250_CONFIG_DEFAULT);
    if (st != STATUS_OK) {
        /* (dev->imu is IMU_NONE after any failure: mpu9250_init() sets the part last) */
        if ((st == STATUS_TIMEOUT || st == STATUS_BUS) && twi_recover() != STATUS_OK) {
            say_P(PSTR("# I2C stuck: SDA low"));
        }
    }
    display_init(&display, &bus);

    app_init(&app, dev, &eeprom);
    app_report_boot(&app, reset_name_P(wdt_reset_cause()));
    if (dev->imu == IMU_NONE) {
        say_P(PSTR("# no IMU at 0x68: check SDA A4, SCL A5, power"));
        /* looked for again every BOARD_PROBE_MS: one plugged in later is set up */
        fault_event(EV(FAULT_IMU, FAULT_NO_ANSWER));
    } else if (!dev->has_mag) {
        say_P(PSTR("# no magnetometer: no heading"));
    }
}

/* The boot screen and the INT check, after setup() has returned: its frame (the drivers'
 * and the calibration record's set-up, inlined) would otherwise lie under the page buffer. */
static NOINLINE void setup_screen(void)
{
    display_show_boot(&display, &imu, app.cal);
    /* from now on the OLED's transfers serve the sensor while they wait (the calibration
     * screens too), and a compass frame serves everything between its pages */
    display.bus = &display_bus;
    display.between_pages = between_pages;

    /* Data-ready: wait a little for the first INT edges; none means the line is not wired. */
    if (imu.imu != IMU_NONE) {
        const uint16_t t0 = (uint16_t)timebase_ms();
        while (extint_count() == 0u &&
               (uint16_t)((uint16_t)timebase_ms() - t0) < BOARD_INT_SETTLE_MS) {
            wdt_kick();
        }
        /* the FIFO is read on the timebase either way: the line is only reported */
        if (extint_count() == 0u) {
            say_P(PSTR("# no data-ready on D2: polling"));
        }
    }
    say_P(PSTR("# type 'help' for the commands"));
    reader.samples_ms = (uint16_t)timebase_ms();
}

/* The OLED's state between passes, reached through an OPAQUE pointer in loop_once() (2-byte
 * ldd/std instead of 4-byte lds/sts). */
typedef struct {
    uint16_t shown;     /* what the OLED shows: 0 = the compass */
    /* When the next compass frame is due, low 16 bits of timebase_ms(): the loop comes by
     * every few ms, and while a calibration screen is up a time that has passed is moved up to
     * the present (still due, as before), so the distance to it stays far below the 32.7 s
     * that a 16-bit signed difference can tell. */
    uint16_t frame_ms;
    uint16_t probe_ms;  /* the next set-up of a missing display */
} screen_t;

static screen_t screen;

/* One pass of the loop: the work, then the display when it is due. */
/*
 * Nothing left to do until an interrupt (the timer's millisecond, a bus byte, a received
 * byte): the CPU sleeps in idle mode, where the timer, the TWI and the USART run on. All work
 * of the loop is started by one of those: FIFO counts, field reads, records and frames by the
 * time, data by the end of a transfer. Only two things may be left over from the pass that
 * has just ended: a transfer that has ended (the reader hands it over on its next pass) and
 * counted samples it has not started to read. The test and the sleep are one step with
 * interrupts off: SEI lets SLEEP run before any interrupt, so one that is already pending
 * wakes it at once and none is missed. The profile's sleep stage includes the interrupt that
 * ends it (about a hundred cycles).
 */
static void idle(void)
{
    const reader_t *r = &reader;
    cli();
    if (uart_rx_pending()) {
        /* a received byte */
    } else if ((r->phase != RD_IDLE) ? !twi_is_busy() : (r->left != 0u)) {
        /* a transfer that has ended, or samples counted and not read yet */
    } else {
        PROFILE_MARK(PROFILE_SLEEP);
        sleep_enable();   /* SMCR's mode bits are 0 after reset: idle */
        sei();
        sleep_cpu();
        sleep_disable();
        PROFILE_MARK(PROFILE_SLEEP | PROFILE_END);
    }
    sei();
}

/* A display that stopped answering, or none at boot: set it up when it answers, and draw the
 * present screen again. Out of line: loop_once()'s frame lies under every page and sample. */
static NOINLINE void probe_display(screen_t *sc)
{
    if (!fault_on(&app.fault, FAULT_I2C) && display_probe(&display)) {
        fault_event(EV(FAULT_OLED, FAULT_NO_ANSWER) | EV_END);
        sc->shown = 0xFFFFu;
    }
}

static NOINLINE void loop_once(void)
{
    SAVE_RUN("r12", "r13");
    {
        screen_t *sc = &screen;
        OPAQUE(sc);
        service();
        /* During a calibration the OLED shows its screen, redrawn only when its state changes;
         * otherwise the compass, a frame every BOARD_FRAME_MS, sent in chunks between sensor
         * bursts (display_transfer). */
        const calp_t *cp = &app.calp;
        /* between the procedures of a chain the compass does not come back (its frame must
         * not run while a procedure may start) */
        const uint16_t state = !calp_is_running(cp) ? 0u :
            (uint16_t)(cp->sensor | ((uint16_t)cp->progress << 4) | 0x100u);
        const uint16_t now = (uint16_t)timebase_ms();
        if (!display.present && (int16_t)(uint16_t)(now - sc->probe_ms) >= 0) {
            sc->probe_ms = (uint16_t)(now + BOARD_OLED_PROBE_MS);
            probe_display(sc);
        }
        const bool due = (int16_t)(uint16_t)(now - sc->frame_ms) >= 0;
        if (state != 0u) {
            if (due) {
                sc->frame_ms = now;   /* still due when the calibration screen is gone */
            }
            if (state != sc->shown) {
                display_show_cal(&display, cp);
            }
        } else if (due) {
            sc->frame_ms = (uint16_t)(now + BOARD_FRAME_MS);
            compass_view_t view;
            app_compass_view(&app, &view);
            PROFILE_MARK(PROFILE_FRAME);
            display_show_compass(&display, &view);
            PROFILE_MARK(PROFILE_FRAME | PROFILE_END);
        }
        sc->shown = state;
    }
    idle();
}

int main(void)
{
    setup();
    setup_screen();
    screen.frame_ms = (uint16_t)((uint16_t)timebase_ms() + BOARD_BOOT_SCREEN_MS);
    for (;;) {
        loop_once();
    }
}
