/**
 * @file mpu9250.c
 * @brief MPU9250 family + AK8963 driver (HARDWARE.md 2a/2b give the order and the reasons).
 */
#include "mpu9250.h"
#include "mpu9250_regs.h"
#include "pgm.h"

const mpu9250_config_t MPU9250_CONFIG_DEFAULT = {
    .smplrt_div = 0u,  /* 1 kHz */
    .dlpf_cfg = 2u,    /* gyro 92 Hz, 3.9 ms delay (RM 4.6) */
    .a_dlpf_cfg = 2u,  /* accel 99 Hz */
    .gyro_fs = 2u,     /* +-1000 dps, 32.8 LSB/dps */
    .accel_fs = 1u,    /* +-4 g, 8192 LSB/g */
};

/* PS 3.4.2: registers answer 11 ms (typ) to 100 ms (max) after power-up; the driver keeps
 * asking WHO_AM_I for up to this long before it calls the IMU absent. */
#define MPU9250_STARTUP_MS      100u
#define MPU9250_RESET_WAIT_MS   10u
#define AK8963_MODE_WAIT_MS     1u   /* AK8963 6.3: >= 100 us between mode changes */

static status_t mpu_write(const mpu9250_t *dev, uint8_t reg, uint8_t value)
{
    return i2c_reg_write(dev->bus, MPU9250_ADDR, reg, value);
}

static status_t ak_write(const mpu9250_t *dev, uint8_t reg, uint8_t value)
{
    status_t st = i2c_reg_write(dev->bus, AK8963_ADDR, reg, value);
    dev->bus->delay_ms(dev->bus->ctx, AK8963_MODE_WAIT_MS);
    return st;
}

/* Ask WHO_AM_I until the chip answers or the start-up time is over. */
static status_t mpu_who_am_i(const mpu9250_t *dev, uint8_t *who)
{
    status_t st = STATUS_NACK;
    for (uint8_t ms = 0u; ms < MPU9250_STARTUP_MS; ms += 5u) {
        st = i2c_reg_read(dev->bus, MPU9250_ADDR, MPU9250_REG_WHO_AM_I, who, 1u);
        if (st == STATUS_OK) {
            break;
        }
        if ((st == STATUS_BUS || st == STATUS_TIMEOUT) && dev->bus->recover != 0) {
            /* a slave left holding SDA (e.g. after an MCU reset mid-read): clear the bus */
            (void)dev->bus->recover(dev->bus->ctx);
        }
        dev->bus->delay_ms(dev->bus->ctx, 5u);
    }
    return st;
}

static imu_kind_t imu_from_who(uint8_t who)
{
    switch (who) {
    case MPU9250_WHO_MPU9250:
        return IMU_MPU9250;
    case MPU9250_WHO_MPU9255:
        return IMU_MPU9255;
    case MPU9250_WHO_MPU6500:
        return IMU_MPU6500;
    default:
        return IMU_NONE;
    }
}

/* Bypass mode set-up of the AK8963 (HARDWARE.md 2a steps 8-11). Any failure: no magnetometer. */
static bool ak8963_setup(mpu9250_t *dev)
{
    uint8_t wia = 0u;
    if (i2c_reg_read(dev->bus, AK8963_ADDR, AK8963_REG_WIA, &wia, 1u) != STATUS_OK ||
        wia != AK8963_WIA_VALUE) {
        return false;
    }
    /* P1: H_RESET does not reset the AK8963; reset it on its own. */
    if (ak_write(dev, AK8963_REG_CNTL2, AK8963_CNTL2_SRST) != STATUS_OK ||
        ak_write(dev, AK8963_REG_CNTL1, AK8963_CNTL1_POWER_DOWN) != STATUS_OK ||
        ak_write(dev, AK8963_REG_CNTL1, AK8963_CNTL1_FUSE_ROM) != STATUS_OK ||
        i2c_reg_read(dev->bus, AK8963_ADDR, AK8963_REG_ASAX, dev->asa, 3u) != STATUS_OK ||
        ak_write(dev, AK8963_REG_CNTL1, AK8963_CNTL1_POWER_DOWN) != STATUS_OK ||
        ak_write(dev, AK8963_REG_CNTL1, AK8963_CNTL1_16BIT_CONT2) != STATUS_OK) {
        return false;
    }
    return true;
}

