/**
 * @file mpu9250_model.c
 * @brief Datasheet model of the MPU-9250 / MPU-9255 / MPU-6500 and its AK8963, as an I2C slave.
 *
 * References: RM-MPU-9250A-00 (register map, "RM"), PS-MPU-9250A-01 (product spec, "PS"),
 * AK8963 datasheet MS1356-E-02 ("AK"), summarised in docs HARDWARE.md sections 1-3 ("HW").
 *
 * Structure: a 128-byte register file seen by the host; a shadow copy of the sensor and
 * external-sensor data (0x3B..0x60) written on every sample tick and copied into the register
 * file only while no read transfer is in progress (burst coherence, HW 1.6); an AK8963 with its
 * own register file, address pointer and measurement clock, reachable either on the host bus
 * (bypass) or from the internal I2C master (SLV0..SLV4). All timing is in simulated ns.
 */
#include "mpu9250_model.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ MPU register map (RM 3) */
#define R_SELF_TEST_X_GYRO  0x00u
#define R_SELF_TEST_X_ACCEL 0x0Du
#define R_XG_OFFSET_H       0x13u
#define R_SMPLRT_DIV        0x19u
#define R_CONFIG            0x1Au
#define R_GYRO_CONFIG       0x1Bu
#define R_ACCEL_CONFIG      0x1Cu
#define R_ACCEL_CONFIG2     0x1Du
#define R_FIFO_EN           0x23u
#define R_I2C_MST_CTRL      0x24u
#define R_I2C_SLV0_ADDR     0x25u
#define R_I2C_SLV4_ADDR     0x31u
#define R_I2C_SLV4_REG      0x32u
#define R_I2C_SLV4_DO       0x33u
#define R_I2C_SLV4_CTRL     0x34u
#define R_I2C_SLV4_DI       0x35u
#define R_I2C_MST_STATUS    0x36u
#define R_INT_PIN_CFG       0x37u
#define R_INT_ENABLE        0x38u
#define R_INT_STATUS        0x3Au
#define R_ACCEL_XOUT_H      0x3Bu
#define R_EXT_SENS_DATA_00  0x49u
#define R_I2C_SLV0_DO       0x63u
#define R_I2C_MST_DELAY_CTRL 0x67u
#define R_SIGNAL_PATH_RESET 0x68u
#define R_USER_CTRL         0x6Au
#define R_PWR_MGMT_1        0x6Bu
#define R_PWR_MGMT_2        0x6Cu
#define R_FIFO_COUNTH       0x72u
#define R_FIFO_COUNTL       0x73u
#define R_FIFO_R_W          0x74u
#define R_WHO_AM_I          0x75u
#define R_XA_OFFSET_H       0x77u

/* data block latched for burst coherence: ACCEL_XOUT_H (0x3B) .. EXT_SENS_DATA_23 (0x60) */
#define DATA_LEN            38u
#define EXT_OFF             14u  /* EXT_SENS_DATA_00 inside the data block */
#define EXT_LEN             24u

/* bit fields (RM 4.x, HW 1.2 / 1.4) */
#define CONFIG_FIFO_MODE    0x40u
#define INT_PIN_ACTL        0x80u
#define INT_PIN_LATCH_EN    0x20u
#define INT_PIN_ANYRD_2CLR  0x10u
#define INT_PIN_BYPASS_EN   0x02u
#define INT_RAW_RDY         0x01u
#define INT_FIFO_OFLOW      0x10u
#define INT_SOURCES         0x59u  /* WOM, FIFO_OFLOW, FSYNC, RAW_RDY: same bits in ENABLE/STATUS */
#define USER_FIFO_EN        0x40u
#define USER_I2C_MST_EN     0x20u
#define USER_I2C_IF_DIS     0x10u
#define USER_FIFO_RST       0x04u
#define USER_I2C_MST_RST    0x02u
#define USER_SIG_COND_RST   0x01u
#define USER_SELF_CLEARING  0x0Fu  /* DMP_RST, FIFO_RST, I2C_MST_RST, SIG_COND_RST */
#define PWR1_H_RESET        0x80u
#define PWR1_SLEEP          0x40u
#define PWR1_PD_PTAT        0x08u
#define PWR1_CLKSEL_MASK    0x07u
#define PWR1_CLKSEL_STOP    0x07u
#define SLV_CTRL_EN         0x80u
#define SLV_CTRL_BYTE_SW    0x40u
#define SLV_CTRL_REG_DIS    0x20u
#define SLV_CTRL_GRP        0x10u
#define SLV_CTRL_LEN_MASK   0x0Fu
#define SLV_ADDR_RNW        0x80u
#define SLV4_CTRL_EN        0x80u
#define SLV4_CTRL_REG_DIS   0x20u
#define SLV4_CTRL_DLY_MASK  0x1Fu
#define MST_CTRL_SLV3_FIFO  0x20u
#define MST_STATUS_SLV4_DONE 0x40u
#define MST_STATUS_SLV4_NACK 0x10u
#define DELAY_CTRL_SLV4     0x10u

#define MPU_ADDR7           0x68u  /* PS 3.4.2: AD0 = 0 */
#define AK_ADDR7            0x0Cu  /* PS 4.11 */

/* ------------------------------------------------------------------ AK8963 map (AK 8.3) */
#define AK_WIA              0x00u
#define AK_INFO             0x01u
#define AK_ST1              0x02u
#define AK_HXL              0x03u
#define AK_ST2              0x09u
#define AK_CNTL1            0x0Au
#define AK_CNTL2            0x0Bu
#define AK_ASTC             0x0Cu
#define AK_I2CDIS           0x0Fu
#define AK_ASAX             0x10u
#define AK_ASAZ             0x12u
#define AK_NREGS            0x13u

#define AK_WIA_VALUE        0x48u
#define AK_INFO_VALUE       0x00u  /* undocumented value (HW 3.2); any fixed byte is faithful */
#define AK_ST1_DRDY         0x01u
#define AK_ST1_DOR          0x02u
#define AK_ST2_HOFL         0x08u
#define AK_ST2_BITM         0x10u
#define AK_CNTL1_BIT        0x10u
#define AK_CNTL1_MODE_MASK  0x0Fu
#define AK_CNTL2_SRST       0x01u
#define AK_ASTC_SELF        0x40u
#define AK_I2CDIS_CODE      0x1Bu  /* AK 8.3.12: this code disables the I2C interface */

#define AK_MODE_PD          0x0u
#define AK_MODE_SINGLE      0x1u
#define AK_MODE_CONT1       0x2u
#define AK_MODE_EXT_TRIG    0x4u
#define AK_MODE_CONT2       0x6u
#define AK_MODE_SELF_TEST   0x8u
#define AK_MODE_FUSE_ROM    0xFu

/* ------------------------------------------------------------------ physical constants */
#define G_MPS2              9.80665f
#define TEMP_LSB_PER_C      333.87f   /* PS 3.4.2 */
#define TEMP_ROOM_C         21.0f
#define AK_RANGE_UT         4912.0f   /* AK table 8.3: +-4912 uT in either output width */
#define AK_MAX_16           32760
#define AK_MAX_14           8190
#define FIFO_SIZE           512u      /* PS 4.17 */

