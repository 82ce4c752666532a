/**
 * @file fault.h
 * @brief Which device is in fault and why, and the `@fault` events that say so (PROTOCOL.md):
 * `@fault <i2c|imu|mag|oled> <reason>` when a fault starts, `@fault clear <device>` when it
 * is over. The detectors are elsewhere (the bus and reader in firmware/main.c, the data checks
 * in app.c); this keeps one reason per device, so a fault is reported once however often it is
 * seen, and only the detector of that reason ends it.
 */
#ifndef FAULT_H
#define FAULT_H

#include <stdbool.h>
#include <stdint.h>

typedef enum {
    FAULT_I2C = 0,   /**< the bus itself: SDA held low */
    FAULT_IMU,
    FAULT_MAG,
    FAULT_OLED,
    FAULT_DEVICES
} fault_dev_t;

typedef enum {
    FAULT_NONE = 0,
    FAULT_SDA_LOW,     /**< i2c: SDA stays low after a bus clear */
    FAULT_NO_ANSWER,   /**< imu, oled: the device does not acknowledge its address */
    FAULT_STOPPED,     /**< imu: no new samples; mag: the field stopped changing */
    FAULT_STUCK,       /**< imu: the same bytes for every sample */
    FAULT_SATURATED,   /**< imu: a reading at the end of its range */
    FAULT_OVERFLOW     /**< mag: the AK8963's HOFL, the measurement is invalid */
} fault_reason_t;

/** The devices' names in the order of fault_dev_t, one list in flash ("i2c\0imu\0mag\0oled");
 *  FAULT_NAME_IMU_P is also @boot's and info's key imu. */
extern const char FAULT_DEVICE_NAMES[];
#define FAULT_NAME_IMU_P (FAULT_DEVICE_NAMES + 4)

typedef struct {
    uint8_t reason[FAULT_DEVICES];   /**< fault_reason_t per device, FAULT_NONE = fine */
} fault_t;

/** @brief A fault of @p dev for @p reason: reported when @p dev had none (the first reason
 *  stands until it ends). */
void fault_raise(fault_t *f, fault_dev_t dev, fault_reason_t reason);

/** @brief The end of @p dev's fault for @p reason (FAULT_NONE: whatever the reason):
 *  `@fault clear <dev>` when that fault was the one in force. */
void fault_end(fault_t *f, fault_dev_t dev, fault_reason_t reason);

/** @brief Whether @p dev has a fault now. */
static inline bool fault_on(const fault_t *f, fault_dev_t dev)
{
    return f->reason[dev] != FAULT_NONE;
}

/** @brief The name of the first device in fault ("i2c", "imu", "mag", "oled", in flash), or
 *  NULL when none is: what the OLED shows beside its fault mark. */
const char *fault_first_P(const fault_t *f);

#endif /* FAULT_H */
