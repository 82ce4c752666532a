/**
 * @file mpu9250_part.h
 * @brief simavr glue for the MPU9250 model: TWI messages in and out, INT on a GPIO pin,
 * cycle timers for the sample clock. Shape of simavr's parts: init, then attach.
 */
#ifndef MPU9250_PART_H
#define MPU9250_PART_H

#include <simavr/sim_avr.h>
#include <simavr/sim_irq.h>
#include "mpu9250_model.h"

typedef struct mpu9250_part {
    struct avr_t *avr;
    mpu_model_t *model;
    avr_irq_t *irq;          /**< [0] TWI input from the master, [1] TWI output to the master */
    avr_irq_t *int_pin;      /**< the AVR pin the INT line drives (NULL = not wired) */
    bool selected;           /**< this part ACKed the current START */
    bool int_level;
} mpu9250_part_t;

/** @brief Build the part around an existing model. */
void mpu9250_part_init(struct avr_t *avr, mpu9250_part_t *p, mpu_model_t *model);

/**
 * @brief Connect the part to a bus and, if @p int_wired, drive PD2 with the INT line.
 * @param bus_out irq that carries master-to-slave messages (TWI 0's TWI_IRQ_OUTPUT, or the
 *                harness's bus hub, which adds fault injection between master and slaves)
 * @param bus_in  irq that slave replies (ACK, read data) are raised into (TWI_IRQ_INPUT or hub)
 */
void mpu9250_part_attach(mpu9250_part_t *p, avr_irq_t *bus_out, avr_irq_t *bus_in,
                         bool int_wired);

/**
 * @brief After the model was reset from outside (mpu_model_power_on: the chip unplugged or
 * plugged back in): forget the transfer it was in, drive INT to its new level, re-arm the
 * sample clock.
 */
void mpu9250_part_sync(mpu9250_part_t *p);

/** @brief Simulated time of the avr in ns (cycle * 1e9 / frequency). */
uint64_t mpu9250_part_time_ns(const struct avr_t *avr);

#endif /* MPU9250_PART_H */