/* ------------------------------------------------------------------ timing */
#define NS_PER_MS           1000000ull
#define NS_PER_US           1000ull
#define T_STARTUP_NS        (11ull * NS_PER_MS)  /* PS table: register R/W 11 ms typ after POR */
#define T_HRESET_NS         (500ull * NS_PER_US) /* not in PS/RM; answers again well within 1 ms */
#define T_INT_PULSE_NS      (50ull * NS_PER_US)  /* RM 4.21: LATCH_INT_EN = 0 pulse width */
#define T_AK_MEAS_NS        7200000ull           /* AK 6.4: single measurement time 7.2 ms typ */
#define T_AK_PD_WAIT_NS     (100ull * NS_PER_US) /* AK 6.3: >= 100 us in power-down before a mode */
#define T_AK_CONT1_NS       125000000ull         /* AK 6.4.3: 8 Hz */
#define T_AK_CONT2_NS       10000000ull          /* AK 6.4.3: 100 Hz */
#define NEVER               UINT64_MAX

enum { BUS_NONE = 0, BUS_MPU, BUS_AK };

/** Two identical first-order poles per axis (a cascade gives a closer group delay than one). */
typedef struct {
    float s1[3];
    float s2[3];
    bool primed;
} lpf3_t;

typedef struct {
    uint8_t regs[AK_NREGS];     /**< 0x10..0x12 hold the fuse ROM (ASA) */
    uint8_t ptr;
    uint8_t mode;
    uint64_t next_meas_ns;      /**< completion time of the running measurement */
    uint64_t period_ns;         /**< continuous modes */
    uint64_t pd_since_ns;       /**< when power-down was entered */
    bool reading;               /**< data protected: a data/ST2 read started, ST2 not read yet */
    bool pending;               /**< a measurement finished while protected */
    bool pending_dor;
    uint8_t pending_data[7];    /**< HXL..HZH, ST2 */
    bool i2c_disabled;
} ak_t;

struct mpu_model {
    mpu_model_config_t cfg;
    mpu_truth_fn truth;
    void *truth_ctx;
    uint64_t now_ns;

    uint8_t regs[128];
    uint8_t shadow[DATA_LEN];   /**< newest sample, 0x3B..0x60 */
    bool latch_pending;

    /* host bus */
    uint8_t bus_target;
    bool bus_read;
    uint32_t bus_nbytes;
    uint8_t ptr;
    bool read_active;
    bool i2c_if_dis;

    /* sample clock */
    uint64_t ready_ns;
    bool clock_running;
    uint64_t next_sample_ns;
    uint64_t period_ns;
    uint32_t mst_count;         /**< sample counter for I2C_MST_DLY */
    uint8_t slv_ext_off[4];
    uint8_t slv_ext_len[4];

    /* signal path */
    lpf3_t lpf_accel;
    lpf3_t lpf_gyro;
    float lpf_temp_s1;
    float lpf_temp_s2;
    bool lpf_temp_primed;
    float coef_accel;
    float coef_gyro;
    float sigma_accel_g;
    float sigma_gyro_dps;
    float st_gyro_dps[3];
    float st_accel_g[3];

    /* INT */
    uint64_t pulse_end_ns;

    /* FIFO */
    uint8_t fifo[FIFO_SIZE];
    uint16_t fifo_head;
    uint16_t fifo_count;
    bool fifo_l_latched;
    uint8_t fifo_l;

    /* faults */
    bool absent;
    bool stuck;
    bool mag_frozen;
    int32_t nack_after;

    /* noise generator */
    uint64_t rng;
    bool has_spare;
    float spare;

    ak_t ak;
};

/* Factory trims that a real part holds at power-up (RM: accel offset registers are not zero,
 * self-test registers hold OTP codes). Any plausible values; chosen once. */
static const int16_t k_accel_trim[3] = { -2854, 3121, 5274 };       /* 15-bit, 0.98 mg/LSB */
static const uint8_t k_st_gyro_code[3] = { 0x62u, 0x66u, 0x5Eu };
static const uint8_t k_st_accel_code[3] = { 0x6Au, 0x6Cu, 0x70u };

/* ================================================================== small helpers */

