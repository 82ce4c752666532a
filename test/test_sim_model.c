/**
 * @file test_sim_model.c
 * @brief Host unit tests of the MPU-9250 / AK8963 device model core (sim/mpu9250_model.c),
 * driven only through its I2C slave calls and simulated time, as a firmware would drive it.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "mpu9250_model.h"
#include "unit.h"

#define MPU 0x68u
#define AK 0x0Cu
#define BYTE_NS 25000u          /* one byte on a 400 kHz bus, rounded up */
#define MS 1000000ull
#define US 1000ull
#define G 9.80665f
#define AK_UT_PER_LSB16 (4912.0 / 32760.0)
#define AK_UT_PER_LSB14 (4912.0 / 8190.0)
#define TOL_LSB 1.0             /* noise-free encoding: rounding only */

/* register addresses used by the tests (RM-MPU-9250A-00 section 3, AK8963 section 8) */
enum {
    SMPLRT_DIV = 0x19, CONFIG = 0x1A, GYRO_CONFIG = 0x1B, ACCEL_CONFIG = 0x1C,
    ACCEL_CONFIG2 = 0x1D, FIFO_EN = 0x23, SLV0_ADDR = 0x25, SLV0_REG = 0x26, SLV0_CTRL = 0x27,
    SLV1_ADDR = 0x28, SLV4_ADDR = 0x31, SLV4_REG = 0x32, SLV4_DO = 0x33, SLV4_CTRL = 0x34,
    SLV4_DI = 0x35, MST_STATUS = 0x36, INT_PIN_CFG = 0x37, INT_ENABLE = 0x38,
    INT_STATUS = 0x3A, ACCEL_XOUT_H = 0x3B, TEMP_OUT_H = 0x41, GYRO_XOUT_H = 0x43,
    EXT_SENS_00 = 0x49, SLV0_DO = 0x63, MST_DELAY_CTRL = 0x67, USER_CTRL = 0x6A,
    PWR_MGMT_1 = 0x6B, PWR_MGMT_2 = 0x6C, FIFO_COUNTH = 0x72, FIFO_R_W = 0x74,
    WHO_AM_I = 0x75, XA_OFFSET_H = 0x77,
    AK_WIA = 0x00, AK_ST1 = 0x02, AK_HXL = 0x03, AK_ST2 = 0x09, AK_CNTL1 = 0x0A,
    AK_CNTL2 = 0x0B, AK_ASTC = 0x0C, AK_ASAX = 0x10
};

static uint64_t g_t;
static mpu_truth_t g_truth;

static void truth_fn(void *ctx, uint64_t t_ns, mpu_truth_t *out)
{
    (void)ctx;
    (void)t_ns;
    *out = g_truth;
}

static void set_truth(float ax_g, float ay_g, float az_g, float gx, float gy, float gz)
{
    g_truth.accel_mps2[0] = ax_g * G;
    g_truth.accel_mps2[1] = ay_g * G;
    g_truth.accel_mps2[2] = az_g * G;
    g_truth.gyro_dps[0] = gx;
    g_truth.gyro_dps[1] = gy;
    g_truth.gyro_dps[2] = gz;
}

static void set_mag(float x, float y, float z)
{
    g_truth.mag_ut[0] = x;
    g_truth.mag_ut[1] = y;
    g_truth.mag_ut[2] = z;
}

static void wait_ns(mpu_model_t *m, uint64_t dt)
{
    g_t += dt;
    mpu_model_advance(m, g_t);
}

/* ------------------------------------------------------------------ bus helpers */

static bool bus_start(mpu_model_t *m, uint8_t addr, bool rd)
{
    g_t += BYTE_NS;
    return mpu_model_i2c_start(m, addr, rd, g_t);
}

static bool bus_write(mpu_model_t *m, uint8_t b)
{
    g_t += BYTE_NS;
    return mpu_model_i2c_write(m, b, g_t);
}

static uint8_t bus_read(mpu_model_t *m)
{
    g_t += BYTE_NS;
    return mpu_model_i2c_read(m, g_t);
}

static void bus_stop(mpu_model_t *m)
{
    g_t += 5u * US;
    mpu_model_i2c_stop(m, g_t);
}

static bool wr(mpu_model_t *m, uint8_t addr, uint8_t reg, uint8_t v)
{
    bool ok = bus_start(m, addr, false) && bus_write(m, reg) && bus_write(m, v);
    bus_stop(m);
    return ok;
}

static bool rd(mpu_model_t *m, uint8_t addr, uint8_t reg, uint8_t *buf, uint32_t n)
{
    uint32_t i;
    bool ok = bus_start(m, addr, false) && bus_write(m, reg) && bus_start(m, addr, true);
    if (ok) {
        for (i = 0; i < n; i++) {
            buf[i] = bus_read(m);
        }
    }
    bus_stop(m);
    return ok;
}

static uint8_t rd1(mpu_model_t *m, uint8_t addr, uint8_t reg)
{
    uint8_t v = 0xEEu;
    if (!rd(m, addr, reg, &v, 1u)) {
        return 0xEEu;
    }
    return v;
}

static int16_t be16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

static int16_t le16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((uint16_t)p[1] << 8) | p[0]);
}

static int16_t peek16(const mpu_model_t *m, uint8_t reg)
{
    return (int16_t)(uint16_t)(((uint16_t)mpu_model_peek(m, reg) << 8)
                               | mpu_model_peek(m, (uint8_t)(reg + 1u)));
}

/** Fresh model with @p cfg (ideal if NULL), past its 11 ms start-up. */
static mpu_model_t *make(const mpu_model_config_t *cfg)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    if (cfg == NULL) {
        mpu_model_config_ideal(&c);
        cfg = &c;
    }
    g_t = 0;
    m = mpu_model_new(cfg, truth_fn, NULL);
    wait_ns(m, 20u * MS);
    return m;
}

/** DLPF 41 Hz, 1 kHz / (1 + div). */
static void set_rate(mpu_model_t *m, uint8_t div)
{
    CHECK(wr(m, MPU, CONFIG, 0x03u));
    CHECK(wr(m, MPU, SMPLRT_DIV, div));
}

static void bypass_on(mpu_model_t *m)
{
    CHECK(wr(m, MPU, USER_CTRL, 0x00u));
    CHECK(wr(m, MPU, INT_PIN_CFG, 0x02u));
}

/** AK8963 mode change through power-down with the 100 us wait of AK8963 section 6.3. */
static void ak_mode(mpu_model_t *m, uint8_t cntl1)
{
    CHECK(wr(m, AK, AK_CNTL1, 0x00u));
    wait_ns(m, 200u * US);
    CHECK(wr(m, AK, AK_CNTL1, cntl1));
}

