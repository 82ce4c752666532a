/**
 * @file twi.h
 * @brief Interrupt-driven TWI (I2C) master for the ATmega328P at 400 kHz.
 *
 * One transfer = START, SLA+W, write bytes, [repeated START, SLA+R, read bytes], STOP, run by
 * TWI_vect so the CPU is free while bytes move. Every wait has a bound; every error path sends
 * STOP. The caller's buffers must stay valid until the transfer has finished.
 */
#ifndef TWI_H
#define TWI_H

#include <stdbool.h>
#include <stdint.h>
#include "status.h"

/** @brief Enable the TWI at 400 kHz (TWBR = 12, prescaler 1) with its interrupt. */
void twi_init(void);

/**
 * @brief Start a transfer in the background.
 * @param addr 7-bit address; wlen + rlen > 0, and a buffer for each length that is not 0
 *        (not checked: the callers' transfers are fixed)
 * @return STATUS_OK when started, STATUS_BUSY if one is running, STATUS_BUS when the previous
 *         STOP did not complete within 100 us (a slave holding SCL; the TWI is reset).
 */
status_t twi_start(uint8_t addr, const uint8_t *wdata, uint8_t wlen, uint8_t *rdata,
                   uint8_t rlen) WARN_UNUSED;

/** @brief True while a background transfer is running. */
bool twi_is_busy(void);

/**
 * @brief Result of the last finished transfer.
 * @return STATUS_OK, STATUS_NACK (address or data), STATUS_BUS (bus error, arbitration lost).
 */
status_t twi_result(void);

/**
 * @brief Wait (bounded by the byte count plus a margin) for the running transfer.
 * On time-out the TWI is reset and STATUS_TIMEOUT returned.
 */
status_t twi_wait(void) WARN_UNUSED;

/** @brief Blocking transfer with the i2c_bus_t signature (ctx unused). */
status_t twi_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                      uint8_t *rdata, uint8_t rlen) WARN_UNUSED;

/**
 * @brief Bus clear (UM10204 3.1.16): TWI off, clock SCL up to 9 times at <= 100 kHz until
 * SDA is released, generate a STOP, then twi_init() again. Lines are driven open-drain
 * (DDR only, PORT = 0), never high.
 * @return STATUS_OK when SDA is high afterwards, STATUS_BUS when it stays low.
 */
status_t twi_recover(void) WARN_UNUSED;

#endif /* TWI_H */
