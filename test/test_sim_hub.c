/**
 * @file test_sim_hub.c
 * @brief Host tests of the simulated board's I2C bus hub (sim/bus_hub.c) and its faults, with
 * the MPU9250 model as the slave, on a bare simavr ATmega328P that runs no code: the test is
 * the master, raising simavr's TWI messages itself and reading the replies the hub raises
 * back, as simavr's TWI would.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_twi.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_io.h>

#include "bus_hub.h"
#include "mpu9250_model.h"
#include "mpu9250_part.h"
#include "unit.h"

#define MPU 0x68u
#define OTHER 0x3Cu
#define BYTE_CYCLES 360u        /* 9 bits at 400 kHz */
#define MS_CYCLES 16000u

enum { SMPLRT_DIV = 0x19, CONFIG = 0x1A, FIFO_EN = 0x23, USER_CTRL = 0x6A, PWR_MGMT_1 = 0x6B,
       FIFO_COUNTH = 0x72, FIFO_R_W = 0x74, WHO_AM_I = 0x75 };

#define REG_DDRC 0x27u
#define REG_PORTC 0x28u

static struct avr_t *g_avr;
static bus_hub_t *g_hub;
static mpu_model_t *g_mpu;
static mpu9250_part_t g_part;
static avr_irq_t *g_out;         /* master -> bus (TWI_IRQ_OUTPUT) */
static int g_port;
static bool g_ack;               /* the replies to the last message */
static bool g_read;
static uint8_t g_data;

/* simavr 1.6 never frees an avr_t's irqs (avr_terminate leaves them): its leaks, not ours */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libsimavr.so\n";
}

const char *__lsan_default_options(void);
const char *__lsan_default_options(void)
{
    return "print_suppressions=0";
}

static void truth(void *ctx, uint64_t t_ns, mpu_truth_t *out)
{
    (void)ctx;
    (void)t_ns;
    memset(out, 0, sizeof(*out));
    out->accel_mps2[2] = 9.80665f;
    out->temp_c = 25.0f;
}

/* what the hub raises towards the master */
static void to_master(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_twi_msg_irq_t m;
    m.u.v = value;
    if ((m.u.twi.msg & TWI_COND_ACK) && (m.u.twi.data & 1u)) {
        g_ack = true;
    }
    if (m.u.twi.msg & TWI_COND_READ) {
        g_read = true;
        g_data = m.u.twi.data;
    }
}

static void setup(void)
{
    g_avr = avr_make_mcu_by_name("atmega328p");
    avr_init(g_avr);
    g_avr->frequency = 16000000u;
    g_avr->log = LOG_NONE;
    g_hub = bus_hub_new(12345u);
    g_port = bus_hub_port_add(g_hub, "imu");
    (void)bus_hub_port_add(g_hub, "oled");   /* nothing behind it */
    bus_hub_connect(g_hub, g_avr);
    mpu_model_config_t cfg;
    mpu_model_config_ideal(&cfg);
    g_mpu = mpu_model_new(&cfg, truth, NULL);
    mpu_model_power_on(g_mpu, 0u);
    mpu9250_part_init(g_avr, &g_part, g_mpu);
    mpu9250_part_attach(&g_part, bus_hub_port_to_slave(g_hub, g_port),
                        bus_hub_port_from_slave(g_hub, g_port), false);
    g_out = avr_io_getirq(g_avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT);
    avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT),
                            to_master, NULL);
    g_avr->cycle = 20u * MS_CYCLES;   /* past the MPU's start-up time */
}

static void teardown(void)
{
    avr_terminate(g_avr);
    free(g_avr);
    bus_hub_free(g_hub);
    mpu_model_free(g_mpu);
}

static void elapse(uint64_t cycles)
{
    g_avr->cycle += cycles;
    bus_hub_poll(g_hub);
}