/** Count rising edges of INT (pulse mode) over @p dur_ns by stepping from event to event. */
static uint32_t count_int_edges(mpu_model_t *m, uint64_t dur_ns)
{
    uint64_t end = g_t + dur_ns;
    bool prev = mpu_model_int_level(m);
    uint32_t n = 0;
    for (;;) {
        uint64_t t = mpu_model_next_event_ns(m);
        bool lvl;
        if (t > end) {
            break;
        }
        g_t = t;
        mpu_model_advance(m, t);
        lvl = mpu_model_int_level(m);
        if (lvl && !prev) {
            n++;
        }
        prev = lvl;
    }
    g_t = end;
    mpu_model_advance(m, end);
    return n;
}

/* ================================================================== tests */

static void test_reset_values_and_who_am_i_variants(void)
{
    static const uint8_t ids[3] = { 0x71u, 0x73u, 0x70u };
    mpu_model_config_t c;
    uint32_t i;
    for (i = 0; i < 3u; i++) {
        mpu_model_t *m;
        uint8_t off[2];
        mpu_model_config_ideal(&c);
        c.who_am_i = ids[i];
        c.has_mag = ids[i] != 0x70u;
        m = make(&c);
        CHECK_EQ_INT(rd1(m, MPU, WHO_AM_I), ids[i]);
        CHECK_EQ_INT(rd1(m, MPU, PWR_MGMT_1), 0x01);
        CHECK_EQ_INT(rd1(m, MPU, CONFIG), 0x00);
        CHECK_EQ_INT(rd1(m, MPU, USER_CTRL), 0x00);
        CHECK(rd(m, MPU, XA_OFFSET_H, off, 2u));
        CHECK(off[0] != 0u || off[1] != 0u);   /* factory trim, not zero */
        CHECK(wr(m, MPU, WHO_AM_I, 0x00u));     /* read-only: ignored */
        CHECK_EQ_INT(rd1(m, MPU, WHO_AM_I), ids[i]);
        mpu_model_free(m);
    }
}

static void test_startup_nacks_address_for_first_11ms(void)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    mpu_model_config_ideal(&c);
    g_t = 0;
    m = mpu_model_new(&c, truth_fn, NULL);
    g_t = 5u * MS;
    CHECK(!bus_start(m, MPU, false));
    bus_stop(m);
    g_t = 12u * MS;
    CHECK(bus_start(m, MPU, false));
    bus_stop(m);
    CHECK(!bus_start(m, 0x69u, false));         /* AD0 = 0: only 0x68 */
    bus_stop(m);
    mpu_model_power_on(m, 100u * MS);           /* power cycle: NACKs again */
    g_t = 105u * MS;
    CHECK(!bus_start(m, MPU, false));
    bus_stop(m);
    mpu_model_free(m);
}

static void test_burst_encodes_truth_at_each_fs_range(void)
{
    static const double k_accel_lsb[4] = { 16384.0, 8192.0, 4096.0, 2048.0 };
    static const double k_gyro_lsb[4] = { 131.0, 65.5, 32.8, 16.4 };
    mpu_model_t *m;
    uint8_t b[14];
    uint8_t fs;
    set_truth(1.0f, -0.5f, 0.25f, 100.0f, -50.0f, 25.0f);
    g_truth.temp_c = 31.0f;
    m = make(NULL);
    set_rate(m, 0);
    for (fs = 0; fs < 4u; fs++) {
        CHECK(wr(m, MPU, ACCEL_CONFIG, (uint8_t)(fs << 3)));
        CHECK(wr(m, MPU, GYRO_CONFIG, (uint8_t)(fs << 3)));
        wait_ns(m, 3u * MS);
        CHECK(rd(m, MPU, ACCEL_XOUT_H, b, 14u));
        CHECK_NEAR(be16(&b[0]), 1.0 * k_accel_lsb[fs], TOL_LSB);
        CHECK_NEAR(be16(&b[2]), -0.5 * k_accel_lsb[fs], TOL_LSB);
        CHECK_NEAR(be16(&b[4]), 0.25 * k_accel_lsb[fs], TOL_LSB);
        CHECK_NEAR(be16(&b[6]), (31.0 - 21.0) * 333.87, TOL_LSB);
        CHECK_NEAR(be16(&b[8]), 100.0 * k_gyro_lsb[fs], TOL_LSB);
        CHECK_NEAR(be16(&b[10]), -50.0 * k_gyro_lsb[fs], TOL_LSB);
        CHECK_NEAR(be16(&b[12]), 25.0 * k_gyro_lsb[fs], TOL_LSB);
    }
    mpu_model_free(m);
}

static void test_encoding_saturates_at_int16_limits(void)
{
    mpu_model_t *m;
    uint8_t b[14];
    set_truth(3.0f, -3.0f, 1.0f, 300.0f, -300.0f, 0.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 3u * MS);
    CHECK(rd(m, MPU, ACCEL_XOUT_H, b, 14u));
    CHECK_EQ_INT(be16(&b[0]), 32767);
    CHECK_EQ_INT(be16(&b[2]), -32768);
    CHECK_NEAR(be16(&b[4]), 16384, TOL_LSB);
    CHECK_EQ_INT(be16(&b[8]), 32767);
    CHECK_EQ_INT(be16(&b[10]), -32768);
    CHECK(wr(m, MPU, ACCEL_CONFIG, 0x08u));     /* +-4 g: 3 g fits */
    CHECK(wr(m, MPU, GYRO_CONFIG, 0x08u));      /* +-500 dps */
    wait_ns(m, 3u * MS);
    CHECK(rd(m, MPU, ACCEL_XOUT_H, b, 14u));
    CHECK_NEAR(be16(&b[0]), 3.0 * 8192.0, TOL_LSB);
    CHECK_NEAR(be16(&b[8]), 300.0 * 65.5, TOL_LSB);
    mpu_model_free(m);
}

static void test_burst_is_coherent_across_a_sample_tick(void)
{
    mpu_model_t *m;
    uint8_t first[14];
    uint8_t b[14];
    uint32_t i;
    set_truth(0.1f, 0.2f, 0.9f, 1.0f, 2.0f, 3.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 5u * MS);
    for (i = 0; i < 14u; i++) {
        first[i] = mpu_model_peek(m, (uint8_t)(ACCEL_XOUT_H + i));
    }
    CHECK(bus_start(m, MPU, false) && bus_write(m, ACCEL_XOUT_H) && bus_start(m, MPU, true));
    b[0] = bus_read(m);
    b[1] = bus_read(m);
    set_truth(-0.7f, 0.5f, -0.3f, -80.0f, 40.0f, -20.0f);
    wait_ns(m, 5u * MS);                        /* several ticks while the burst is open */
    for (i = 2; i < 14u; i++) {
        b[i] = bus_read(m);
    }
    bus_stop(m);
    CHECK(memcmp(b, first, 14u) == 0);
    CHECK(peek16(m, ACCEL_XOUT_H) < 0);         /* latched at the STOP */
    mpu_model_free(m);
}