static uint64_t rng_next(uint64_t *s)
{
    /* splitmix64 step: good enough statistically and trivially deterministic */
    uint64_t z;
    *s += 0x9E3779B97F4A7C15ull;
    z = *s;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/** Uniform in (0, 1]. */
static float rng_unit(uint64_t *s)
{
    return (float)((rng_next(s) >> 40) + 1u) * (1.0f / 16777216.0f);
}

static float rng_uniform(uint64_t *s, float lo, float hi)
{
    return lo + (hi - lo) * rng_unit(s);
}

/** Standard normal deviate (Box-Muller, both values used). */
static float rng_gauss(uint64_t *s, bool *has_spare, float *spare)
{
    float r;
    float th;
    if (*has_spare) {
        *has_spare = false;
        return *spare;
    }
    r = sqrtf(-2.0f * logf(rng_unit(s)));
    th = 6.2831853f * rng_unit(s);
    *spare = r * sinf(th);
    *has_spare = true;
    return r * cosf(th);
}

static float model_gauss(mpu_model_t *m)
{
    return rng_gauss(&m->rng, &m->has_spare, &m->spare);
}

/** Round to nearest and saturate into [lo, hi]; NaN gives 0. */
static int32_t sat_round(float x, int32_t lo, int32_t hi)
{
    if (!(x == x)) {
        return 0;
    }
    if (x >= (float)hi) {
        return hi;
    }
    if (x <= (float)lo) {
        return lo;
    }
    return (int32_t)floorf(x + 0.5f);
}

static void put_be16(uint8_t *p, int32_t v)
{
    uint16_t u = (uint16_t)(int16_t)v;
    p[0] = (uint8_t)(u >> 8);
    p[1] = (uint8_t)(u & 0xFFu);
}

static void put_le16(uint8_t *p, int32_t v)
{
    uint16_t u = (uint16_t)(int16_t)v;
    p[0] = (uint8_t)(u & 0xFFu);
    p[1] = (uint8_t)(u >> 8);
}

static int16_t get_be16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

/* ================================================================== configuration */

void mpu_model_config_ideal(mpu_model_config_t *cfg)
{
    uint32_t i;
    memset(cfg, 0, sizeof *cfg);
    cfg->who_am_i = 0x71u;
    cfg->has_mag = true;
    for (i = 0; i < 3u; i++) {
        cfg->asa[i] = 128u;
        cfg->accel_m[i][i] = 1.0f;
        cfg->gyro_scale[i] = 1.0f;
        cfg->mag_soft[i][i] = 1.0f;
    }
    cfg->seed = 1u;
}

/** Rotation matrix of a uniformly random orientation (normalised Gaussian quaternion). */
static void random_rotation(uint64_t *s, float r[3][3])
{
    bool hs = false;
    float sp = 0.0f;
    float q[4];
    float n = 0.0f;
    uint32_t i;
    for (i = 0; i < 4u; i++) {
        q[i] = rng_gauss(s, &hs, &sp);
        n += q[i] * q[i];
    }
    n = sqrtf(n);
    if (n < 1e-6f) {
        q[0] = 1.0f;
        q[1] = q[2] = q[3] = 0.0f;
        n = 1.0f;
    }
    for (i = 0; i < 4u; i++) {
        q[i] /= n;
    }
    r[0][0] = 1.0f - 2.0f * (q[2] * q[2] + q[3] * q[3]);
    r[0][1] = 2.0f * (q[1] * q[2] - q[0] * q[3]);
    r[0][2] = 2.0f * (q[1] * q[3] + q[0] * q[2]);
    r[1][0] = 2.0f * (q[1] * q[2] + q[0] * q[3]);
    r[1][1] = 1.0f - 2.0f * (q[1] * q[1] + q[3] * q[3]);
    r[1][2] = 2.0f * (q[2] * q[3] - q[0] * q[1]);
    r[2][0] = 2.0f * (q[1] * q[3] - q[0] * q[2]);
    r[2][1] = 2.0f * (q[2] * q[3] + q[0] * q[1]);
    r[2][2] = 1.0f - 2.0f * (q[1] * q[1] + q[2] * q[2]);
}

void mpu_model_config_realistic(mpu_model_config_t *cfg, uint32_t seed)
{
    uint64_t s = ((uint64_t)seed << 32) ^ 0x4D50553932353021ull;
    float rot[3][3];
    float eig[3];
    uint32_t i;
    uint32_t j;
    uint32_t k;

    mpu_model_config_ideal(cfg);
    cfg->seed = seed;
    for (i = 0; i < 3u; i++) {
        /* PS 3.2: zero-g offset +-60 mg (X, Y), +-80 mg (Z): keep all within 60 mg */
        cfg->accel_bias_mps2[i] = rng_uniform(&s, -0.060f, 0.060f) * G_MPS2;
        for (j = 0; j < 3u; j++) {
            /* PS 3.2: sensitivity tolerance +-3 %, cross-axis +-2 % */
            cfg->accel_m[i][j] = (i == j) ? 1.0f + rng_uniform(&s, -0.03f, 0.03f)
                                          : rng_uniform(&s, -0.02f, 0.02f);
        }
        /* PS 3.1: gyro scale +-3 %, zero-rate offset +-5 dps (a few dps on most parts) */
        cfg->gyro_scale[i] = 1.0f + rng_uniform(&s, -0.03f, 0.03f);
        cfg->gyro_bias_dps[i] = rng_uniform(&s, -3.0f, 3.0f);
        cfg->mag_hard_ut[i] = rng_uniform(&s, -40.0f, 40.0f);
        cfg->asa[i] = (uint8_t)(160u + (uint32_t)(rng_next(&s) % 31u));
    }
    /* PS 3.2: 8 mg-rms at 94 Hz; PS 3.1: 0.1 dps-rms at 92 Hz */
    cfg->accel_noise_mps2 = 0.008f * G_MPS2;
    cfg->gyro_noise_dps = 0.1f;
    cfg->mag_noise_ut = 0.3f;

    /* soft iron S = R diag(e) R^T: symmetric positive definite, random principal axes */
    random_rotation(&s, rot);
    for (i = 0; i < 3u; i++) {
        eig[i] = rng_uniform(&s, 0.85f, 1.15f);
    }
    for (i = 0; i < 3u; i++) {
        for (j = 0; j < 3u; j++) {
            float acc = 0.0f;
            for (k = 0; k < 3u; k++) {
                acc += rot[i][k] * eig[k] * rot[j][k];
            }
            cfg->mag_soft[i][j] = acc;
        }
    }
    for (i = 0; i < 3u; i++) {
        for (j = i + 1u; j < 3u; j++) {
            float avg = 0.5f * (cfg->mag_soft[i][j] + cfg->mag_soft[j][i]);
            cfg->mag_soft[i][j] = avg;
            cfg->mag_soft[j][i] = avg;
        }
    }
}

/* ================================================================== AK8963 */

static bool ak_mode_is_cont(uint8_t mode)
{
    return mode == AK_MODE_CONT1 || mode == AK_MODE_CONT2;
}

static void ak_reset(ak_t *ak, const mpu_model_config_t *cfg, uint64_t t_ns)
{
    memset(ak->regs, 0, sizeof ak->regs);
    ak->regs[AK_WIA] = AK_WIA_VALUE;
    ak->regs[AK_INFO] = AK_INFO_VALUE;
    ak->regs[AK_ASAX] = cfg->asa[0];
    ak->regs[AK_ASAX + 1u] = cfg->asa[1];
    ak->regs[AK_ASAZ] = cfg->asa[2];
    ak->ptr = 0;
    ak->mode = AK_MODE_PD;
    ak->next_meas_ns = NEVER;
    ak->period_ns = 0;
    ak->pd_since_ns = t_ns;
    ak->reading = false;
    ak->pending = false;
    ak->pending_dor = false;
    ak->i2c_disabled = false;
}

static void ak_store(ak_t *ak, const uint8_t data[7])
{
    memcpy(&ak->regs[AK_HXL], data, 7u);
}

/** A measurement has finished: compute the field, store or hold it (AK 6.4.3.1-6.4.3.6). */
static void ak_measure(mpu_model_t *m, uint64_t t_ns)
{
    ak_t *ak = &m->ak;
    float h_ut[3];
    float sum = 0.0f;
    uint8_t data[7];
    bool bit16 = (ak->regs[AK_CNTL1] & AK_CNTL1_BIT) != 0u;
    float ut_per_lsb = bit16 ? AK_RANGE_UT / (float)AK_MAX_16 : AK_RANGE_UT / (float)AK_MAX_14;
    int32_t lim = bit16 ? AK_MAX_16 : AK_MAX_14;
    uint32_t i;

    if (ak->mode == AK_MODE_SELF_TEST && (ak->regs[AK_ASTC] & AK_ASTC_SELF) != 0u) {
        /* internal source; after ASA these land inside the pass limits of HW 3.3
         * (16-bit X,Y +-200 LSB, Z -3200..-800 LSB) whatever the output width */
        h_ut[0] = 5.0f;
        h_ut[1] = -7.0f;
        h_ut[2] = -260.0f;
    } else {
        mpu_truth_t tr;
        memset(&tr, 0, sizeof tr);
        if (m->truth != NULL) {
            m->truth(m->truth_ctx, t_ns, &tr);
        }
        for (i = 0; i < 3u; i++) {
            const float *row = m->cfg.mag_soft[i];
            h_ut[i] = row[0] * tr.mag_ut[0] + row[1] * tr.mag_ut[1] + row[2] * tr.mag_ut[2]
                      + m->cfg.mag_hard_ut[i];
            if (m->cfg.mag_noise_ut > 0.0f) {
                h_ut[i] += m->cfg.mag_noise_ut * model_gauss(m);
            }
        }
    }
    for (i = 0; i < 3u; i++) {
        /* the die's own sensitivity is (ASA+128)/256 of nominal (AK 8.3.11): the raw count is
         * H*256/(ASA+128) so that the firmware's H*(ASA+128)/256 restores the field */
        float counts = h_ut[i] / ut_per_lsb * 256.0f / ((float)m->cfg.asa[i] + 128.0f);
        put_le16(&data[2u * i], sat_round(counts, -lim, lim));
        sum += fabsf(h_ut[i]);
    }
    /* AK 6.4.3.6: overflow when |X|+|Y|+|Z| >= 4912 uT; data then invalid (clamped here) */
    data[6] = (uint8_t)((sum >= AK_RANGE_UT ? AK_ST2_HOFL : 0u) | (bit16 ? AK_ST2_BITM : 0u));

    if (m->mag_frozen) {
        return;
    }
    if (ak->reading) {
        /* AK 6.4.3.2: data protected until ST2 is read; keep the newest measurement */
        ak->pending = true;
        ak->pending_dor = true;
        memcpy(ak->pending_data, data, sizeof data);
        return;
    }
    if (ak_mode_is_cont(ak->mode) && (ak->regs[AK_ST1] & AK_ST1_DRDY) != 0u) {
        /* AK 6.4.3.4: previous data never read, one set skipped */
        ak->regs[AK_ST1] |= AK_ST1_DOR;
    }
    ak_store(ak, data);
    ak->regs[AK_ST1] |= AK_ST1_DRDY;
}

/** The running measurement completes at ak->next_meas_ns. */
static void ak_complete(mpu_model_t *m, uint64_t t_ns)
{
    ak_t *ak = &m->ak;
    ak_measure(m, t_ns);
    if (ak_mode_is_cont(ak->mode)) {
        ak->next_meas_ns += ak->period_ns;
    } else {
        /* single and self-test: back to power-down after one measurement (AK 6.4.2, 6.4.5) */
        ak->mode = AK_MODE_PD;
        ak->regs[AK_CNTL1] &= (uint8_t)~AK_CNTL1_MODE_MASK;
        ak->next_meas_ns = NEVER;
        ak->pd_since_ns = t_ns;
    }
}

static void ak_write_cntl1(mpu_model_t *m, uint8_t v, uint64_t t_ns)
{
    ak_t *ak = &m->ak;
    uint8_t mode = v & AK_CNTL1_MODE_MASK;
    uint8_t cur = ak->mode;

    ak->regs[AK_CNTL1] = (uint8_t)((v & AK_CNTL1_BIT) | cur);
    if (mode == AK_MODE_PD) {
        if (cur != AK_MODE_PD) {
            ak->pd_since_ns = t_ns;
        }
        ak->mode = AK_MODE_PD;
        ak->next_meas_ns = NEVER;
        ak->regs[AK_CNTL1] = (uint8_t)(v & AK_CNTL1_BIT);
        return;
    }
    if (cur == AK_MODE_PD && t_ns < ak->pd_since_ns + T_AK_PD_WAIT_NS) {
        /* AK 6.3: a new mode needs >= 100 us of power-down first; too early = not taken */
        return;
    }
    if (mode == cur && !ak_mode_is_cont(mode)) {
        /* single / self-test already measuring: the running measurement goes on */
        ak->regs[AK_CNTL1] = v;
        return;
    }
    ak->mode = mode;
    ak->regs[AK_CNTL1] = v;
    switch (mode) {
    case AK_MODE_SINGLE:
    case AK_MODE_SELF_TEST:
        ak->next_meas_ns = t_ns + T_AK_MEAS_NS;
        break;
    case AK_MODE_CONT1:
    case AK_MODE_CONT2:
        /* AK 6.4.3: setting continuous again while continuous starts a new measurement */
        ak->period_ns = (mode == AK_MODE_CONT1) ? T_AK_CONT1_NS : T_AK_CONT2_NS;
        ak->next_meas_ns = t_ns + T_AK_MEAS_NS;
        break;
    default:
        /* fuse ROM, external trigger (no TRG pin here) and prohibited codes: no measurement */
        ak->next_meas_ns = NEVER;
        break;
    }
}

static uint8_t ak_next_ptr(uint8_t p)
{
    /* AK 7.2.3: 0x00..0x0C wraps to 0x00, 0x10..0x12 wraps to 0x10 */
    if (p == 0x0Cu) {
        return 0x00u;
    }
    if (p == AK_ASAZ) {
        return AK_ASAX;
    }
    return (uint8_t)(p + 1u);
}

static uint8_t ak_read_byte(mpu_model_t *m)
{
    ak_t *ak = &m->ak;
    uint8_t p = ak->ptr;
    uint8_t v = 0;

    if (p <= AK_ST1 || p == AK_CNTL1 || p == AK_ASTC) {
        v = ak->regs[p];
    } else if (p >= AK_HXL && p < AK_ST2) {
        /* AK 6.4.3.2: reading a data register starts the read, clears DRDY and DOR */
        v = ak->regs[p];
        ak->regs[AK_ST1] &= (uint8_t)~(AK_ST1_DRDY | AK_ST1_DOR);
        ak->reading = true;
    } else if (p == AK_ST2) {
        /* reading ST2 ends the read and releases the protection */
        v = ak->regs[p];
        ak->regs[AK_ST1] &= (uint8_t)~(AK_ST1_DRDY | AK_ST1_DOR);
        ak->reading = false;
        if (ak->pending) {
            ak->pending = false;
            ak_store(ak, ak->pending_data);
            ak->regs[AK_ST1] |= AK_ST1_DRDY;
            if (ak->pending_dor) {
                ak->regs[AK_ST1] |= AK_ST1_DOR;
            }
        }
    } else if (p >= AK_ASAX && p <= AK_ASAZ) {
        /* AK 8.3.11: fuse ROM readable only in fuse-ROM access mode */
        v = (ak->mode == AK_MODE_FUSE_ROM) ? ak->regs[p] : 0x00u;
    } else {
        v = 0x00u;  /* CNTL2 reads 0 (SRST self-clears), TS1/TS2/I2CDIS, beyond the map */
    }
    ak->ptr = ak_next_ptr(p);
    return v;
}

static void ak_write_byte(mpu_model_t *m, uint8_t v, uint64_t t_ns)
{
    ak_t *ak = &m->ak;
    uint8_t p = ak->ptr;

    switch (p) {
    case AK_CNTL1:
        ak_write_cntl1(m, v, t_ns);
        break;
    case AK_CNTL2:
        if ((v & AK_CNTL2_SRST) != 0u) {
            /* AK 8.3.9: soft reset, every register to its reset value, power-down */
            bool dis = ak->i2c_disabled;
            ak_reset(ak, &m->cfg, t_ns);
            ak->i2c_disabled = dis;
            ak->ptr = p;
        }
        break;
    case AK_ASTC:
        ak->regs[AK_ASTC] = v & AK_ASTC_SELF;
        break;
    case AK_I2CDIS:
        if (v == AK_I2CDIS_CODE) {
            ak->i2c_disabled = true;
        }
        break;
    default:
        break;  /* read-only registers: writes are ignored (AK 7.2.2) */
    }
    ak->ptr = ak_next_ptr(p);
}

/** The AK8963 answers at @p addr7 on the auxiliary bus. */
static bool ak_present_at(const mpu_model_t *m, uint8_t addr7)
{
    return m->cfg.has_mag && addr7 == AK_ADDR7 && !m->ak.i2c_disabled;
}

/* ================================================================== MPU signal path */

static float gyro_bw_hz(const uint8_t *r)
{
    /* RM 4.6 table (HW 1.3) */
    static const float k_bw[8] = { 250.0f, 184.0f, 92.0f, 41.0f, 20.0f, 10.0f, 5.0f, 3600.0f };
    uint8_t fchoice_b = r[R_GYRO_CONFIG] & 0x03u;
    if ((fchoice_b & 0x01u) != 0u) {
        return 8800.0f;
    }
    if (fchoice_b == 0x02u) {
        return 3600.0f;
    }
    return k_bw[r[R_CONFIG] & 0x07u];
}

static float accel_bw_hz(const uint8_t *r)
{
    /* RM 4.8 table, newer revision row (HW 1.3) */
    static const float k_bw[8] = { 218.1f, 218.1f, 99.0f, 44.8f, 21.2f, 10.2f, 5.05f, 420.0f };
    if ((r[R_ACCEL_CONFIG2] & 0x08u) != 0u) {
        return 1046.0f;
    }
    return k_bw[r[R_ACCEL_CONFIG2] & 0x07u];
}

static uint64_t sample_period_ns(const uint8_t *r)
{
    /* RM 4.4 / HW 1.5: SMPLRT_DIV only acts with FCHOICE_B = 00 and DLPF_CFG 1..6 */
    uint8_t dlpf = r[R_CONFIG] & 0x07u;
    if ((r[R_GYRO_CONFIG] & 0x03u) != 0u) {
        return 31250u;  /* 32 kHz */
    }
    if (dlpf == 0u || dlpf == 7u) {
        return 125000u;  /* 8 kHz */
    }
    return (uint64_t)NS_PER_MS * (1u + (uint64_t)r[R_SMPLRT_DIV]);
}

/** Coefficient of each of two cascaded poles placed so the pair is -3 dB at @p bw_hz. */
static float pole_coef(float bw_hz, uint64_t dt_ns)
{
    /* (1 + (f/fp)^2)^2 = 2 at f = bw  =>  fp = bw / sqrt(sqrt(2) - 1) = 1.5538 bw */
    float x = 6.2831853f * 1.5538f * bw_hz * ((float)dt_ns * 1e-9f);
    return 1.0f - expf(-x);
}

static void update_rates(mpu_model_t *m, uint64_t t_ns)
{
    uint64_t period = sample_period_ns(m->regs);
    float bw_g = gyro_bw_hz(m->regs);
    float bw_a = accel_bw_hz(m->regs);

    m->coef_gyro = pole_coef(bw_g, period);
    m->coef_accel = pole_coef(bw_a, period);
    /* noise is specified at ~94 Hz (accel) / 92 Hz (gyro) bandwidth (PS 3.1/3.2): white noise
     * density, so the rms scales with sqrt(bandwidth) */
    m->sigma_accel_g = m->cfg.accel_noise_mps2 / G_MPS2 * sqrtf(bw_a / 94.0f);
    m->sigma_gyro_dps = m->cfg.gyro_noise_dps * sqrtf(bw_g / 92.0f);
    if (period != m->period_ns) {
        m->period_ns = period;
        if (m->clock_running) {
            uint64_t start = (t_ns > m->ready_ns) ? t_ns : m->ready_ns;
            m->next_sample_ns = start + period;
        }
    }
}

static void update_clock(mpu_model_t *m, uint64_t t_ns)
{
    uint8_t p1 = m->regs[R_PWR_MGMT_1];
    bool run = (p1 & PWR1_SLEEP) == 0u && (p1 & PWR1_CLKSEL_MASK) != PWR1_CLKSEL_STOP;
    if (run && !m->clock_running) {
        uint64_t start = (t_ns > m->ready_ns) ? t_ns : m->ready_ns;
        m->next_sample_ns = start + m->period_ns;
    }
    m->clock_running = run;
}

static float lpf_step(float *s1, float *s2, float x, float a)
{
    *s1 += a * (x - *s1);
    *s2 += a * (*s1 - *s2);
    return *s2;
}

static void lpf3_run(lpf3_t *f, const float x[3], float a, float y[3])
{
    uint32_t i;
    if (!f->primed) {
        for (i = 0; i < 3u; i++) {
            f->s1[i] = x[i];
            f->s2[i] = x[i];
        }
        f->primed = true;
    }
    for (i = 0; i < 3u; i++) {
        y[i] = lpf_step(&f->s1[i], &f->s2[i], x[i], a);
    }
}

static void raise_int(mpu_model_t *m, uint8_t bits)
{
    m->regs[R_INT_STATUS] |= bits;
    if ((m->regs[R_INT_ENABLE] & bits) != 0u) {
        m->pulse_end_ns = m->now_ns + T_INT_PULSE_NS;
    }
}

static void latch(mpu_model_t *m)
{
    memcpy(&m->regs[R_ACCEL_XOUT_H], m->shadow, DATA_LEN);
    m->latch_pending = false;
    raise_int(m, INT_RAW_RDY);
}

/* ------------------------------------------------------------------ FIFO (RM 4.17, 4.37) */

static void fifo_clear(mpu_model_t *m)
{
    m->fifo_head = 0;
    m->fifo_count = 0;
    m->fifo_l_latched = false;
}

static void fifo_push(mpu_model_t *m, const uint8_t *src, uint32_t n)
{
    uint32_t i;
    if (m->fifo_count + n > FIFO_SIZE) {
        raise_int(m, INT_FIFO_OFLOW);
        if ((m->regs[R_CONFIG] & CONFIG_FIFO_MODE) != 0u) {
            return;  /* FIFO_MODE = 1: further writes are dropped */
        }
        while (m->fifo_count + n > FIFO_SIZE) {  /* FIFO_MODE = 0: oldest overwritten */
            m->fifo_head = (uint16_t)((m->fifo_head + 1u) % FIFO_SIZE);
            m->fifo_count--;
        }
    }
    for (i = 0; i < n; i++) {
        m->fifo[(m->fifo_head + m->fifo_count) % FIFO_SIZE] = src[i];
        m->fifo_count++;
    }
}

static uint8_t fifo_pop(mpu_model_t *m)
{
    uint8_t v;
    if (m->fifo_count == 0u) {
        return 0xFFu;
    }
    v = m->fifo[m->fifo_head];
    m->fifo_head = (uint16_t)((m->fifo_head + 1u) % FIFO_SIZE);
    m->fifo_count--;
    return v;
}

static void fifo_push_sample(mpu_model_t *m)
{
    /* RM 4.17: written in register order 0x3B..0x60 for every enabled source */
    uint8_t buf[DATA_LEN];
    uint32_t n = 0;
    uint8_t en = m->regs[R_FIFO_EN];
    uint32_t s;
    if ((m->regs[R_USER_CTRL] & USER_FIFO_EN) == 0u) {
        return;
    }
    if ((en & 0x08u) != 0u) {
        memcpy(&buf[n], &m->shadow[0], 6u);
        n += 6u;
    }
    if ((en & 0x80u) != 0u) {
        memcpy(&buf[n], &m->shadow[6], 2u);
        n += 2u;
    }
    for (s = 0; s < 3u; s++) {
        if ((en & (0x40u >> s)) != 0u) {
            memcpy(&buf[n], &m->shadow[8u + 2u * s], 2u);
            n += 2u;
        }
    }
    for (s = 0; s < 4u; s++) {
        bool on = (s < 3u) ? (en & (1u << s)) != 0u
                           : (m->regs[R_I2C_MST_CTRL] & MST_CTRL_SLV3_FIFO) != 0u;
        if (on && m->slv_ext_len[s] > 0u) {
            memcpy(&buf[n], &m->shadow[EXT_OFF + m->slv_ext_off[s]], m->slv_ext_len[s]);
            n += m->slv_ext_len[s];
        }
    }
    if (n > 0u) {
        fifo_push(m, buf, n);
    }
}

/* ------------------------------------------------------------------ internal I2C master */

static void mst_reset(mpu_model_t *m)
{
    m->regs[R_I2C_MST_STATUS] = 0;
    m->mst_count = 0;
    memset(m->slv_ext_off, 0, sizeof m->slv_ext_off);
    memset(m->slv_ext_len, 0, sizeof m->slv_ext_len);
}

/** One sample period of the aux master (RM 4.11-4.20, HW 1.4): SLV0..3 in order, then SLV4. */
static void mst_tick(mpu_model_t *m, uint64_t t_ns)
{
    uint8_t *r = m->regs;
    uint8_t dly = r[R_I2C_SLV4_CTRL] & SLV4_CTRL_DLY_MASK;
    bool dly_turn = (m->mst_count % (1u + (uint32_t)dly)) == 0u;
    uint8_t ext = 0;
    uint32_t n;

    m->mst_count++;
    for (n = 0; n < 4u; n++) {
        uint8_t addr = r[R_I2C_SLV0_ADDR + 3u * n];
        uint8_t reg = r[R_I2C_SLV0_ADDR + 3u * n + 1u];
        uint8_t ctrl = r[R_I2C_SLV0_ADDR + 3u * n + 2u];
        uint8_t len = ctrl & SLV_CTRL_LEN_MASK;
        bool rd = (addr & SLV_ADDR_RNW) != 0u;
        uint8_t off = ext;

        m->slv_ext_len[n] = 0;
        if ((ctrl & SLV_CTRL_EN) == 0u || len == 0u) {
            continue;
        }
        if (rd) {
            /* each enabled reading slave owns the next LEN bytes of EXT_SENS_DATA */
            if (len > EXT_LEN - ext) {
                len = (uint8_t)(EXT_LEN - ext);
            }
            m->slv_ext_off[n] = off;
            m->slv_ext_len[n] = len;
            ext = (uint8_t)(ext + len);
        }
        if ((r[R_I2C_MST_DELAY_CTRL] & (1u << n)) != 0u && !dly_turn) {
            continue;  /* rate reduction: accessed every 1 + I2C_MST_DLY samples */
        }
        if (!ak_present_at(m, addr & 0x7Fu)) {
            r[R_I2C_MST_STATUS] |= (uint8_t)(1u << n);  /* SLVn_NACK, data not updated */
            continue;
        }
        if (rd) {
            uint8_t buf[15];
            uint8_t i;
            uint8_t par = (ctrl & SLV_CTRL_GRP) != 0u ? 1u : 0u;
            if ((ctrl & SLV_CTRL_REG_DIS) == 0u) {
                m->ak.ptr = reg;
            }
            for (i = 0; i < len; i++) {
                buf[i] = ak_read_byte(m);
            }
            if ((ctrl & SLV_CTRL_BYTE_SW) != 0u) {
                /* GRP = 0: words start at even slave registers, GRP = 1: at odd ones;
                 * a lone first or last byte is not swapped (RM 4.13) */
                i = 0;
                while (i + 1u < len) {
                    if ((uint8_t)((reg + i) & 1u) == par) {
                        uint8_t tmp = buf[i];
                        buf[i] = buf[i + 1u];
                        buf[i + 1u] = tmp;
                        i = (uint8_t)(i + 2u);
                    } else {
                        i++;
                    }
                }
            }
            memcpy(&m->shadow[EXT_OFF + off], buf, len);
        } else {
            uint8_t dout = r[R_I2C_SLV0_DO + n];
            if ((ctrl & SLV_CTRL_REG_DIS) != 0u) {
                m->ak.ptr = dout;  /* only one byte goes out: the AK takes it as its pointer */
            } else {
                m->ak.ptr = reg;
                ak_write_byte(m, dout, t_ns);
            }
        }
    }

    if ((r[R_I2C_SLV4_CTRL] & SLV4_CTRL_EN) != 0u
        && ((r[R_I2C_MST_DELAY_CTRL] & DELAY_CTRL_SLV4) == 0u || dly_turn)) {
        uint8_t addr = r[R_I2C_SLV4_ADDR];
        uint8_t ctrl = r[R_I2C_SLV4_CTRL];
        if (!ak_present_at(m, addr & 0x7Fu)) {
            /* the transfer ended (DONE) with a NACK */
            r[R_I2C_MST_STATUS] |= MST_STATUS_SLV4_NACK | MST_STATUS_SLV4_DONE;
        } else {
            if ((addr & SLV_ADDR_RNW) != 0u) {
                if ((ctrl & SLV4_CTRL_REG_DIS) == 0u) {
                    m->ak.ptr = r[R_I2C_SLV4_REG];
                }
                r[R_I2C_SLV4_DI] = ak_read_byte(m);
            } else if ((ctrl & SLV4_CTRL_REG_DIS) != 0u) {
                m->ak.ptr = r[R_I2C_SLV4_DO];
            } else {
                m->ak.ptr = r[R_I2C_SLV4_REG];
                ak_write_byte(m, r[R_I2C_SLV4_DO], t_ns);
            }
            r[R_I2C_MST_STATUS] |= MST_STATUS_SLV4_DONE;
        }
        r[R_I2C_SLV4_CTRL] &= (uint8_t)~SLV4_CTRL_EN;  /* one-shot: EN self-clears */
    }
}

/* ------------------------------------------------------------------ sample tick */

static void sample_tick(mpu_model_t *m, uint64_t t_ns)
{
    static const uint8_t k_sync_lsb[8] = { 0, 7, 9, 11, 13, 1, 3, 5 };  /* RM 4.5 EXT_SYNC_SET */
    const mpu_model_config_t *c = &m->cfg;
    uint8_t *r = m->regs;
    uint8_t p2 = r[R_PWR_MGMT_2];
    uint8_t afs = (r[R_ACCEL_CONFIG] >> 3) & 0x03u;
    uint8_t gfs = (r[R_GYRO_CONFIG] >> 3) & 0x03u;
    float lsb_g = 16384.0f / (float)(1u << afs);          /* PS 3.2 */
    float lsb_w = 131.0f / (float)(1u << gfs);            /* PS 3.1: 131/65.5/32.75/16.375 */
    mpu_truth_t tr;
    float x[3];
    float y[3];
    uint32_t i;
    uint8_t sync;

    m->next_sample_ns = t_ns + m->period_ns;
    if (m->stuck) {
        return;
    }
    if (gfs == 2u) {
        lsb_w = 32.8f;  /* PS 3.1 rounds these two ranges to 32.8 and 16.4 LSB/dps */
    } else if (gfs == 3u) {
        lsb_w = 16.4f;
    }
    memset(&tr, 0, sizeof tr);
    tr.temp_c = TEMP_ROOM_C;
    if (m->truth != NULL) {
        m->truth(m->truth_ctx, t_ns, &tr);
    }

    /* accelerometer: a = M a_true + bias, in g, filtered, noise, self-test, user offset */
    for (i = 0; i < 3u; i++) {
        const float *row = c->accel_m[i];
        x[i] = (row[0] * tr.accel_mps2[0] + row[1] * tr.accel_mps2[1]
                + row[2] * tr.accel_mps2[2] + c->accel_bias_mps2[i]) / G_MPS2;
    }
    lpf3_run(&m->lpf_accel, x, m->coef_accel, y);
    for (i = 0; i < 3u; i++) {
        /* XA_OFFSET: 15-bit, 0.98 mg/LSB (1/1024 g), relative to the factory trim */
        int32_t reg = (int32_t)get_be16(&r[R_XA_OFFSET_H + 3u * i]);
        int32_t offs = (reg - (reg & 1)) / 2;
        float v = y[i];
        if (m->sigma_accel_g > 0.0f) {
            v += m->sigma_accel_g * model_gauss(m);
        }
        if ((r[R_ACCEL_CONFIG] & (0x80u >> i)) != 0u) {
            v += m->st_accel_g[i];
        }
        v = v * lsb_g + (float)(offs - k_accel_trim[i]) * lsb_g / 1024.0f;
        if ((p2 & (0x20u >> i)) == 0u) {
            put_be16(&m->shadow[2u * i], sat_round(v, -32768, 32767));
        }
    }

    /* temperature (same filter as the gyro path, RM 4.6) */
    if (!m->lpf_temp_primed) {
        m->lpf_temp_s1 = tr.temp_c;
        m->lpf_temp_s2 = tr.temp_c;
        m->lpf_temp_primed = true;
    }
    {
        float tc = lpf_step(&m->lpf_temp_s1, &m->lpf_temp_s2, tr.temp_c, m->coef_gyro);
        if ((r[R_PWR_MGMT_1] & PWR1_PD_PTAT) == 0u) {
            put_be16(&m->shadow[6], sat_round((tc - TEMP_ROOM_C) * TEMP_LSB_PER_C,
                                              -32768, 32767));
        }
    }

    /* gyroscope: w = diag(scale) w_true + bias, filtered, noise, self-test, user offset */
    for (i = 0; i < 3u; i++) {
        x[i] = c->gyro_scale[i] * tr.gyro_dps[i] + c->gyro_bias_dps[i];
    }
    lpf3_run(&m->lpf_gyro, x, m->coef_gyro, y);
    for (i = 0; i < 3u; i++) {
        /* XG_OFFSET_USR: OffsetLSB = X_OFFS_USR * 4 / 2^FS_SEL, added to the output (RM 4.x) */
        int32_t offs = (int32_t)get_be16(&r[R_XG_OFFSET_H + 2u * i]);
        float v = y[i];
        if (m->sigma_gyro_dps > 0.0f) {
            v += m->sigma_gyro_dps * model_gauss(m);
        }
        if ((r[R_GYRO_CONFIG] & (0x80u >> i)) != 0u) {
            v += m->st_gyro_dps[i];
        }
        v = v * lsb_w + (float)offs * 4.0f / (float)(1u << gfs);
        if ((p2 & (0x04u >> i)) == 0u) {
            put_be16(&m->shadow[8u + 2u * i], sat_round(v, -32768, 32767));
        }
    }

    if ((r[R_USER_CTRL] & USER_I2C_MST_EN) != 0u) {
        mst_tick(m, t_ns);
    }

    /* FSYNC is not driven (tied low on breakouts): its bit replaces the chosen LSB */
    sync = (r[R_CONFIG] >> 3) & 0x07u;
    if (sync != 0u) {
        m->shadow[k_sync_lsb[sync]] &= 0xFEu;
    }

    fifo_push_sample(m);
    if (m->read_active) {
        m->latch_pending = true;  /* no update mid-burst: copied at the end of the read */
    } else {
        latch(m);
    }
}

/* ================================================================== reset and registers */

static void lpf_reset_all(mpu_model_t *m)
{
    m->lpf_accel.primed = false;
    m->lpf_gyro.primed = false;
    m->lpf_temp_primed = false;
}

static void mpu_reset(mpu_model_t *m, uint64_t t_ns, uint64_t busy_ns)
{
    uint32_t i;
    memset(m->regs, 0, sizeof m->regs);
    memset(m->shadow, 0, sizeof m->shadow);
    m->regs[R_PWR_MGMT_1] = 0x01u;                 /* RM 3: reset value */
    m->regs[R_WHO_AM_I] = m->cfg.who_am_i;
    for (i = 0; i < 3u; i++) {
        uint16_t u = (uint16_t)((uint32_t)(int32_t)k_accel_trim[i] << 1);
        m->regs[R_SELF_TEST_X_GYRO + i] = k_st_gyro_code[i];
        m->regs[R_SELF_TEST_X_ACCEL + i] = k_st_accel_code[i];
        m->regs[R_XA_OFFSET_H + 3u * i] = (uint8_t)(u >> 8);
        m->regs[R_XA_OFFSET_H + 3u * i + 1u] = (uint8_t)(u & 0xFEu);
    }
    m->latch_pending = false;
    m->read_active = false;
    m->ptr = 0;
    m->i2c_if_dis = false;
    m->pulse_end_ns = 0;
    fifo_clear(m);
    mst_reset(m);
    lpf_reset_all(m);
    m->ready_ns = t_ns + busy_ns;
    m->clock_running = true;
    m->period_ns = 0;
    update_rates(m, t_ns);
    m->next_sample_ns = m->ready_ns + m->period_ns;
}

static bool reg_writable(uint8_t reg)
{
    /* RM 3 register table: read-only and reserved addresses ignore writes */
    if (reg <= 0x02u || (reg >= 0x0Du && reg <= 0x0Fu) || (reg >= 0x13u && reg <= 0x1Fu)) {
        return true;
    }
    if ((reg >= 0x23u && reg <= 0x34u) || reg == R_INT_PIN_CFG || reg == R_INT_ENABLE) {
        return true;
    }
    if ((reg >= R_I2C_SLV0_DO && reg <= 0x71u) || reg == R_FIFO_R_W) {
        return true;  /* 0x6D..0x71: DMP bank/memory registers, kept as plain storage */
    }
    return reg == 0x77u || reg == 0x78u || reg == 0x7Au || reg == 0x7Bu || reg == 0x7Du
           || reg == 0x7Eu;
}

static void mpu_reg_write(mpu_model_t *m, uint8_t reg, uint8_t v, uint64_t t_ns)
{
    uint8_t *r = m->regs;
    if (!reg_writable(reg)) {
        return;
    }
    switch (reg) {
    case R_PWR_MGMT_1:
        if ((v & PWR1_H_RESET) != 0u) {
            /* RM 4.30: resets the internal registers to their defaults, self-clears; the
             * AK8963 is a separate die and keeps its state (HW P1) */
            mpu_reset(m, t_ns, T_HRESET_NS);
            return;
        }
        r[reg] = v;
        update_clock(m, t_ns);
        break;
    case R_USER_CTRL:
        if ((v & USER_I2C_IF_DIS) != 0u) {
            m->i2c_if_dis = true;  /* RM 4.29: SPI only from now on: the I2C slave goes deaf */
        }
        if ((v & USER_FIFO_RST) != 0u) {
            fifo_clear(m);
        }
        if ((v & USER_I2C_MST_RST) != 0u) {
            mst_reset(m);
        }
        if ((v & USER_SIG_COND_RST) != 0u) {
            /* RM 4.29: resets all signal paths and clears the sensor registers */
            memset(&r[R_ACCEL_XOUT_H], 0, EXT_OFF);
            memset(m->shadow, 0, EXT_OFF);
            lpf_reset_all(m);
        }
        r[reg] = (uint8_t)(v & ~USER_SELF_CLEARING);
        break;
    case R_SIGNAL_PATH_RESET:
        /* RM 4.28: digital path resets; data registers are kept */
        if ((v & 0x04u) != 0u) {
            m->lpf_gyro.primed = false;
        }
        if ((v & 0x02u) != 0u) {
            m->lpf_accel.primed = false;
        }
        if ((v & 0x01u) != 0u) {
            m->lpf_temp_primed = false;
        }
        r[reg] = 0;
        break;
    case R_SMPLRT_DIV:
    case R_CONFIG:
    case R_GYRO_CONFIG:
    case R_ACCEL_CONFIG2:
        r[reg] = v;
        update_rates(m, t_ns);
        break;
    case R_FIFO_R_W:
        fifo_push(m, &v, 1u);
        break;
    case 0x78u:
    case 0x7Bu:
    case 0x7Eu:
        r[reg] = (uint8_t)((v & 0xFEu) | (r[reg] & 0x01u));  /* bit 0 reserved */
        break;
    default:
        r[reg] = v;
        break;
    }
}

static uint8_t mpu_reg_read(mpu_model_t *m, uint8_t reg)
{
    uint8_t *r = m->regs;
    uint8_t v;
    switch (reg) {
    case R_INT_STATUS:
        v = r[reg];
        if ((r[R_INT_PIN_CFG] & INT_PIN_ANYRD_2CLR) == 0u) {
            r[reg] = 0;  /* RM 4.22: cleared by reading INT_STATUS */
        }
        break;
    case R_I2C_MST_STATUS:
        v = r[reg];
        r[reg] = 0;  /* read to clear (HW 1.2) */
        break;
    case R_FIFO_COUNTH:
        v = (uint8_t)((m->fifo_count >> 8) & 0x1Fu);
        m->fifo_l = (uint8_t)(m->fifo_count & 0xFFu);  /* reading H latches L too */
        m->fifo_l_latched = true;
        break;
    case R_FIFO_COUNTL:
        v = m->fifo_l_latched ? m->fifo_l : (uint8_t)(m->fifo_count & 0xFFu);
        m->fifo_l_latched = false;
        break;
    case R_FIFO_R_W:
        v = fifo_pop(m);
        break;
    default:
        v = r[reg];
        break;
    }
    if ((r[R_INT_PIN_CFG] & INT_PIN_ANYRD_2CLR) != 0u) {
        r[R_INT_STATUS] = 0;  /* RM 4.21: any read operation clears INT_STATUS */
    }
    return v;
}

/* ================================================================== public API */

mpu_model_t *mpu_model_new(const mpu_model_config_t *cfg, mpu_truth_fn truth, void *truth_ctx)
{
    mpu_model_t *m = calloc(1u, sizeof *m);
    uint32_t i;
    if (m == NULL) {
        return NULL;
    }
    if (cfg != NULL) {
        m->cfg = *cfg;
    } else {
        mpu_model_config_ideal(&m->cfg);
    }
    m->truth = truth;
    m->truth_ctx = truth_ctx;
    m->rng = ((uint64_t)m->cfg.seed << 32) ^ 0x6E6F697365ull;
    m->nack_after = -1;
    for (i = 0; i < 3u; i++) {
        /* AN-MPU-9250A-03: ST_OTP = 2620 * 1.01^(code - 1) LSB at 250 dps / 2 g */
        m->st_gyro_dps[i] = 2620.0f * powf(1.01f, (float)k_st_gyro_code[i] - 1.0f) / 131.0f;
        m->st_accel_g[i] = 2620.0f * powf(1.01f, (float)k_st_accel_code[i] - 1.0f) / 16384.0f;
    }
    mpu_model_power_on(m, 0);
    return m;
}

void mpu_model_free(mpu_model_t *m)
{
    free(m);
}

void mpu_model_power_on(mpu_model_t *m, uint64_t t_ns)
{
    m->now_ns = t_ns;
    m->bus_target = BUS_NONE;
    m->bus_read = false;
    m->bus_nbytes = 0;
    mpu_reset(m, t_ns, T_STARTUP_NS);
    ak_reset(&m->ak, &m->cfg, t_ns);
}

void mpu_model_advance(mpu_model_t *m, uint64_t t_ns)
{
    if (t_ns < m->now_ns) {
        return;  /* time never runs backwards */
    }
    for (;;) {
        uint64_t ts = m->clock_running ? m->next_sample_ns : NEVER;
        uint64_t ta = m->ak.next_meas_ns;
        if (ts > t_ns && ta > t_ns) {
            break;
        }
        if (ta <= ts) {
            m->now_ns = ta;
            ak_complete(m, ta);
        } else {
            m->now_ns = ts;
            sample_tick(m, ts);
        }
    }
    m->now_ns = t_ns;
}

uint64_t mpu_model_next_event_ns(const mpu_model_t *m)
{
    uint64_t t = m->ak.next_meas_ns;
    if (m->clock_running && m->next_sample_ns < t) {
        t = m->next_sample_ns;
    }
    if (m->pulse_end_ns > m->now_ns && m->pulse_end_ns < t) {
        t = m->pulse_end_ns;
    }
    return t;
}

bool mpu_model_int_level(const mpu_model_t *m)
{
    uint8_t cfg = m->regs[R_INT_PIN_CFG];
    bool active;
    if ((cfg & INT_PIN_LATCH_EN) != 0u) {
        active = (m->regs[R_INT_STATUS] & m->regs[R_INT_ENABLE] & INT_SOURCES) != 0u;
    } else {
        active = m->now_ns < m->pulse_end_ns;
    }
    return ((cfg & INT_PIN_ACTL) != 0u) ? !active : active;
}

/* ------------------------------------------------------------------ I2C slave */

static bool mpu_ready(const mpu_model_t *m)
{
    return m->now_ns >= m->ready_ns && !m->i2c_if_dis;
}

/** Fault injection: @return false if this byte must be NACKed. */
static bool nack_consume(mpu_model_t *m)
{
    if (m->nack_after < 0) {
        return true;
    }
    if (m->nack_after == 0) {
        return false;
    }
    m->nack_after--;
    return true;
}

/** End of a transfer (STOP or repeated START): release the deferred sample latch. */
static void bus_end(mpu_model_t *m)
{
    if (m->read_active) {
        m->read_active = false;
        if (m->latch_pending) {
            latch(m);
        }
    }
    m->bus_target = BUS_NONE;
    m->bus_nbytes = 0;
}

bool mpu_model_i2c_start(mpu_model_t *m, uint8_t addr7, bool read, uint64_t t_ns)
{
    uint8_t target = BUS_NONE;
    mpu_model_advance(m, t_ns);
    bus_end(m);
    if (m->absent) {
        return false;
    }
    if (addr7 == MPU_ADDR7 && mpu_ready(m)) {
        target = BUS_MPU;
    } else if (addr7 == AK_ADDR7 && mpu_ready(m) && ak_present_at(m, addr7)
               && (m->regs[R_INT_PIN_CFG] & INT_PIN_BYPASS_EN) != 0u
               && (m->regs[R_USER_CTRL] & USER_I2C_MST_EN) == 0u) {
        /* PS 4.11 / HW P2: the aux bus joins the host bus only in bypass with the master off */
        target = BUS_AK;
    }
    if (target == BUS_NONE || !nack_consume(m)) {
        return false;
    }
    m->bus_target = target;
    m->bus_read = read;
    m->bus_nbytes = 0;
    m->read_active = (target == BUS_MPU) && read;
    return true;
}

bool mpu_model_i2c_write(mpu_model_t *m, uint8_t byte, uint64_t t_ns)
{
    mpu_model_advance(m, t_ns);
    if (m->bus_target == BUS_NONE || m->bus_read || !mpu_ready(m) || !nack_consume(m)) {
        return false;
    }
    if (m->bus_target == BUS_MPU) {
        if (m->bus_nbytes == 0u) {
            m->ptr = byte & 0x7Fu;
        } else {
            uint8_t reg = m->ptr;
            if (reg != R_FIFO_R_W) {
                m->ptr = (uint8_t)((reg + 1u) & 0x7Fu);
            }
            mpu_reg_write(m, reg, byte, t_ns);
        }
    } else {
        if (m->bus_nbytes == 0u) {
            m->ak.ptr = byte;
        } else {
            ak_write_byte(m, byte, t_ns);
        }
    }
    m->bus_nbytes++;
    return true;
}

uint8_t mpu_model_i2c_read(mpu_model_t *m, uint64_t t_ns)
{
    uint8_t v;
    mpu_model_advance(m, t_ns);
    if (m->bus_target == BUS_NONE || !mpu_ready(m) || !nack_consume(m)) {
        return 0xFFu;  /* nobody drives SDA: the pull-ups read as ones */
    }
    if (m->bus_target == BUS_MPU) {
        uint8_t reg = m->ptr;
        v = mpu_reg_read(m, reg);
        if (reg != R_FIFO_R_W) {
            m->ptr = (uint8_t)((reg + 1u) & 0x7Fu);  /* FIFO_R_W bursts stay on the FIFO */
        }
    } else {
        v = ak_read_byte(m);
    }
    m->bus_nbytes++;
    return v;
}

void mpu_model_i2c_stop(mpu_model_t *m, uint64_t t_ns)
{
    mpu_model_advance(m, t_ns);
    bus_end(m);
}

/* ------------------------------------------------------------------ faults and observation */

void mpu_model_set_absent(mpu_model_t *m, bool absent)
{
    m->absent = absent;
}

void mpu_model_nack_after(mpu_model_t *m, int32_t n)
{
    m->nack_after = (n < 0) ? -1 : n;
}

void mpu_model_set_stuck(mpu_model_t *m, bool stuck)
{
    m->stuck = stuck;
}

void mpu_model_set_mag_frozen(mpu_model_t *m, bool frozen)
{
    m->mag_frozen = frozen;
}

uint8_t mpu_model_peek(const mpu_model_t *m, uint8_t reg)
{
    return m->regs[reg & 0x7Fu];
}

uint8_t mpu_model_ak_peek(const mpu_model_t *m, uint8_t reg)
{
    return (reg < AK_NREGS) ? m->ak.regs[reg] : 0u;
}
