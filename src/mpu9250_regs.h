/**
 * @file mpu9250_regs.h
 * @brief MPU9250 and AK8963 register addresses and fields (RM-MPU-9250A-00 section 3,
 * AK8963 MS1356-E-02 section 8.3; summarised in HARDWARE.md sections 1-3).
 */
#ifndef MPU9250_REGS_H
#define MPU9250_REGS_H

#define MPU9250_REG_SMPLRT_DIV      0x19u
#define MPU9250_REG_CONFIG          0x1Au
#define MPU9250_REG_GYRO_CONFIG     0x1Bu
#define MPU9250_REG_ACCEL_CONFIG    0x1Cu
#define MPU9250_REG_ACCEL_CONFIG2   0x1Du
#define MPU9250_REG_FIFO_EN         0x23u
#define MPU9250_REG_I2C_MST_CTRL    0x24u
#define MPU9250_REG_I2C_SLV0_ADDR   0x25u
#define MPU9250_REG_I2C_SLV0_REG    0x26u
#define MPU9250_REG_I2C_SLV0_CTRL   0x27u
#define MPU9250_REG_INT_PIN_CFG     0x37u
#define MPU9250_REG_INT_ENABLE      0x38u
#define MPU9250_REG_INT_STATUS      0x3Au
#define MPU9250_REG_ACCEL_XOUT_H    0x3Bu
#define MPU9250_REG_EXT_SENS_DATA_00 0x49u
#define MPU9250_REG_USER_CTRL       0x6Au
#define MPU9250_REG_PWR_MGMT_1      0x6Bu
#define MPU9250_REG_PWR_MGMT_2      0x6Cu
#define MPU9250_REG_WHO_AM_I        0x75u

#define MPU9250_PWR_MGMT_1_H_RESET  0x80u  /* RM 4.30: self-clearing device reset */
#define MPU9250_PWR_MGMT_1_CLK_PLL  0x01u  /* auto-select the gyro PLL when ready */
#define MPU9250_INT_PIN_CFG_BYPASS  0x02u  /* RM 4.22: aux pins joined to the host bus */
#define MPU9250_INT_ENABLE_RAW_RDY  0x01u
#define MPU9250_INT_STATUS_RAW_RDY  0x01u
#define MPU9250_USER_CTRL_I2C_MST_EN 0x20u
#define MPU9250_USER_CTRL_FIFO_EN   0x40u
#define MPU9250_USER_CTRL_FIFO_RST  0x04u  /* self-clearing */
#define MPU9250_CONFIG_FIFO_MODE    0x40u  /* RM 4.3: a full FIFO drops new samples */
#define MPU9250_FIFO_EN_ACCEL_GYRO  0x78u  /* RM 4.9: GYRO_X, GYRO_Y, GYRO_Z, ACCEL */
#define MPU9250_I2C_MST_CLK_400KHZ  0x0Du  /* HARDWARE.md 1.4: divider 20 of 8 MHz */
#define MPU9250_I2C_MST_WAIT_FOR_ES 0x40u  /* data-ready waits for EXT_SENS_DATA */
#define MPU9250_I2C_SLV_READ        0x80u  /* I2C_SLVn_ADDR bit 7: RNW */
#define MPU9250_I2C_SLV_EN          0x80u  /* I2C_SLVn_CTRL bit 7 */
#define MPU9250_GYRO_FS_SHIFT       3u
#define MPU9250_ACCEL_FS_SHIFT      3u

#define MPU9250_WHO_MPU9250         0x71u
#define MPU9250_WHO_MPU9255         0x73u
#define MPU9250_WHO_MPU6500         0x70u

#define AK8963_ADDR                 0x0Cu
#define AK8963_REG_WIA              0x00u
#define AK8963_REG_ST1              0x02u
#define AK8963_REG_CNTL1            0x0Au
#define AK8963_REG_CNTL2            0x0Bu
#define AK8963_REG_ASAX             0x10u
#define AK8963_WIA_VALUE            0x48u
#define AK8963_ST1_DRDY             0x01u
#define AK8963_ST2_HOFL             0x08u  /* pitfall P6: HOFL is 0x08, not 0x80 */
#define AK8963_CNTL1_POWER_DOWN     0x00u
#define AK8963_CNTL1_FUSE_ROM       0x0Fu
#define AK8963_CNTL1_16BIT_CONT2    0x16u  /* BIT = 16-bit, MODE = continuous 2 (100 Hz) */
#define AK8963_CNTL2_SRST           0x01u

#endif /* MPU9250_REGS_H */