static void test_h_reset_restores_defaults_but_not_ak8963(void)
{
    mpu_model_t *m = make(NULL);
    set_rate(m, 9);
    bypass_on(m);
    ak_mode(m, 0x16u);
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1), 0x16);
    CHECK(wr(m, MPU, PWR_MGMT_1, 0x80u));
    CHECK(!bus_start(m, MPU, false));           /* busy right after the reset */
    bus_stop(m);
    wait_ns(m, 1u * MS);                        /* answers again within 1 ms */
    CHECK_EQ_INT(rd1(m, MPU, PWR_MGMT_1), 0x01);
    CHECK_EQ_INT(rd1(m, MPU, SMPLRT_DIV), 0x00);
    CHECK_EQ_INT(rd1(m, MPU, CONFIG), 0x00);
    CHECK_EQ_INT(rd1(m, MPU, INT_PIN_CFG), 0x00);
    CHECK_EQ_INT(mpu_model_ak_peek(m, AK_CNTL1), 0x16);  /* HW P1 */
    CHECK(!bus_start(m, AK, false));            /* bypass was reset too */
    bus_stop(m);
    mpu_model_free(m);
}

static void test_sleep_holds_data_and_keeps_registers_accessible(void)
{
    mpu_model_t *m;
    int16_t ax;
    set_truth(0.5f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 5u * MS);
    ax = peek16(m, ACCEL_XOUT_H);
    CHECK_NEAR(ax, 8192, TOL_LSB);
    CHECK(wr(m, MPU, PWR_MGMT_1, 0x41u));
    (void)rd1(m, MPU, INT_STATUS);
    set_truth(-0.5f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
    wait_ns(m, 50u * MS);
    CHECK_EQ_INT(peek16(m, ACCEL_XOUT_H), ax);
    CHECK_EQ_INT(rd1(m, MPU, INT_STATUS) & 0x01, 0);
    CHECK_EQ_INT(rd1(m, MPU, WHO_AM_I), 0x71);
    CHECK(wr(m, MPU, SMPLRT_DIV, 4u));
    CHECK_EQ_INT(rd1(m, MPU, SMPLRT_DIV), 4);
    CHECK(wr(m, MPU, PWR_MGMT_1, 0x01u));
    wait_ns(m, 200u * MS);
    CHECK(peek16(m, ACCEL_XOUT_H) < 0);
    CHECK_EQ_INT(rd1(m, MPU, INT_STATUS) & 0x01, 1);
    mpu_model_free(m);
}

static void test_odr_follows_smplrt_div_and_dlpf(void)
{
    static const struct {
        uint8_t config;
        uint8_t div;
        uint32_t hz;
    } k_case[] = {
        { 0x03u, 0u, 1000u }, { 0x03u, 9u, 100u }, { 0x01u, 4u, 200u }, { 0x06u, 1u, 500u },
        { 0x00u, 9u, 8000u }, { 0x07u, 9u, 8000u },
    };
    uint32_t i;
    for (i = 0; i < sizeof k_case / sizeof k_case[0]; i++) {
        mpu_model_t *m = make(NULL);
        uint32_t n;
        CHECK(wr(m, MPU, CONFIG, k_case[i].config));
        CHECK(wr(m, MPU, SMPLRT_DIV, k_case[i].div));
        CHECK(wr(m, MPU, INT_ENABLE, 0x01u));
        wait_ns(m, 20u * MS);
        n = count_int_edges(m, 1000u * MS);
        CHECK_NEAR(n, k_case[i].hz, 1.0);
        mpu_model_free(m);
    }
    {
        /* FCHOICE_B = x1: 32 kHz; INT pulses would merge, count sample events instead */
        mpu_model_t *m = make(NULL);
        uint32_t n = 0;
        uint64_t end;
        CHECK(wr(m, MPU, GYRO_CONFIG, 0x01u));
        wait_ns(m, 1u * MS);
        end = g_t + 10u * MS;
        while (mpu_model_next_event_ns(m) <= end) {
            g_t = mpu_model_next_event_ns(m);
            mpu_model_advance(m, g_t);
            n++;
        }
        CHECK_NEAR(n, 320, 1.0);
        mpu_model_free(m);
    }
}

static void test_int_pulse_is_50us_and_active_low_inverts(void)
{
    mpu_model_t *m = make(NULL);
    uint64_t t;
    set_rate(m, 9);
    CHECK(wr(m, MPU, INT_ENABLE, 0x01u));
    wait_ns(m, 15u * MS);
    t = mpu_model_next_event_ns(m);
    g_t = t + 10u * US;
    mpu_model_advance(m, g_t);
    CHECK(mpu_model_int_level(m));
    CHECK_EQ_INT(mpu_model_next_event_ns(m), t + 50u * US);
    g_t = t + 60u * US;
    mpu_model_advance(m, g_t);
    CHECK(!mpu_model_int_level(m));             /* pulse over although nothing was read */

    CHECK(wr(m, MPU, INT_PIN_CFG, 0x80u));      /* ACTL: idle high, pulse low */
    CHECK(mpu_model_int_level(m));
    t = mpu_model_next_event_ns(m);
    g_t = t + 10u * US;
    mpu_model_advance(m, g_t);
    CHECK(!mpu_model_int_level(m));
    wait_ns(m, 100u * US);
    CHECK(mpu_model_int_level(m));
    mpu_model_free(m);
}

static void test_int_latch_held_until_int_status_read(void)
{
    mpu_model_t *m = make(NULL);
    set_rate(m, 9);
    CHECK(wr(m, MPU, INT_PIN_CFG, 0x20u));
    CHECK(wr(m, MPU, INT_ENABLE, 0x01u));
    wait_ns(m, 15u * MS);
    CHECK(mpu_model_int_level(m));
    (void)rd1(m, MPU, WHO_AM_I);                /* another register: no clear */
    CHECK(mpu_model_int_level(m));
    CHECK_EQ_INT(rd1(m, MPU, INT_STATUS), 0x01);
    CHECK(!mpu_model_int_level(m));
    CHECK_EQ_INT(rd1(m, MPU, INT_STATUS), 0x00);
    wait_ns(m, 10u * MS);
    CHECK(mpu_model_int_level(m));
    CHECK(wr(m, MPU, INT_ENABLE, 0x00u));       /* masked: pin inactive, status kept */
    CHECK(!mpu_model_int_level(m));
    CHECK_EQ_INT(mpu_model_peek(m, INT_STATUS), 0x01);
    mpu_model_free(m);
}

static void test_int_anyrd_2clear_clears_on_any_read(void)
{
    mpu_model_t *m = make(NULL);
    set_rate(m, 9);
    CHECK(wr(m, MPU, INT_PIN_CFG, 0x30u));
    CHECK(wr(m, MPU, INT_ENABLE, 0x01u));
    wait_ns(m, 15u * MS);
    CHECK(mpu_model_int_level(m));
    (void)rd1(m, MPU, WHO_AM_I);
    CHECK(!mpu_model_int_level(m));
    CHECK_EQ_INT(mpu_model_peek(m, INT_STATUS), 0x00);
    mpu_model_free(m);
}

static void test_bypass_exposes_ak8963_only_with_master_off(void)
{
    mpu_model_config_t c;
    mpu_model_t *m = make(NULL);
    CHECK(!bus_start(m, AK, false));
    bus_stop(m);
    CHECK(wr(m, MPU, INT_PIN_CFG, 0x02u));
    CHECK(bus_start(m, AK, false));
    bus_stop(m);
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));        /* master on: AK invisible (HW P2) */
    CHECK(!bus_start(m, AK, false));
    bus_stop(m);
    CHECK(wr(m, MPU, USER_CTRL, 0x00u));
    CHECK_EQ_INT(rd1(m, AK, AK_WIA), 0x48);
    mpu_model_free(m);

    mpu_model_config_ideal(&c);
    c.who_am_i = 0x70u;
    c.has_mag = false;
    m = make(&c);
    bypass_on(m);
    CHECK(!bus_start(m, AK, false));            /* MPU-6500: nothing behind the bypass */
    bus_stop(m);
    mpu_model_free(m);
}

