/**
 * @file i2c_bus.c
 * @brief Register helpers over the abstract bus.
 */
#include "i2c_bus.h"

status_t i2c_reg_write(const i2c_bus_t *bus, uint8_t addr, uint8_t reg, uint8_t value)
{
    const uint8_t buf[2] = { reg, value };
    return bus->transfer(bus->ctx, addr, buf, 2u, 0, 0u);
}

/* Out of line: set-up reads at three places, each call is cheaper than the transfer's six
 * arguments. */
NOINLINE status_t i2c_reg_read(const i2c_bus_t *bus, uint8_t addr, uint8_t reg, uint8_t *out,
                               uint8_t len)
{
    SAVE_RUN("r15");
    return bus->transfer(bus->ctx, addr, &reg, 1u, out, len);
}
