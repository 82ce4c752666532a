/**
 * @file i2c_bus.h
 * @brief Abstract I2C master bus, passed into drivers as a context.
 *
 * The same driver runs on the ATmega328P TWI (firmware/twi.c), on the register-file fake of the
 * host tests (test/fakes/fake_i2c.c) and, through the firmware, on the simulated board.
 */
#ifndef I2C_BUS_H
#define I2C_BUS_H

#include <stdint.h>
#include "status.h"

typedef struct i2c_bus {
    /**
     * @brief Write @p wlen bytes, then (if @p rlen > 0) repeated START and read @p rlen bytes.
     * @param ctx  the bus's own context
     * @param addr 7-bit slave address
     * @return STATUS_OK, or STATUS_NACK / STATUS_TIMEOUT / STATUS_BUS; a STOP is always sent.
     */
    status_t (*transfer)(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                         uint8_t *rdata, uint8_t rlen);
    /** @brief Busy-wait at least @p ms milliseconds (device reset and start-up times). */
    void (*delay_ms)(void *ctx, uint16_t ms);
    /**
     * @brief Clear a stuck bus (clock SCL until SDA is released, STOP, re-init); may be NULL.
     * Drivers call it after STATUS_BUS or STATUS_TIMEOUT before they try again.
     */
    status_t (*recover)(void *ctx);
    void *ctx;
} i2c_bus_t;

/** @brief Write one register. */
status_t i2c_reg_write(const i2c_bus_t *bus, uint8_t addr, uint8_t reg, uint8_t value) WARN_UNUSED;

/** @brief Read @p len consecutive registers starting at @p reg. */
status_t i2c_reg_read(const i2c_bus_t *bus, uint8_t addr, uint8_t reg, uint8_t *out,
                      uint8_t len) WARN_UNUSED;

#endif /* I2C_BUS_H */
