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

/* Ask WHO_AM_I until the chip answers or the start-up time is over, then name the part.
 * Returns the imu_kind_t (> 0) of a part of ours, STATUS_ID for an answer that is none of
 * ours, or the bus error. */
static int8_t identify(const i2c_bus_t *bus)
{
    uint8_t who = 0u;
    status_t st = STATUS_NACK;
    for (uint8_t ms = 0u; ms < MPU9250_STARTUP_MS; ms += 5u) {
        st = i2c_reg_read(bus, MPU9250_ADDR, MPU9250_REG_WHO_AM_I, &who, 1u);
        if (st == STATUS_OK) {
            break;
        }
        if ((st == STATUS_BUS || st == STATUS_TIMEOUT) && bus->recover != 0) {
            /* a slave left holding SDA (e.g. after an MCU reset mid-read): clear the bus */
            (void)bus->recover(bus->ctx);
        }
        bus->delay_ms(bus->ctx, 5u);
    }
    if (st != STATUS_OK) {
        return st;
    }
    /* the answers of our parts, in the order of imu_kind_t from IMU_MPU9250 on */
    static const uint8_t WHO[] PROGMEM = {
        MPU9250_WHO_MPU9250, MPU9250_WHO_MPU9255, MPU9250_WHO_MPU6500,
    };
    for (uint8_t k = 0u; k < sizeof WHO; k++) {
        if (PGM_READ_U8(&WHO[k]) == who) {
            return (int8_t)(IMU_MPU9250 + k);
        }
    }
    return STATUS_ID;
}

/*
 * The whole set-up as one script in flash, run by one loop: pairs of bytes, (register, value)
 * for a write to the MPU, or an operation (OP_*, above every register) and its argument. A
 * register marked FROM_VALS takes its value from vals[] (the config's, computed in
 * mpu9250_init()), the byte that follows being the index. One loop instead of a call per list:
 * each step of the set-up is two bytes of flash, not an inlined call.
 */
#define FROM_VALS 0x80u   /* the MPU's registers are all below 0x80 (the highest is 0x75) */
enum { V_CONFIG, V_SMPLRT, V_GYRO, V_ACCEL, V_ACCEL2, V_CONFIG_FIFO, V_USER_CTRL, V_COUNT };

enum {
    OP_IDENT = 0xF0u,   /* identify(): the part, or its error ends the set-up */
    OP_DELAY,           /* wait the argument's milliseconds */
    OP_AK_PROBE,        /* no magnetometer on an MPU6500, or unless WIA reads the argument */
    OP_AK_ASA,          /* the AK8963's fuse ROM (3 bytes from the argument's register) */
    OP_AK_DONE,         /* the AK8963 is set up: has_mag, and it goes to the MPU's master */
    OP_TAIL,            /* end of the magnetometer's part: USER_CTRL's value is known now */
    OP_END,
    /* a write to the AK8963's register r, with its mode-change wait after it */
    OP_AK_WRITE = 0xF0u
};
#define AK_WRITE(reg) ((uint8_t)(OP_AK_WRITE | (reg)))
typedef char ak_write_regs_check[((AK8963_REG_CNTL1 > OP_END - OP_AK_WRITE) &&
                                  (AK8963_REG_CNTL2 <= 0x0Fu)) ? 1 : -1];

/* Any failure in the AK8963's part (between OP_AK_PROBE and OP_AK_DONE): no magnetometer, the
 * set-up goes on at OP_TAIL. A failed MPU write ends the set-up with its status. */