static void test_ak8963_wia_asa_only_in_fuse_rom_mode_and_wraps(void)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    uint8_t b[14];
    mpu_model_config_ideal(&c);
    c.asa[0] = 176u;
    c.asa[1] = 160u;
    c.asa[2] = 190u;
    m = make(&c);
    bypass_on(m);
    CHECK_EQ_INT(rd1(m, AK, AK_WIA), 0x48);
    CHECK(rd(m, AK, AK_ASAX, b, 3u));
    CHECK_EQ_INT(b[0], 0);
    CHECK_EQ_INT(b[2], 0);
    ak_mode(m, 0x0Fu);
    CHECK(rd(m, AK, AK_ASAX, b, 4u));
    CHECK_EQ_INT(b[0], 176);
    CHECK_EQ_INT(b[1], 160);
    CHECK_EQ_INT(b[2], 190);
    CHECK_EQ_INT(b[3], 176);                    /* 0x12 wraps to 0x10 */
    CHECK(rd(m, AK, AK_WIA, b, 14u));
    CHECK_EQ_INT(b[0], 0x48);
    CHECK_EQ_INT(b[10], 0x0F);                  /* CNTL1 */
    CHECK_EQ_INT(b[13], 0x48);                  /* 0x0C wraps to 0x00 */
    ak_mode(m, 0x00u);
    CHECK(rd(m, AK, AK_ASAX, b, 1u));
    CHECK_EQ_INT(b[0], 0);
    mpu_model_free(m);
}

static void test_ak8963_mode_change_needs_100us_power_down(void)
{
    mpu_model_t *m = make(NULL);
    bypass_on(m);
    ak_mode(m, 0x16u);
    CHECK(wr(m, AK, AK_CNTL1, 0x00u));
    CHECK(wr(m, AK, AK_CNTL1, 0x0Fu));          /* ~75 us later: too early, not taken */
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1) & 0x0F, 0x00);
    wait_ns(m, 100u * US);
    CHECK(wr(m, AK, AK_CNTL1, 0x0Fu));
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1), 0x0F);
    mpu_model_free(m);
}

static void test_ak8963_continuous2_measures_at_100hz(void)
{
    mpu_model_t *m = make(NULL);
    uint32_t n = 0;
    uint32_t i;
    uint64_t t0;
    set_mag(20.0f, -5.0f, 40.0f);
    bypass_on(m);
    ak_mode(m, 0x16u);
    t0 = g_t + 500u * US;   /* poll phase clear of the measurement instants (no straddle) */
    for (i = 1; i <= 1000u; i++) {
        uint8_t b[8];
        uint64_t target = t0 + i * MS;
        if (g_t < target) {
            wait_ns(m, target - g_t);
        }
        CHECK(rd(m, AK, AK_ST1, b, 8u));
        if ((b[0] & 0x01u) != 0u) {
            n++;
            CHECK_EQ_INT(b[0] & 0x02, 0);       /* read every 1 ms: nothing skipped */
        }
    }
    CHECK_NEAR(n, 100, 1.0);
    mpu_model_free(m);
}

static void test_ak8963_drdy_dor_and_st2_release_protocol(void)
{
    mpu_model_t *m = make(NULL);
    uint8_t b[7];
    int16_t old_x;
    set_mag(30.0f, 0.0f, 0.0f);
    bypass_on(m);
    ak_mode(m, 0x16u);
    wait_ns(m, 8u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x01);     /* DRDY; reading ST1 alone changes nothing */
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x01);
    wait_ns(m, 30u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x03);     /* unread data overwritten: DOR */
    CHECK(rd(m, AK, AK_HXL, b, 2u));            /* read starts: DRDY and DOR clear */
    old_x = le16(b);
    CHECK_NEAR(old_x, 30.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x00);
    set_mag(-60.0f, 0.0f, 0.0f);
    wait_ns(m, 30u * MS);                       /* measurements while protected */
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x00);
    CHECK(rd(m, AK, AK_HXL, b, 2u));
    CHECK_EQ_INT(le16(b), old_x);               /* still the protected data */
    CHECK_EQ_INT(rd1(m, AK, AK_ST2), 0x10);     /* ST2 ends the read: BITM, no HOFL */
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x03);     /* held measurement released, one skipped */
    CHECK(rd(m, AK, AK_HXL, b, 7u));
    CHECK_NEAR(le16(b), -60.0 / AK_UT_PER_LSB16, TOL_LSB);
    mpu_model_free(m);
}

static void test_ak8963_single_measurement_returns_to_power_down(void)
{
    mpu_model_t *m = make(NULL);
    set_mag(10.0f, 20.0f, 30.0f);
    bypass_on(m);
    ak_mode(m, 0x11u);
    wait_ns(m, 5u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x00);     /* 7.2 ms measurement time */
    wait_ns(m, 5u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x01);
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1), 0x10);   /* MODE back to power-down, BIT kept */
    mpu_model_free(m);
}