static void msg(uint8_t cond, uint8_t addr8, uint8_t data)
{
    g_ack = false;
    g_read = false;
    g_data = 0u;
    g_avr->cycle += BYTE_CYCLES;   /* (the hub's poll comes by in elapse() only) */
    avr_raise_irq(g_out, avr_twi_irq_msg(cond, addr8, data));
}

static bool start(uint8_t addr7, bool rd)
{
    msg(TWI_COND_START, (uint8_t)(addr7 << 1 | (rd ? 1u : 0u)), 0u);
    return g_ack;
}

static bool wr(uint8_t b)
{
    msg(TWI_COND_WRITE, 0u, b);
    return g_ack;
}

static uint8_t rd(bool ack)
{
    msg((uint8_t)(TWI_COND_READ | (ack ? TWI_COND_ACK : 0u)), 0u, 0u);
    return g_read ? g_data : 0x5Au;   /* 0x5A: nobody answered at all */
}

static void stop(void)
{
    msg(TWI_COND_STOP, 0u, 0u);
}

/* a register write; @return every byte ACKed */
static bool reg_write(uint8_t reg, uint8_t v)
{
    bool ok = start(MPU, false) && wr(reg) && wr(v);
    stop();
    return ok;
}

/* a register read of @p n bytes into @p out; @return the address bytes and the register ACKed */
static bool reg_read(uint8_t reg, uint8_t *out, int n)
{
    bool ok = start(MPU, false) && wr(reg) && start(MPU, true);
    for (int i = 0; i < n; i++) {
        out[i] = rd(i + 1 < n);
    }
    stop();
    return ok;
}

static uint16_t fifo_count(void)
{
    uint8_t b[2] = { 0u, 0u };
    CHECK(reg_read(FIFO_COUNTH, b, 2));
    return (uint16_t)(((b[0] & 0x1Fu) << 8) | b[1]);
}

/* the FIFO collecting the accelerometer, 6 bytes a sample at 10 Hz (DLPF on: 1 kHz divided
 * by 1 + 99), so that no sample comes while a test reads */
static void fifo_on(void)
{
    CHECK(reg_write(PWR_MGMT_1, 0x01u));
    CHECK(reg_write(CONFIG, 0x01u));
    CHECK(reg_write(SMPLRT_DIV, 99u));
    CHECK(reg_write(FIFO_EN, 0x08u));
    CHECK(reg_write(USER_CTRL, 0x40u));
}

static void test_hub_storm_nacks_every_byte_at_its_address_for_its_time_and_no_more(void)
{
    setup();
    CHECK(reg_write(SMPLRT_DIV, 0x04u));
    bus_hub_nack_storm(g_hub, MPU, 5u * 1000000u, 1.0);   /* 5 ms */
    int nacked = 0;
    for (int i = 0; i < 20; i++) {
        nacked += !start(MPU, false);
        stop();
    }
    CHECK_EQ_INT(nacked, 20);
    /* a write during it is not heard: the register keeps its value */
    CHECK(!reg_write(SMPLRT_DIV, 0x09u));
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x04);
    CHECK_EQ_INT(bus_hub_stats(g_hub)->storm_nacks, bus_hub_stats(g_hub)->storm_bytes);
    /* over at its time, byte by byte (before the run loop's poll has come by) */
    g_avr->cycle += 5u * MS_CYCLES;
    CHECK(start(MPU, false));
    stop();
    bus_hub_poll(g_hub);
    CHECK(bus_hub_next_event_ns(g_hub) == UINT64_MAX);
    const uint32_t seen = bus_hub_stats(g_hub)->storm_bytes;
    for (int i = 0; i < 20; i++) {
        CHECK(start(MPU, false));
        stop();
    }
    CHECK_EQ_INT(bus_hub_stats(g_hub)->storm_bytes, seen);
    /* and nothing of it changed the device: the registers are what they were */
    uint8_t v = 0u;
    CHECK(reg_read(SMPLRT_DIV, &v, 1));
    CHECK_EQ_INT(v, 0x04);
    CHECK(reg_read(WHO_AM_I, &v, 1));
    CHECK_EQ_INT(v, 0x71);
    /* a storm at another address leaves this one alone */
    bus_hub_nack_storm(g_hub, OTHER, 5u * 1000000u, 1.0);
    CHECK(reg_write(SMPLRT_DIV, 0x06u));
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x06);
    teardown();
}

