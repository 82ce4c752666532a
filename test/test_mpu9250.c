/**
 * @file test_mpu9250.c
 * @brief Driver tests over the register-file fake: identity, set-up sequence, burst decoding,
 * and failures (wrong WHO_AM_I, MPU6500, missing AK8963, NACK in the middle of a burst).
 */
#include <string.h>
#include "fake_i2c.h"
#include "mpu9250.h"
#include "unit.h"

static fake_i2c_t f;

static void board_with(uint8_t who, bool with_ak)
{
    fake_i2c_init(&f);
    fake_i2c_dev_t *mpu = fake_i2c_add(&f, 0x68u);
    mpu->regs[0x75] = who;
    if (with_ak) {
        fake_i2c_dev_t *ak = fake_i2c_add(&f, 0x0Cu);
        ak->regs[0x00] = 0x48u;
        ak->regs[0x10] = 170u;
        ak->regs[0x11] = 180u;
        ak->regs[0x12] = 165u;
    }
}

static void test_mpu9250_init_accepts_mpu9250_with_ak8963(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_MPU9250);
    CHECK(dev.has_mag);
    CHECK_EQ_INT(dev.asa[0], 170);
    CHECK_EQ_INT(dev.asa[1], 180);
    CHECK_EQ_INT(dev.asa[2], 165);
    /* the magnetometer runs 16-bit continuous mode 2 and SLV0 copies ST1..ST2 */
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x0Cu, 0x0Au), 0x16);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x25u), 0x8C);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x26u), 0x02);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x27u), 0x88);
    /* master on, FIFO on and emptied; accel and gyro into the FIFO, new samples dropped
     * when it is full */
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x6Au), 0x20 | 0x40 | 0x04);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x23u), 0x78);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x38u), 0x01);
    /* ranges and filters as configured: +-1000 dps, +-4 g, DLPF 2, 1 kHz */
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x1Bu), 0x10);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x1Cu), 0x08);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x1Au), 0x02 | 0x40);   /* + FIFO_MODE */
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x19u), 0x00);
    CHECK_EQ_INT(mpu9250_burst_len(&dev), 23);
}

static void test_mpu9250_init_resets_then_wakes_with_pll(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    int reset_at = -1;
    int wake_at = -1;
    for (int i = 0; i < f.nlog; i++) {
        const fake_i2c_xfer_t *x = &f.log[i];
        if (x->addr == 0x68u && x->wlen == 2u && x->wdata[0] == 0x6Bu) {
            if (x->wdata[1] == 0x80u && reset_at < 0) {
                reset_at = i;
            } else if (x->wdata[1] == 0x01u) {
                wake_at = i;
            }
        }
    }
    CHECK(reset_at >= 0);
    CHECK(wake_at > reset_at);
    CHECK(f.delay_total_ms >= 10u);
}

static void test_mpu9250_init_accepts_mpu9255(void)
{
    mpu9250_t dev;
    board_with(0x73u, true);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_MPU9255);
    CHECK(dev.has_mag);
}

static void test_mpu9250_init_reports_mpu6500_as_no_mag(void)
{
    mpu9250_t dev;
    board_with(0x70u, true);  /* even an answering 0x0C is not trusted on an MPU6500 */
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_MPU6500);
    CHECK(!dev.has_mag);
    CHECK_EQ_INT(mpu9250_burst_len(&dev), 15);
    CHECK_EQ_INT(fake_i2c_last_write(&f, 0x68u, 0x6Au), 0x40 | 0x04);  /* aux master stays off */
}

static void test_mpu9250_init_runs_without_missing_ak8963(void)
{
    mpu9250_t dev;
    board_with(0x71u, false);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_MPU9250);
    CHECK(!dev.has_mag);
}

static void test_mpu9250_init_rejects_wrong_ak8963_id(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    fake_i2c_find(&f, 0x0Cu)->regs[0] = 0xFFu;
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK(!dev.has_mag);
}

static void test_mpu9250_init_rejects_unknown_who_am_i(void)
{
    mpu9250_t dev;
    board_with(0x68u, true);  /* an MPU6050 */
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_ID);
    CHECK_EQ_INT(dev.imu, IMU_NONE);
}