/* The set-up writes after the reset, in order; their values are in mpu9250_init(). */
static const uint8_t SETUP_REGS[] PROGMEM = {
    MPU9250_REG_PWR_MGMT_1,    /* wake, PLL clock */
    MPU9250_REG_PWR_MGMT_2,    /* all axes on */
    MPU9250_REG_CONFIG,        /* DLPF_CFG */
    MPU9250_REG_SMPLRT_DIV,
    MPU9250_REG_GYRO_CONFIG,   /* FCHOICE_B = 00 so that DLPF_CFG and SMPLRT_DIV act (RM 4.5) */
    MPU9250_REG_ACCEL_CONFIG,
    MPU9250_REG_ACCEL_CONFIG2, /* A_DLPF_CFG, FCHOICE_B = 0 */
    MPU9250_REG_USER_CTRL,     /* P2: master off for bypass */
    MPU9250_REG_INT_PIN_CFG,   /* bypass */
};

/* The AK8963 as a slave of the MPU's I2C master (HARDWARE.md 2b), register and value pairs. */
static const uint8_t MASTER[] PROGMEM = {
    MPU9250_REG_INT_PIN_CFG, 0x00u,  /* bypass off before the master goes on */
    MPU9250_REG_I2C_MST_CTRL, MPU9250_I2C_MST_WAIT_FOR_ES | MPU9250_I2C_MST_CLK_400KHZ,
    /* HARDWARE.md 2b step 9: SLV0 copies 8 bytes ST1..ST2 every sample */
    MPU9250_REG_I2C_SLV0_ADDR, MPU9250_I2C_SLV_READ | AK8963_ADDR,
    MPU9250_REG_I2C_SLV0_REG, AK8963_REG_ST1,
    MPU9250_REG_I2C_SLV0_CTRL, MPU9250_I2C_SLV_EN | 8u,
    MPU9250_REG_USER_CTRL, MPU9250_USER_CTRL_I2C_MST_EN,
};

status_t mpu9250_init(mpu9250_t *dev, const i2c_bus_t *bus, const mpu9250_config_t *cfg)
{
    uint8_t who = 0u;
    status_t st;

    dev->bus = bus;
    dev->imu = IMU_NONE;
    dev->has_mag = false;
    dev->asa[0] = dev->asa[1] = dev->asa[2] = 128u;  /* (128 + 128) / 256 = unity */
    dev->cfg = *cfg;

    st = mpu_who_am_i(dev, &who);
    if (st != STATUS_OK) {
        return st;
    }
    if (imu_from_who(who) == IMU_NONE) {
        return STATUS_ID;
    }
    /* RM 4.30: a known state after an MCU-only reset; wait, then confirm it answers again. */
    st = mpu_write(dev, MPU9250_REG_PWR_MGMT_1, MPU9250_PWR_MGMT_1_H_RESET);
    if (st != STATUS_OK) {
        return st;
    }
    bus->delay_ms(bus->ctx, MPU9250_RESET_WAIT_MS);
    st = mpu_who_am_i(dev, &who);
    if (st != STATUS_OK) {
        return st;
    }
    const imu_kind_t kind = imu_from_who(who);
    if (kind == IMU_NONE) {
        return STATUS_ID;
    }

    /* the registers in flash, the values (four of them from the config) built here */
    const uint8_t values[sizeof SETUP_REGS] = {
        MPU9250_PWR_MGMT_1_CLK_PLL,
        0x00u,
        (uint8_t)(cfg->dlpf_cfg & 0x07u),
        cfg->smplrt_div,
        (uint8_t)((cfg->gyro_fs & 3u) << MPU9250_GYRO_FS_SHIFT),
        (uint8_t)((cfg->accel_fs & 3u) << MPU9250_ACCEL_FS_SHIFT),
        (uint8_t)(cfg->a_dlpf_cfg & 0x07u),
        0x00u,
        MPU9250_INT_PIN_CFG_BYPASS,
    };
    for (uint8_t i = 0u; i < (uint8_t)sizeof SETUP_REGS; i++) {
        st = mpu_write(dev, PGM_READ_U8(&SETUP_REGS[i]), values[i]);
        if (st != STATUS_OK) {
            return st;
        }
    }
    bus->delay_ms(bus->ctx, AK8963_MODE_WAIT_MS);

    /* The MPU6500 has no AK8963; any other part may still have a dead one (HARDWARE.md 1.1). */
    dev->has_mag = (kind != IMU_MPU6500) && ak8963_setup(dev);

    if (dev->has_mag) {
        for (uint8_t i = 0u; i < (uint8_t)sizeof MASTER; i += 2u) {
            st = mpu_write(dev, PGM_READ_U8(&MASTER[i]), PGM_READ_U8(&MASTER[i + 1u]));
            if (st != STATUS_OK) {
                return st;
            }
        }
    }
    /* INT: active high, push-pull, 50 us pulse, cleared by reading INT_STATUS (RM 4.22).
     * Then the FIFO: every sample's accel and gyro are kept (512 bytes: 42 ms of samples), so
     * none is lost while the host is busy; a full FIFO drops new samples and keeps its frame
     * alignment (FIFO_MODE). */
    const uint8_t tail[] = {
        MPU9250_REG_INT_PIN_CFG, 0x00u,
        MPU9250_REG_INT_ENABLE, MPU9250_INT_ENABLE_RAW_RDY,
        MPU9250_REG_CONFIG, (uint8_t)((cfg->dlpf_cfg & 0x07u) | MPU9250_CONFIG_FIFO_MODE),
        MPU9250_REG_FIFO_EN, MPU9250_FIFO_EN_ACCEL_GYRO,
        MPU9250_REG_USER_CTRL, mpu9250_fifo_reset_ctrl(dev),
    };
    for (uint8_t i = 0u; i < (uint8_t)sizeof tail; i += 2u) {
        st = mpu_write(dev, tail[i], tail[i + 1u]);
        if (st != STATUS_OK) {
            return st;
        }
    }
    dev->imu = kind;
    return STATUS_OK;
}