static void test_hub_storm_with_p_half_nacks_about_half_of_the_bytes(void)
{
    setup();
    bus_hub_nack_storm(g_hub, MPU, 1000000000u, 0.5);
    int acked = 0;
    for (int i = 0; i < 1000; i++) {
        acked += start(MPU, false);
        stop();
    }
    CHECK(acked > 400 && acked < 600);
    CHECK_EQ_INT(bus_hub_stats(g_hub)->storm_nacks, 1000 - acked);
    /* a written byte after an ACKed address is in the storm too */
    int wr_acked = 0;
    int wr_tries = 0;
    for (int i = 0; i < 400; i++) {
        if (start(MPU, false)) {
            wr_tries++;
            wr_acked += wr(SMPLRT_DIV);
        }
        stop();
    }
    CHECK(wr_tries > 100);
    CHECK(wr_acked > wr_tries / 4 && wr_acked < 3 * wr_tries / 4);
    bus_hub_nack_storm(g_hub, MPU, 0u, 1.0);   /* ended */
    for (int i = 0; i < 50; i++) {
        CHECK(start(MPU, false));
        stop();
    }
    teardown();
}

static void test_hub_glitch_in_a_read_burst_lets_go_at_byte_k_and_pops_only_k_minus_1(void)
{
    setup();
    fifo_on();
    elapse(1000u * MS_CYCLES);
    const uint16_t n0 = fifo_count();
    CHECK(n0 >= 48u);
    /* armed for byte 4: the count's 2-byte read does not get that far */
    bus_hub_glitch(g_hub, MPU, 4u, 0);
    CHECK_EQ_INT(fifo_count(), n0);
    CHECK(bus_hub_glitch_fired_ns(g_hub) == UINT64_MAX);
    uint8_t b[12];
    memset(b, 0, sizeof b);
    CHECK(reg_read(FIFO_R_W, b, 12));
    CHECK(bus_hub_glitch_fired_ns(g_hub) != UINT64_MAX);
    /* the accelerometer's z at rest (+1 g, 16384 at +-2 g) is byte 5-6; bytes 1-3 came */
    for (int i = 3; i < 12; i++) {
        CHECK_EQ_INT(b[i], 0xFF);
    }
    CHECK_EQ_INT(fifo_count(), n0 - 3u);
    /* once only: the next burst reads all it asks for (the FIFO is out of step by 3 now) */
    CHECK(reg_read(FIFO_R_W, b, 12));
    CHECK_EQ_INT(fifo_count(), n0 - 15u);
    CHECK_EQ_INT(bus_hub_stats(g_hub)->glitches, 1);
    teardown();
}

static void test_hub_glitch_in_a_write_nacks_byte_k_unheard(void)
{
    setup();
    bus_hub_glitch(g_hub, MPU, 2u, 0);
    CHECK(start(MPU, false));
    CHECK(wr(SMPLRT_DIV));     /* byte 1: the register */
    CHECK(!wr(0x07u));         /* byte 2: lost */
    CHECK(!wr(0x08u));         /* the slave has let go of the transfer */
    stop();
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x00);
    CHECK(reg_write(SMPLRT_DIV, 0x07u));
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x07);
    teardown();
}

static void scl_pulse(void)
{
    /* TWEN = 0, PORTC5 = 0: DDRC5 1 -> 0 is one SCL clock (through the ioport's handlers) */
    avr_io_addr_t a = AVR_DATA_TO_IO(REG_DDRC);
    g_avr->io[a].w.c(g_avr, REG_DDRC, 0x20u, g_avr->io[a].w.param);
    g_avr->io[a].w.c(g_avr, REG_DDRC, 0x00u, g_avr->io[a].w.param);
}

