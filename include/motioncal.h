/**
 * @file motioncal.h
 * @brief MotionCal's binary calibration packet, received at any time on the serial port:
 * bytes 117 and 84, 16 little-endian floats (accelerometer offsets 3, gyro offsets 3, hard iron 3,
 * field strength 1, soft iron: the diagonal 3, then [0][1], [0][2], [1][2]), and a CRC-16
 * (polynomial 0xA001 reflected, initial 0xFFFF, low byte first) of the 66 bytes before it.
 */
#ifndef MOTIONCAL_H
#define MOTIONCAL_H

#include <stdbool.h>
#include <stdint.h>

#define MOTIONCAL_PACKET_LEN 68u
#define MOTIONCAL_TIMEOUT_MS 100u  /**< a packet not complete this long after its start is bad */
#define MOTIONCAL_SIG0 117u       /**< the first byte of a packet's signature (117, 84) */

typedef struct {
    uint8_t n;                   /**< bytes of the packet taken so far (0: idle) */
    uint16_t crc;
    uint16_t start_ms;           /**< low 16 bits of the time of its first byte */
    float v[10];                 /**< values 6..15 of the packet (the magnetometer's) */
} motioncal_rx_t;

typedef enum {
    MOTIONCAL_NOT_MINE = 0,      /**< the byte is not part of a packet: give it to the line reader */
    MOTIONCAL_TAKEN,             /**< the byte belongs to a packet in progress */
    MOTIONCAL_GOOD,              /**< a whole packet with a good CRC: values in v[] */
    MOTIONCAL_BAD                /**< a packet with a bad CRC, or cut short */
} motioncal_event_t;

void motioncal_init(motioncal_rx_t *rx);

/**
 * @brief Offer one received byte. A lone 117 is held back until the next byte shows whether a
 * packet starts (84); if not, @p held is set (else cleared) and the caller passes the 117
 * (MOTIONCAL_SIG0) on before the byte.
 */
motioncal_event_t motioncal_feed(motioncal_rx_t *rx, uint8_t byte, uint32_t now_ms,
                                 bool *held);

/** @brief A packet that stopped arriving: MOTIONCAL_BAD once its time-out has passed. */
motioncal_event_t motioncal_poll(motioncal_rx_t *rx, uint32_t now_ms);

/** @brief CRC-16 step of the packet (for tests and tools). */
uint16_t motioncal_crc_step(uint16_t crc, uint8_t byte);

#endif /* MOTIONCAL_H */