uint8_t mpu9250_burst_len(const mpu9250_t *dev)
{
    return dev->has_mag ? MPU9250_BURST_LEN : 15u;
}

static int16_t be16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

static int16_t le16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((uint16_t)p[1] << 8) | p[0]);
}

void mpu9250_decode(const mpu9250_t *dev, const uint8_t *burst, mpu9250_raw_t *out)
{
    out->fresh = (burst[0] & MPU9250_INT_STATUS_RAW_RDY) != 0u;
    for (uint8_t i = 0u; i < 3u; i++) {
        out->accel[i] = be16(&burst[1u + 2u * i]);
        out->gyro[i] = be16(&burst[9u + 2u * i]);
    }
    out->temp = be16(&burst[7]);
    mpu9250_decode_mag(dev, &burst[15], out);
}

void mpu9250_decode_fifo(const uint8_t *sample, mpu9250_raw_t *out)
{
    out->fresh = true;
    for (uint8_t i = 0u; i < 3u; i++) {
        out->accel[i] = be16(&sample[2u * i]);
        out->gyro[i] = be16(&sample[6u + 2u * i]);
    }
}

void mpu9250_decode_mag(const mpu9250_t *dev, const uint8_t *st1_to_st2, mpu9250_raw_t *out)
{
    if (dev->has_mag) {
        for (uint8_t i = 0u; i < 3u; i++) {
            out->mag[i] = le16(&st1_to_st2[1u + 2u * i]);
        }
        out->mag_new = (st1_to_st2[0] & AK8963_ST1_DRDY) != 0u;
        out->mag_overflow = (st1_to_st2[7] & AK8963_ST2_HOFL) != 0u;
    } else {
        out->mag[0] = out->mag[1] = out->mag[2] = 0;
        out->mag_new = false;
        out->mag_overflow = false;
    }
}

uint8_t mpu9250_fifo_reset_ctrl(const mpu9250_t *dev)
{
    return (uint8_t)((dev->has_mag ? MPU9250_USER_CTRL_I2C_MST_EN : 0u) |
                     MPU9250_USER_CTRL_FIFO_EN | MPU9250_USER_CTRL_FIFO_RST);
}

status_t mpu9250_read(const mpu9250_t *dev, mpu9250_raw_t *out)
{
    uint8_t burst[MPU9250_BURST_LEN];
    const uint8_t reg = MPU9250_REG_INT_STATUS;
    status_t st = dev->bus->transfer(dev->bus->ctx, MPU9250_ADDR, &reg, 1u, burst,
                                     mpu9250_burst_len(dev));
    if (st == STATUS_OK) {
        mpu9250_decode(dev, burst, out);
    }
    return st;
}

static const char NAME_MPU9250[] PROGMEM = "mpu9250";
static const char NAME_MPU9255[] PROGMEM = "mpu9255";
static const char NAME_MPU6500[] PROGMEM = "mpu6500";
static const char NAME_NONE[] PROGMEM = "none";

const char *mpu9250_imu_name_P(imu_kind_t imu)
{
    switch (imu) {
    case IMU_MPU9250:
        return NAME_MPU9250;
    case IMU_MPU9255:
        return NAME_MPU9255;
    case IMU_MPU6500:
        return NAME_MPU6500;
    default:
        return NAME_NONE;
    }
}