static void test_ak8963_hofl_on_overflow_and_clamps(void)
{
    mpu_model_t *m = make(NULL);
    uint8_t b[8];
    bypass_on(m);
    set_mag(3000.0f, 2000.0f, 0.0f);            /* |X|+|Y|+|Z| = 5000 >= 4912 uT */
    ak_mode(m, 0x16u);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_EQ_INT(b[7] & 0x08, 0x08);
    set_mag(6000.0f, 0.0f, 0.0f);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_EQ_INT(b[7] & 0x08, 0x08);
    CHECK_EQ_INT(le16(&b[1]), 32760);
    set_mag(1000.0f, 1000.0f, 1000.0f);         /* 3000 uT: valid, flag cleared */
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_EQ_INT(b[7] & 0x08, 0x00);
    CHECK_NEAR(le16(&b[1]), 1000.0 / AK_UT_PER_LSB16, TOL_LSB);
    mpu_model_free(m);
}

static void test_ak8963_14_and_16_bit_output(void)
{
    mpu_model_t *m = make(NULL);
    uint8_t b[8];
    set_mag(30.0f, -20.0f, 45.0f);
    bypass_on(m);
    ak_mode(m, 0x16u);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_NEAR(le16(&b[1]), 30.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_NEAR(le16(&b[3]), -20.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_NEAR(le16(&b[5]), 45.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_EQ_INT(b[7], 0x10);
    ak_mode(m, 0x06u);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_NEAR(le16(&b[1]), 30.0 / AK_UT_PER_LSB14, TOL_LSB);
    CHECK_NEAR(le16(&b[3]), -20.0 / AK_UT_PER_LSB14, TOL_LSB);
    CHECK_NEAR(le16(&b[5]), 45.0 / AK_UT_PER_LSB14, TOL_LSB);
    CHECK_EQ_INT(b[7], 0x00);
    mpu_model_free(m);
}

static void test_ak8963_asa_adjustment_recovers_field(void)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    uint8_t b[8];
    uint32_t i;
    static const float k_field[3] = { 30.0f, -20.0f, 45.0f };
    mpu_model_config_ideal(&c);
    c.asa[0] = 176u;
    c.asa[1] = 160u;
    c.asa[2] = 190u;
    set_mag(k_field[0], k_field[1], k_field[2]);
    m = make(&c);
    bypass_on(m);
    ak_mode(m, 0x16u);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    for (i = 0; i < 3u; i++) {
        double raw = le16(&b[1u + 2u * i]);
        double adj = raw * ((double)c.asa[i] + 128.0) / 256.0;
        CHECK(fabs(raw - (double)k_field[i] / AK_UT_PER_LSB16) > 10.0);   /* raw is not the field */
        CHECK_NEAR(adj * AK_UT_PER_LSB16, k_field[i], 0.3);
    }
    mpu_model_free(m);
}

static void test_ak8963_self_test_within_pass_limits(void)
{
    mpu_model_t *m = make(NULL);
    uint8_t b[8];
    set_mag(45.0f, 45.0f, 45.0f);               /* must not matter */
    bypass_on(m);
    CHECK(wr(m, AK, AK_ASTC, 0x40u));
    ak_mode(m, 0x18u);
    wait_ns(m, 10u * MS);
    CHECK(rd(m, AK, AK_ST1, b, 8u));
    CHECK_EQ_INT(b[0] & 0x01, 1);
    CHECK(le16(&b[1]) >= -200 && le16(&b[1]) <= 200);
    CHECK(le16(&b[3]) >= -200 && le16(&b[3]) <= 200);
    CHECK(le16(&b[5]) >= -3200 && le16(&b[5]) <= -800);
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1) & 0x0F, 0);
    mpu_model_free(m);
}

static void test_ak8963_soft_reset_clears_mode(void)
{
    mpu_model_t *m = make(NULL);
    bypass_on(m);
    ak_mode(m, 0x16u);
    CHECK(wr(m, AK, AK_CNTL2, 0x01u));
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL1), 0x00);
    CHECK_EQ_INT(rd1(m, AK, AK_CNTL2), 0x00);
    wait_ns(m, 30u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x00);
    mpu_model_free(m);
}

/** Bypass set-up of the AK8963, then master on with SLV0 = @p slv0_reg / @p slv0_ctrl. */
static mpu_model_t *make_master(uint8_t slv0_reg, uint8_t slv0_ctrl)
{
    mpu_model_t *m = make(NULL);
    set_rate(m, 0);
    bypass_on(m);
    ak_mode(m, 0x16u);
    CHECK(wr(m, MPU, INT_PIN_CFG, 0x00u));
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));
    CHECK(wr(m, MPU, 0x24u, 0x0Du));
    CHECK(wr(m, MPU, SLV0_ADDR, 0x8Cu));
    CHECK(wr(m, MPU, SLV0_REG, slv0_reg));
    CHECK(wr(m, MPU, SLV0_CTRL, slv0_ctrl));
    return m;
}

static void test_master_slv0_reads_st1_to_st2_into_one_burst(void)
{
    mpu_model_t *m;
    uint32_t i;
    uint32_t ready = 0;
    uint32_t stale = 0;
    set_truth(0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f);
    set_mag(25.0f, -15.0f, 40.0f);
    m = make_master(0x02u, 0x88u);
    wait_ns(m, 20u * MS);
    for (i = 0; i < 60u; i++) {
        uint8_t b[23];
        CHECK(rd(m, MPU, INT_STATUS, b, 23u));
        CHECK_NEAR(be16(&b[5]), 16384, TOL_LSB);
        CHECK_NEAR(le16(&b[16]), 25.0 / AK_UT_PER_LSB16, TOL_LSB);
        CHECK_NEAR(le16(&b[18]), -15.0 / AK_UT_PER_LSB16, TOL_LSB);
        CHECK_NEAR(le16(&b[20]), 40.0 / AK_UT_PER_LSB16, TOL_LSB);
        CHECK_EQ_INT(b[22], 0x10);
        if ((b[15] & 0x01u) != 0u) {
            ready++;
        } else {
            stale++;
        }
        wait_ns(m, 100u * US);  /* a burst every ~0.7 ms: every 1 ms sample is seen */
    }
    CHECK(ready >= 3u);                         /* DRDY only in the first copy (HW P5) */
    CHECK(stale >= 40u);
    CHECK_EQ_INT(mpu_model_peek(m, MST_STATUS), 0x00);
    mpu_model_free(m);
}