static const uint8_t SCRIPT[] PROGMEM = {
    OP_IDENT, 0u,
    /* RM 4.30: a known state after an MCU-only reset; wait, then confirm it answers again */
    MPU9250_REG_PWR_MGMT_1, MPU9250_PWR_MGMT_1_H_RESET,
    OP_DELAY, MPU9250_RESET_WAIT_MS,
    OP_IDENT, 0u,
    MPU9250_REG_PWR_MGMT_1, MPU9250_PWR_MGMT_1_CLK_PLL,  /* wake, PLL clock */
    MPU9250_REG_PWR_MGMT_2, 0x00u,                       /* all axes on */
    MPU9250_REG_CONFIG | FROM_VALS, V_CONFIG,            /* DLPF_CFG */
    MPU9250_REG_SMPLRT_DIV | FROM_VALS, V_SMPLRT,
    /* FCHOICE_B = 00 so that DLPF_CFG and SMPLRT_DIV act (RM 4.5) */
    MPU9250_REG_GYRO_CONFIG | FROM_VALS, V_GYRO,
    MPU9250_REG_ACCEL_CONFIG | FROM_VALS, V_ACCEL,
    MPU9250_REG_ACCEL_CONFIG2 | FROM_VALS, V_ACCEL2,     /* A_DLPF_CFG, FCHOICE_B = 0 */
    MPU9250_REG_USER_CTRL, 0x00u,                        /* P2: master off for bypass */
    MPU9250_REG_INT_PIN_CFG, MPU9250_INT_PIN_CFG_BYPASS, /* bypass */
    OP_DELAY, AK8963_MODE_WAIT_MS,
    /* Bypass mode set-up of the AK8963 (HARDWARE.md 2a steps 8-11); the MPU6500 has none, and
     * any other part may still have a dead one (HARDWARE.md 1.1). P1: H_RESET does not reset
     * the AK8963; it is reset on its own. */
    OP_AK_PROBE, AK8963_WIA_VALUE,
    AK_WRITE(AK8963_REG_CNTL2), AK8963_CNTL2_SRST,
    AK_WRITE(AK8963_REG_CNTL1), AK8963_CNTL1_POWER_DOWN,
    AK_WRITE(AK8963_REG_CNTL1), AK8963_CNTL1_FUSE_ROM,
    OP_AK_ASA, AK8963_REG_ASAX,
    AK_WRITE(AK8963_REG_CNTL1), AK8963_CNTL1_POWER_DOWN,
    AK_WRITE(AK8963_REG_CNTL1), AK8963_CNTL1_16BIT_CONT2,
    OP_AK_DONE, 0u,
    /* The AK8963 as a slave of the MPU's I2C master (HARDWARE.md 2b). */
    MPU9250_REG_INT_PIN_CFG, 0x00u,  /* bypass off before the master goes on */
    MPU9250_REG_I2C_MST_CTRL, MPU9250_I2C_MST_WAIT_FOR_ES | MPU9250_I2C_MST_CLK_400KHZ,
    /* HARDWARE.md 2b step 9: SLV0 copies 8 bytes ST1..ST2 every sample */
    MPU9250_REG_I2C_SLV0_ADDR, MPU9250_I2C_SLV_READ | AK8963_ADDR,
    MPU9250_REG_I2C_SLV0_REG, AK8963_REG_ST1,
    MPU9250_REG_I2C_SLV0_CTRL, MPU9250_I2C_SLV_EN | 8u,
    MPU9250_REG_USER_CTRL, MPU9250_USER_CTRL_I2C_MST_EN,
    OP_TAIL, 0u,
    /* INT: active high, push-pull, 50 us pulse, cleared by reading INT_STATUS (RM 4.22). Then
     * the FIFO: every sample's accel and gyro are kept (512 bytes: 42 ms of samples), so none
     * is lost while the host is busy; a full FIFO drops new samples and keeps its frame
     * alignment (FIFO_MODE). */
    MPU9250_REG_INT_PIN_CFG, 0x00u,
    MPU9250_REG_INT_ENABLE, MPU9250_INT_ENABLE_RAW_RDY,
    MPU9250_REG_CONFIG | FROM_VALS, V_CONFIG_FIFO,
    MPU9250_REG_FIFO_EN, MPU9250_FIFO_EN_ACCEL_GYRO,
    MPU9250_REG_USER_CTRL | FROM_VALS, V_USER_CTRL,
    OP_END, 0u,
};