static void test_mpu9250_init_reports_absent_imu_within_startup_time(void)
{
    mpu9250_t dev;
    fake_i2c_init(&f);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_NACK);
    CHECK_EQ_INT(dev.imu, IMU_NONE);
    /* it keeps asking for the 100 ms start-up time of PS 3.4.2, and no longer */
    CHECK(f.delay_total_ms >= 95u && f.delay_total_ms <= 110u);
}

static void test_mpu9250_init_waits_for_late_start(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    f.nack_after = 0;  /* the first attempt is not answered */
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_MPU9250);
}

static void test_mpu9250_init_clears_stuck_bus_and_retries(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    f.nack_after = 0;
    f.fail_with = STATUS_BUS;  /* the first attempt finds the bus stuck */
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(f.recoveries, 1);
    CHECK_EQ_INT(dev.imu, IMU_MPU9250);
    /* a plain NACK (nothing there yet) is not a stuck bus: no recovery for it */
    board_with(0x71u, true);
    f.nack_after = 0;
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    CHECK_EQ_INT(f.recoveries, 0);
}

static void put_be(uint8_t *p, int16_t v)
{
    p[0] = (uint8_t)((uint16_t)v >> 8);
    p[1] = (uint8_t)v;
}

static void test_mpu9250_read_decodes_one_burst(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    uint8_t *r = fake_i2c_find(&f, 0x68u)->regs;
    r[0x3A] = 0x01u;
    put_be(&r[0x3B], 1234);
    put_be(&r[0x3D], -2);
    put_be(&r[0x3F], -32768);
    put_be(&r[0x41], 3339);
    put_be(&r[0x43], 32767);
    put_be(&r[0x45], -100);
    put_be(&r[0x47], 7);
    r[0x49] = 0x01u;                         /* ST1: DRDY */
    r[0x4A] = 0x34u; r[0x4B] = 0x12u;        /* HX = 0x1234, little-endian */
    r[0x4C] = 0xFFu; r[0x4D] = 0xFFu;        /* HY = -1 */
    r[0x4E] = 0x00u; r[0x4F] = 0x80u;        /* HZ = -32768 */
    r[0x50] = 0x10u;                         /* ST2: BITM, no overflow */
    const uint32_t before = f.bus_bytes;
    mpu9250_raw_t s;
    memset(&s, 0, sizeof s);
    CHECK_EQ_INT(mpu9250_read(&dev, &s), STATUS_OK);
    CHECK(s.fresh);
    CHECK_EQ_INT(s.accel[0], 1234);
    CHECK_EQ_INT(s.accel[1], -2);
    CHECK_EQ_INT(s.accel[2], -32768);
    CHECK_EQ_INT(s.temp, 3339);
    CHECK_EQ_INT(s.gyro[0], 32767);
    CHECK_EQ_INT(s.gyro[1], -100);
    CHECK_EQ_INT(s.gyro[2], 7);
    CHECK_EQ_INT(s.mag[0], 0x1234);
    CHECK_EQ_INT(s.mag[1], -1);
    CHECK_EQ_INT(s.mag[2], -32768);
    CHECK(s.mag_new);
    CHECK(!s.mag_overflow);
    /* one transfer: SLA+W, register, SLA+R, 23 data bytes */
    CHECK_EQ_INT(f.bus_bytes - before, 26);
    r[0x50] = 0x18u;  /* HOFL */
    r[0x49] = 0x00u;
    r[0x3A] = 0x00u;
    CHECK_EQ_INT(mpu9250_read(&dev, &s), STATUS_OK);
    CHECK(!s.fresh);
    CHECK(s.mag_overflow);
    CHECK(!s.mag_new);
}