static void test_master_byte_sw_grp_swaps_ak_words(void)
{
    mpu_model_t *m;
    uint8_t b[7];
    set_mag(25.0f, -15.0f, 40.0f);
    m = make_master(0x03u, 0xD7u);              /* EN | BYTE_SW | GRP | 7: Linux layout */
    wait_ns(m, 20u * MS);
    CHECK(rd(m, MPU, EXT_SENS_00, b, 7u));
    CHECK_NEAR(be16(&b[0]), 25.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_NEAR(be16(&b[2]), -15.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_NEAR(be16(&b[4]), 40.0 / AK_UT_PER_LSB16, TOL_LSB);
    CHECK_EQ_INT(b[6], 0x10);
    /* GRP = 0 from an odd register: lone HXL, then pairs (HXH,HYL) (HYH,HZL) (HZH,ST2) */
    CHECK(wr(m, MPU, SLV0_CTRL, 0xC7u));
    wait_ns(m, 2u * MS);
    CHECK(rd(m, MPU, EXT_SENS_00, b, 7u));
    CHECK_EQ_INT(b[0], mpu_model_ak_peek(m, 0x03));
    CHECK_EQ_INT(b[1], mpu_model_ak_peek(m, 0x05));
    CHECK_EQ_INT(b[2], mpu_model_ak_peek(m, 0x04));
    CHECK_EQ_INT(b[5], mpu_model_ak_peek(m, 0x09));
    CHECK_EQ_INT(b[6], mpu_model_ak_peek(m, 0x08));
    mpu_model_free(m);
}

static void test_master_slv4_write_and_read_set_done_or_nack(void)
{
    mpu_model_t *m = make(NULL);
    uint8_t st;
    set_rate(m, 0);
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));
    CHECK(wr(m, MPU, SLV4_ADDR, 0x0Cu));
    CHECK(wr(m, MPU, SLV4_REG, AK_CNTL1));
    CHECK(wr(m, MPU, SLV4_DO, 0x16u));
    CHECK(wr(m, MPU, SLV4_CTRL, 0x80u));
    wait_ns(m, 2u * MS);
    st = rd1(m, MPU, MST_STATUS);
    CHECK_EQ_INT(st & 0x40, 0x40);
    CHECK_EQ_INT(st & 0x10, 0x00);
    CHECK_EQ_INT(rd1(m, MPU, MST_STATUS), 0x00);        /* read to clear */
    CHECK_EQ_INT(rd1(m, MPU, SLV4_CTRL) & 0x80, 0x00);  /* one-shot */
    CHECK_EQ_INT(mpu_model_ak_peek(m, AK_CNTL1), 0x16);

    CHECK(wr(m, MPU, SLV4_ADDR, 0x8Cu));
    CHECK(wr(m, MPU, SLV4_REG, AK_WIA));
    CHECK(wr(m, MPU, SLV4_CTRL, 0x80u));
    wait_ns(m, 2u * MS);
    CHECK_EQ_INT(rd1(m, MPU, MST_STATUS) & 0x40, 0x40);
    CHECK_EQ_INT(rd1(m, MPU, SLV4_DI), 0x48);

    CHECK(wr(m, MPU, SLV4_ADDR, 0x8Du));        /* nobody at 0x0D */
    CHECK(wr(m, MPU, SLV4_CTRL, 0x80u));
    wait_ns(m, 2u * MS);
    CHECK_EQ_INT(rd1(m, MPU, MST_STATUS) & 0x10, 0x10);
    mpu_model_free(m);
}

static void test_master_writing_slave_restarts_continuous_mode_p3(void)
{
    mpu_model_t *m = make(NULL);
    set_rate(m, 0);
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));
    CHECK(wr(m, MPU, SLV0_ADDR, 0x0Cu));
    CHECK(wr(m, MPU, SLV0_REG, AK_CNTL1));
    CHECK(wr(m, MPU, SLV0_DO, 0x16u));
    CHECK(wr(m, MPU, SLV0_CTRL, 0x81u));
    wait_ns(m, 100u * MS);
    CHECK_EQ_INT(mpu_model_ak_peek(m, AK_CNTL1), 0x16);
    CHECK_EQ_INT(mpu_model_ak_peek(m, AK_ST1) & 0x01, 0);   /* restarted every 1 ms */
    CHECK(wr(m, MPU, SLV0_CTRL, 0x00u));                     /* disable the slave */
    wait_ns(m, 10u * MS);
    CHECK_EQ_INT(mpu_model_ak_peek(m, AK_ST1) & 0x01, 1);
    mpu_model_free(m);
}

static void test_master_delay_ctrl_accesses_slave_every_1_plus_dly(void)
{
    mpu_model_t *m = make(NULL);
    uint32_t i;
    uint32_t nacks = 0;
    uint64_t t0;
    set_rate(m, 0);
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));
    CHECK(wr(m, MPU, SLV4_CTRL, 9u));           /* I2C_MST_DLY = 9 */
    CHECK(wr(m, MPU, MST_DELAY_CTRL, 0x01u));
    CHECK(wr(m, MPU, SLV0_ADDR, 0x8Du));        /* absent: each access leaves a NACK flag */
    CHECK(wr(m, MPU, SLV0_REG, 0x00u));
    CHECK(wr(m, MPU, SLV0_CTRL, 0x81u));
    t0 = g_t;
    for (i = 1; i <= 100u; i++) {
        uint64_t target = t0 + i * MS;
        if (g_t < target) {
            wait_ns(m, target - g_t);
        }
        if ((rd1(m, MPU, MST_STATUS) & 0x01u) != 0u) {
            nacks++;
        }
    }
    CHECK_NEAR(nacks, 10, 1.0);
    mpu_model_free(m);
}

static void test_mpu6500_aux_reads_nack_and_ext_data_stays_zero(void)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    uint8_t b[8];
    uint32_t i;
    mpu_model_config_ideal(&c);
    c.who_am_i = 0x70u;
    c.has_mag = false;
    m = make(&c);
    set_rate(m, 0);
    CHECK(wr(m, MPU, USER_CTRL, 0x20u));
    CHECK(wr(m, MPU, SLV0_ADDR, 0x8Cu));
    CHECK(wr(m, MPU, SLV0_REG, 0x02u));
    CHECK(wr(m, MPU, SLV0_CTRL, 0x88u));
    wait_ns(m, 5u * MS);
    CHECK_EQ_INT(rd1(m, MPU, MST_STATUS) & 0x01, 0x01);
    CHECK(rd(m, MPU, EXT_SENS_00, b, 8u));
    for (i = 0; i < 8u; i++) {
        CHECK_EQ_INT(b[i], 0);
    }
    mpu_model_free(m);
}