static void test_hub_glitch_with_a_hold_keeps_sda_low_until_its_clocks(void)
{
    setup();
    fifo_on();
    elapse(1000u * MS_CYCLES);
    bus_hub_glitch(g_hub, MPU, 5u, 3);
    uint8_t b[8];
    memset(b, 0x11, sizeof b);
    (void)reg_read(FIFO_R_W, b, 8);
    CHECK(bus_hub_sda_is_held(g_hub));
    for (int i = 4; i < 8; i++) {
        CHECK_EQ_INT(b[i], 0x00);   /* the held line reads low */
    }
    CHECK(!start(MPU, false));       /* no transfer while SDA is low */
    stop();
    const uint64_t t_hold = bus_hub_glitch_fired_ns(g_hub);
    CHECK(bus_hub_sda_released_ns(g_hub, NULL) == UINT64_MAX);
    scl_pulse();
    scl_pulse();
    CHECK(bus_hub_sda_is_held(g_hub));
    elapse(MS_CYCLES);
    scl_pulse();
    CHECK(!bus_hub_sda_is_held(g_hub));
    bool by_clocks = false;
    const uint64_t t_rel = bus_hub_sda_released_ns(g_hub, &by_clocks);
    CHECK(by_clocks);
    CHECK(t_rel > t_hold && t_rel != UINT64_MAX);
    CHECK(start(MPU, false));
    stop();
    teardown();
}

static void test_hub_sda_hold_released_by_its_time_says_so(void)
{
    setup();
    (void)bus_hub_sda_hold(g_hub, 5000000u, 0);
    CHECK(bus_hub_next_event_ns(g_hub) != UINT64_MAX);
    scl_pulse();   /* a stuck hold ignores clocks */
    elapse(4u * MS_CYCLES);
    CHECK(bus_hub_sda_is_held(g_hub));
    elapse(MS_CYCLES);
    CHECK(!bus_hub_sda_is_held(g_hub));
    bool by_clocks = true;
    const uint64_t t = bus_hub_sda_released_ns(g_hub, &by_clocks);
    CHECK(!by_clocks);
    CHECK(t == mpu9250_part_time_ns(g_avr));
    teardown();
}

static void test_hub_device_plugged_back_mid_transfer_waits_for_a_start(void)
{
    setup();
    CHECK(start(MPU, false));
    CHECK(wr(SMPLRT_DIV));
    bus_hub_set_port_absent(g_hub, g_port, true);
    CHECK(bus_hub_port_is_absent(g_hub, g_port));
    CHECK(!wr(0x03u));   /* unplugged: nobody answers */
    bus_hub_set_port_absent(g_hub, g_port, false);
    CHECK(!bus_hub_port_is_absent(g_hub, g_port));
    /* the rest of the transfer that was on the wire is not its own */
    CHECK(!wr(0x05u));
    stop();
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x00);
    CHECK(reg_write(SMPLRT_DIV, 0x05u));
    CHECK_EQ_INT(mpu_model_peek(g_mpu, SMPLRT_DIV), 0x05);
    teardown();
}

int main(void)
{
    RUN(test_hub_storm_nacks_every_byte_at_its_address_for_its_time_and_no_more);
    RUN(test_hub_storm_with_p_half_nacks_about_half_of_the_bytes);
    RUN(test_hub_glitch_in_a_read_burst_lets_go_at_byte_k_and_pops_only_k_minus_1);
    RUN(test_hub_glitch_in_a_write_nacks_byte_k_unheard);
    RUN(test_hub_glitch_with_a_hold_keeps_sda_low_until_its_clocks);
    RUN(test_hub_sda_hold_released_by_its_time_says_so);
    RUN(test_hub_device_plugged_back_mid_transfer_waits_for_a_start);
    return unit_summary();
}