static void test_mpu9250_read_reports_nack_in_middle_of_burst(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    CHECK_EQ_INT(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT), STATUS_OK);
    mpu9250_raw_t s;
    memset(&s, 0x5A, sizeof s);
    const mpu9250_raw_t untouched = s;
    f.nack_after = 12;  /* SLA+W, register, SLA+R, then 9 of the 23 bytes */
    f.fail_with = STATUS_BUS;
    CHECK_EQ_INT(mpu9250_read(&dev, &s), STATUS_BUS);
    CHECK(memcmp(&s, &untouched, sizeof s) == 0);  /* a broken burst is never decoded */
    CHECK_EQ_INT(mpu9250_read(&dev, &s), STATUS_OK);  /* and the next one works */
}

static void test_mpu9250_init_fails_cleanly_on_nack_during_setup(void)
{
    mpu9250_t dev;
    board_with(0x71u, true);
    /* WHO_AM_I read (4 bytes), H_RESET (3), WHO_AM_I again (4), then the wake-up write fails
     * (earlier failures are retried: the start-up wait covers them) */
    f.nack_after = 12;
    CHECK(mpu9250_init(&dev, &f.bus, &MPU9250_CONFIG_DEFAULT) != STATUS_OK);
    CHECK_EQ_INT(dev.imu, IMU_NONE);
}

static void test_mpu9250_decode_fifo_and_mag(void)
{
    mpu9250_t dev;
    mpu9250_raw_t raw;
    memset(&raw, 0, sizeof raw);
    memset(&dev, 0, sizeof dev);
    dev.has_mag = true;
    /* accel (1, -2, 8192), gyro (-32768, 32767, 0): big-endian, accel first */
    static const uint8_t S[12] = { 0x00, 0x01, 0xFF, 0xFE, 0x20, 0x00,
                                   0x80, 0x00, 0x7F, 0xFF, 0x00, 0x00 };
    mpu9250_decode_fifo(S, &raw);
    CHECK(raw.fresh);
    CHECK_EQ_INT(raw.accel[0], 1);
    CHECK_EQ_INT(raw.accel[1], -2);
    CHECK_EQ_INT(raw.accel[2], 8192);
    CHECK_EQ_INT(raw.gyro[0], -32768);
    CHECK_EQ_INT(raw.gyro[1], 32767);
    CHECK_EQ_INT(raw.gyro[2], 0);
    /* ST1 DRDY, little-endian field, ST2 HOFL */
    static const uint8_t M[8] = { 0x01, 0x34, 0x12, 0xFF, 0xFF, 0x00, 0x80, 0x08 };
    mpu9250_decode_mag(&dev, M, &raw);
    CHECK(raw.mag_new);
    CHECK(raw.mag_overflow);
    CHECK_EQ_INT(raw.mag[0], 0x1234);
    CHECK_EQ_INT(raw.mag[1], -1);
    CHECK_EQ_INT(raw.mag[2], -32768);
    CHECK_EQ_INT(raw.accel[2], 8192);   /* the other fields are left alone */
    dev.has_mag = false;
    mpu9250_decode_mag(&dev, M, &raw);
    CHECK(!raw.mag_new);
    CHECK_EQ_INT(raw.mag[0], 0);
}

int main(void)
{
    RUN(test_mpu9250_init_accepts_mpu9250_with_ak8963);
    RUN(test_mpu9250_init_resets_then_wakes_with_pll);
    RUN(test_mpu9250_init_accepts_mpu9255);
    RUN(test_mpu9250_init_reports_mpu6500_as_no_mag);
    RUN(test_mpu9250_init_runs_without_missing_ak8963);
    RUN(test_mpu9250_init_rejects_wrong_ak8963_id);
    RUN(test_mpu9250_init_rejects_unknown_who_am_i);
    RUN(test_mpu9250_init_reports_absent_imu_within_startup_time);
    RUN(test_mpu9250_init_waits_for_late_start);
    RUN(test_mpu9250_init_clears_stuck_bus_and_retries);
    RUN(test_mpu9250_read_decodes_one_burst);
    RUN(test_mpu9250_read_reports_nack_in_middle_of_burst);
    RUN(test_mpu9250_init_fails_cleanly_on_nack_during_setup);
    RUN(test_mpu9250_decode_fifo_and_mag);
    return unit_summary();
}