static void test_pwr_mgmt_2_disabled_axes_hold_their_registers(void)
{
    mpu_model_t *m;
    int16_t ax;
    int16_t gz;
    set_truth(0.5f, 0.5f, 0.5f, 10.0f, 10.0f, 10.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 5u * MS);
    ax = peek16(m, ACCEL_XOUT_H);
    gz = peek16(m, GYRO_XOUT_H + 4u);
    CHECK(wr(m, MPU, PWR_MGMT_2, 0x21u));       /* DIS_XA, DIS_ZG */
    set_truth(-0.5f, -0.5f, -0.5f, -10.0f, -10.0f, -10.0f);
    wait_ns(m, 200u * MS);
    CHECK_EQ_INT(peek16(m, ACCEL_XOUT_H), ax);
    CHECK_EQ_INT(peek16(m, GYRO_XOUT_H + 4u), gz);
    CHECK_NEAR(peek16(m, ACCEL_XOUT_H + 2u), -8192, TOL_LSB);
    CHECK_NEAR(peek16(m, GYRO_XOUT_H), -1310, TOL_LSB);
    mpu_model_free(m);
}

static void test_sig_cond_rst_clears_sensor_registers(void)
{
    mpu_model_t *m;
    set_truth(0.5f, 0.5f, 0.5f, 10.0f, 10.0f, 10.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 5u * MS);
    CHECK(wr(m, MPU, PWR_MGMT_1, 0x41u));       /* asleep: nothing refills them */
    CHECK(wr(m, MPU, USER_CTRL, 0x01u));
    CHECK_EQ_INT(peek16(m, ACCEL_XOUT_H), 0);
    CHECK_EQ_INT(peek16(m, GYRO_XOUT_H), 0);
    CHECK_EQ_INT(rd1(m, MPU, USER_CTRL), 0x00);  /* self-clearing */
    mpu_model_free(m);
}

static void test_fifo_collects_enabled_sources_in_register_order(void)
{
    mpu_model_t *m;
    uint8_t cnt[2];
    uint8_t b[6];
    uint32_t n;
    set_truth(0.25f, -0.25f, 1.0f, 0.0f, 0.0f, 0.0f);
    m = make(NULL);
    set_rate(m, 0);
    CHECK(wr(m, MPU, FIFO_EN, 0x08u));
    CHECK(wr(m, MPU, USER_CTRL, 0x40u));
    wait_ns(m, 10u * MS);
    CHECK(rd(m, MPU, FIFO_COUNTH, cnt, 2u));
    n = ((uint32_t)cnt[0] << 8) | cnt[1];
    CHECK(n >= 54u && n <= 66u);
    CHECK_EQ_INT(n % 6u, 0);
    CHECK(rd(m, MPU, FIFO_R_W, b, 6u));         /* a FIFO burst stays on FIFO_R_W */
    CHECK_NEAR(be16(&b[0]), 4096, TOL_LSB);
    CHECK_NEAR(be16(&b[2]), -4096, TOL_LSB);
    CHECK_NEAR(be16(&b[4]), 16384, TOL_LSB);
    mpu_model_free(m);
}

/* ------------------------------------------------------------------ error model */