status_t mpu9250_init(mpu9250_t *dev, const i2c_bus_t *bus, const mpu9250_config_t *cfg)
{
    dev->bus = bus;
    dev->imu = IMU_NONE;
    dev->has_mag = false;
    dev->asa[0] = dev->asa[1] = dev->asa[2] = 128u;  /* (128 + 128) / 256 = unity */
    dev->cfg = *cfg;

    /* the values that come from the config */
    const uint8_t dlpf = (uint8_t)(cfg->dlpf_cfg & 0x07u);
    uint8_t vals[V_COUNT];
    vals[V_CONFIG] = dlpf;
    vals[V_SMPLRT] = cfg->smplrt_div;
    vals[V_GYRO] = (uint8_t)((cfg->gyro_fs & 3u) << MPU9250_GYRO_FS_SHIFT);
    vals[V_ACCEL] = (uint8_t)((cfg->accel_fs & 3u) << MPU9250_ACCEL_FS_SHIFT);
    vals[V_ACCEL2] = (uint8_t)(cfg->a_dlpf_cfg & 0x07u);
    vals[V_CONFIG_FIFO] = (uint8_t)(dlpf | MPU9250_CONFIG_FIFO_MODE);

    int8_t kind = (int8_t)IMU_NONE;
    bool skip = false;   /* the rest of the AK8963's part, after a failure in it */
    for (const uint8_t *p = SCRIPT;; p += 2) {
        const uint8_t op = PGM_READ_U8(p);
        uint8_t arg = PGM_READ_U8(p + 1);
        if (op == OP_END) {
            break;
        }
        if (op == OP_TAIL) {
            skip = false;
            vals[V_USER_CTRL] = mpu9250_fifo_reset_ctrl(dev);
        } else if (skip) {
            /* passed over */
        } else if (op == OP_IDENT) {
            kind = identify(bus);
            if (kind < 0) {
                return kind;
            }
        } else if (op == OP_AK_PROBE) {
            /* (vals[V_USER_CTRL], set at OP_TAIL, is the identity's scratch byte) */
            skip = kind == (int8_t)IMU_MPU6500 ||
                   i2c_reg_read(bus, AK8963_ADDR, AK8963_REG_WIA, &vals[V_USER_CTRL], 1u) !=
                       STATUS_OK ||
                   vals[V_USER_CTRL] != arg;
        } else if (op == OP_AK_ASA) {
            skip = i2c_reg_read(bus, AK8963_ADDR, arg, dev->asa, 3u) != STATUS_OK;
        } else if (op == OP_AK_DONE) {
            dev->has_mag = true;
        } else {
            if (op != OP_DELAY) {
                /* a register write: the MPU's, or the AK8963's (one call for both) */
                const bool ak = op > OP_END;
                uint8_t reg = op;
                if (ak) {
                    reg &= 0x0Fu;
                } else if ((reg & FROM_VALS) != 0u) {
                    reg &= (uint8_t)~FROM_VALS;
                    arg = vals[arg];
                }
                const status_t st =
                    i2c_reg_write(bus, ak ? AK8963_ADDR : MPU9250_ADDR, reg, arg);
                if (!ak) {
                    if (st != STATUS_OK) {
                        return st;
                    }
                    continue;
                }
                /* AK8963 6.3: >= 100 us between mode changes, even after a failed write */
                skip = st != STATUS_OK;
                arg = AK8963_MODE_WAIT_MS;
            }
            /* OP_DELAY's milliseconds, or the AK8963's mode-change wait */
            bus->delay_ms(bus->ctx, arg);
        }
    }
    dev->imu = (imu_kind_t)kind;
    return STATUS_OK;
}

status_t mpu9250_probe(const i2c_bus_t *bus)
{
    uint8_t who;
    return i2c_reg_read(bus, MPU9250_ADDR, MPU9250_REG_WHO_AM_I, &who, 1u);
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

/* The names in the order of imu_kind_t, 8 bytes apart. */
static const char NAMES[] PROGMEM = "none\0\0\0\0mpu9250\0mpu9255\0mpu6500";

const char *mpu9250_imu_name_P(imu_kind_t imu)
{
    return &NAMES[8u * (((unsigned)imu <= (unsigned)IMU_MPU6500) ? (uint8_t)imu : 0u)];
}
