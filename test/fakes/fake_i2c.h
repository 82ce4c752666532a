/**
 * @file fake_i2c.h
 * @brief Register-file I2C fake for driver tests: devices are 256-byte register files with
 * auto-increment; faults: absent device, NACK after n bytes, a time-out, a log of transfers.
 */
#ifndef FAKE_I2C_H
#define FAKE_I2C_H

#include <stdbool.h>
#include <stdint.h>
#include "i2c_bus.h"

#define FAKE_I2C_DEVICES 4
#define FAKE_I2C_LOG 512

typedef struct {
    uint8_t addr;
    bool present;
    uint8_t regs[256];
    uint8_t ptr;
} fake_i2c_dev_t;

typedef struct {
    uint8_t addr;
    uint8_t wlen;
    uint8_t rlen;
    uint8_t wdata[8];   /* first bytes written */
} fake_i2c_xfer_t;

typedef struct {
    fake_i2c_dev_t dev[FAKE_I2C_DEVICES];
    uint8_t ndev;
    int32_t nack_after;        /**< bytes (address bytes included) before a NACK; -1 = off */
    status_t fail_with;        /**< status returned for the injected failure */
    uint32_t delay_total_ms;   /**< sum of delay_ms calls */
    uint32_t bus_bytes;        /**< bytes on the bus, address bytes included */
    uint16_t recoveries;       /**< calls of bus.recover */
    uint16_t nlog;
    fake_i2c_xfer_t log[FAKE_I2C_LOG];
    i2c_bus_t bus;
} fake_i2c_t;

void fake_i2c_init(fake_i2c_t *f);
/** @brief Add a device and return its register file. */
fake_i2c_dev_t *fake_i2c_add(fake_i2c_t *f, uint8_t addr);
fake_i2c_dev_t *fake_i2c_find(fake_i2c_t *f, uint8_t addr);
/** @brief Last value written to register @p reg of @p addr, by scanning the log; -1 if none. */
int16_t fake_i2c_last_write(const fake_i2c_t *f, uint8_t addr, uint8_t reg);

#endif /* FAKE_I2C_H */