/** Eigenvalues of a symmetric 3x3 matrix (cyclic Jacobi). */
static void sym_eigenvalues(const float a_in[3][3], double ev[3])
{
    double a[3][3];
    uint32_t i;
    uint32_t j;
    uint32_t sweep;
    for (i = 0; i < 3u; i++) {
        for (j = 0; j < 3u; j++) {
            a[i][j] = a_in[i][j];
        }
    }
    for (sweep = 0; sweep < 50u; sweep++) {
        uint32_t p;
        uint32_t q;
        for (p = 0; p < 2u; p++) {
            for (q = p + 1u; q < 3u; q++) {
                double th;
                double c;
                double s;
                uint32_t k;
                if (fabs(a[p][q]) < 1e-15) {
                    continue;
                }
                th = 0.5 * atan2(2.0 * a[p][q], a[q][q] - a[p][p]);
                c = cos(th);
                s = sin(th);
                for (k = 0; k < 3u; k++) {
                    double akp = a[k][p];
                    double akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (k = 0; k < 3u; k++) {
                    double apk = a[p][k];
                    double aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    for (i = 0; i < 3u; i++) {
        ev[i] = a[i][i];
    }
}

static void test_realistic_config_is_deterministic_per_seed(void)
{
    mpu_model_config_t a;
    mpu_model_config_t b;
    mpu_model_config_t c;
    mpu_model_t *ma;
    mpu_model_t *mb;
    uint32_t i;
    mpu_model_config_realistic(&a, 42u);
    mpu_model_config_realistic(&b, 42u);
    mpu_model_config_realistic(&c, 43u);
    CHECK(memcmp(&a, &b, sizeof a) == 0);
    CHECK(memcmp(&a, &c, sizeof a) != 0);

    set_truth(0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f);
    set_mag(20.0f, 5.0f, -40.0f);
    ma = make(&a);
    set_rate(ma, 0);
    wait_ns(ma, 100u * MS);
    mb = make(&b);
    set_rate(mb, 0);
    wait_ns(mb, 100u * MS);
    for (i = 0; i < 14u; i++) {
        CHECK_EQ_INT(mpu_model_peek(ma, (uint8_t)(ACCEL_XOUT_H + i)),
                     mpu_model_peek(mb, (uint8_t)(ACCEL_XOUT_H + i)));
    }
    CHECK(peek16(ma, ACCEL_XOUT_H) != 0);       /* bias and noise are there */
    mpu_model_free(ma);
    mpu_model_free(mb);
}

static void test_realistic_soft_iron_is_symmetric_with_eigenvalues_in_range(void)
{
    uint32_t seed;
    for (seed = 1; seed <= 20u; seed++) {
        mpu_model_config_t c;
        double ev[3];
        double off = 0.0;
        uint32_t i;
        uint32_t j;
        mpu_model_config_realistic(&c, seed);
        for (i = 0; i < 3u; i++) {
            for (j = 0; j < 3u; j++) {
                CHECK_NEAR(c.mag_soft[i][j], c.mag_soft[j][i], 1e-6);
                if (i != j) {
                    off += fabs(c.mag_soft[i][j]);
                }
            }
            CHECK(fabsf(c.mag_hard_ut[i]) <= 40.0f);
            CHECK(c.asa[i] >= 160u && c.asa[i] <= 190u);
            CHECK(fabsf(c.accel_bias_mps2[i]) <= 0.06f * G);
        }
        CHECK(off > 1e-3);                      /* principal axes not the chip axes */
        sym_eigenvalues(c.mag_soft, ev);
        for (i = 0; i < 3u; i++) {
            CHECK(ev[i] >= 0.85 - 1e-4 && ev[i] <= 1.15 + 1e-4);
        }
    }
}

static void test_realistic_accel_noise_near_8mg_at_99hz(void)
{
    mpu_model_config_t c;
    mpu_model_t *m;
    double sum = 0.0;
    double sum2 = 0.0;
    uint32_t i;
    const uint32_t n = 2000u;
    double sd_mg;
    mpu_model_config_realistic(&c, 7u);
    set_truth(0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f);
    m = make(&c);
    set_rate(m, 0);
    CHECK(wr(m, MPU, ACCEL_CONFIG2, 0x02u));    /* 99 Hz */
    wait_ns(m, 50u * MS);
    for (i = 0; i < n; i++) {
        double x;
        wait_ns(m, 1u * MS);
        x = peek16(m, ACCEL_XOUT_H) / 16.384;   /* mg */
        sum += x;
        sum2 += x * x;
    }
    sd_mg = sqrt(sum2 / n - (sum / n) * (sum / n));
    CHECK(sd_mg > 6.0 && sd_mg < 10.5);
    mpu_model_free(m);
}

/* ------------------------------------------------------------------ faults */

static void test_fault_absent_acks_nothing(void)
{
    mpu_model_t *m = make(NULL);
    bypass_on(m);
    mpu_model_set_absent(m, true);
    CHECK(!bus_start(m, MPU, false));
    bus_stop(m);
    CHECK(!bus_start(m, AK, false));
    bus_stop(m);
    mpu_model_set_absent(m, false);
    CHECK_EQ_INT(rd1(m, MPU, WHO_AM_I), 0x71);
    mpu_model_free(m);
}

static void test_fault_nack_after_n_bytes(void)
{
    mpu_model_t *m = make(NULL);
    mpu_model_nack_after(m, 2);
    CHECK(bus_start(m, MPU, false));
    CHECK(bus_write(m, SMPLRT_DIV));
    CHECK(!bus_write(m, 0x09u));                /* third byte */
    bus_stop(m);
    CHECK(!bus_start(m, MPU, false));           /* and from then on */
    bus_stop(m);
    mpu_model_nack_after(m, -1);
    CHECK_EQ_INT(rd1(m, MPU, SMPLRT_DIV), 0x00);
    mpu_model_free(m);
}

static void test_fault_stuck_freezes_data_registers(void)
{
    mpu_model_t *m;
    uint8_t before[14];
    uint8_t after[14];
    set_truth(0.5f, 0.0f, 0.5f, 5.0f, 0.0f, 0.0f);
    m = make(NULL);
    set_rate(m, 0);
    wait_ns(m, 5u * MS);
    CHECK(rd(m, MPU, ACCEL_XOUT_H, before, 14u));
    mpu_model_set_stuck(m, true);
    (void)rd1(m, MPU, INT_STATUS);
    set_truth(-0.5f, 0.0f, -0.5f, -5.0f, 0.0f, 0.0f);
    wait_ns(m, 50u * MS);
    CHECK(rd(m, MPU, ACCEL_XOUT_H, after, 14u));
    CHECK(memcmp(before, after, 14u) == 0);
    CHECK_EQ_INT(rd1(m, MPU, INT_STATUS) & 0x01, 0);
    mpu_model_set_stuck(m, false);
    wait_ns(m, 200u * MS);
    CHECK(peek16(m, ACCEL_XOUT_H) < 0);
    mpu_model_free(m);
}

static void test_fault_mag_frozen_never_sets_drdy(void)
{
    mpu_model_t *m = make(NULL);
    bypass_on(m);
    mpu_model_set_mag_frozen(m, true);
    ak_mode(m, 0x16u);
    wait_ns(m, 50u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1), 0x00);
    CHECK_EQ_INT(rd1(m, AK, AK_WIA), 0x48);     /* still answers */
    mpu_model_set_mag_frozen(m, false);
    wait_ns(m, 20u * MS);
    CHECK_EQ_INT(rd1(m, AK, AK_ST1) & 0x01, 0x01);
    mpu_model_free(m);
}

int main(void)
{
    RUN(test_reset_values_and_who_am_i_variants);
    RUN(test_startup_nacks_address_for_first_11ms);
    RUN(test_burst_encodes_truth_at_each_fs_range);
    RUN(test_encoding_saturates_at_int16_limits);
    RUN(test_burst_is_coherent_across_a_sample_tick);
    RUN(test_h_reset_restores_defaults_but_not_ak8963);
    RUN(test_sleep_holds_data_and_keeps_registers_accessible);
    RUN(test_odr_follows_smplrt_div_and_dlpf);
    RUN(test_int_pulse_is_50us_and_active_low_inverts);
    RUN(test_int_latch_held_until_int_status_read);
    RUN(test_int_anyrd_2clear_clears_on_any_read);
    RUN(test_bypass_exposes_ak8963_only_with_master_off);
    RUN(test_ak8963_wia_asa_only_in_fuse_rom_mode_and_wraps);
    RUN(test_ak8963_mode_change_needs_100us_power_down);
    RUN(test_ak8963_continuous2_measures_at_100hz);
    RUN(test_ak8963_drdy_dor_and_st2_release_protocol);
    RUN(test_ak8963_single_measurement_returns_to_power_down);
    RUN(test_ak8963_hofl_on_overflow_and_clamps);
    RUN(test_ak8963_14_and_16_bit_output);
    RUN(test_ak8963_asa_adjustment_recovers_field);
    RUN(test_ak8963_self_test_within_pass_limits);
    RUN(test_ak8963_soft_reset_clears_mode);
    RUN(test_master_slv0_reads_st1_to_st2_into_one_burst);
    RUN(test_master_byte_sw_grp_swaps_ak_words);
    RUN(test_master_slv4_write_and_read_set_done_or_nack);
    RUN(test_master_writing_slave_restarts_continuous_mode_p3);
    RUN(test_master_delay_ctrl_accesses_slave_every_1_plus_dly);
    RUN(test_mpu6500_aux_reads_nack_and_ext_data_stays_zero);
    RUN(test_pwr_mgmt_2_disabled_axes_hold_their_registers);
    RUN(test_sig_cond_rst_clears_sensor_registers);
    RUN(test_fifo_collects_enabled_sources_in_register_order);
    RUN(test_realistic_config_is_deterministic_per_seed);
    RUN(test_realistic_soft_iron_is_symmetric_with_eigenvalues_in_range);
    RUN(test_realistic_accel_noise_near_8mg_at_99hz);
    RUN(test_fault_absent_acks_nothing);
    RUN(test_fault_nack_after_n_bytes);
    RUN(test_fault_stuck_freezes_data_registers);
    RUN(test_fault_mag_frozen_never_sets_drdy);
    return unit_summary();
}
