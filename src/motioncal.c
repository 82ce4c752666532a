/**
 * @file motioncal.c
 * @brief MotionCal packet receiver: byte by byte, no copy of the packet kept.
 */
#include <string.h>
#include "motioncal.h"
#include "status.h"

#define SIG0 MOTIONCAL_SIG0
#define SIG1 84u
/* motioncal_crc_step(0xFFFF, SIG0), the CRC once the first signature byte is in */
#define CRC_AFTER_SIG0 0xA77Eu

uint16_t motioncal_crc_step(uint16_t crc, uint8_t byte)
{
    crc ^= byte;
    for (uint8_t i = 0u; i < 8u; i++) {
        crc = (crc & 1u) ? (uint16_t)((crc >> 1) ^ 0xA001u) : (uint16_t)(crc >> 1);
    }
    return crc;
}

void motioncal_init(motioncal_rx_t *rx)
{
    rx->n = 0u;
}

motioncal_event_t motioncal_feed(motioncal_rx_t *rx, uint8_t byte, uint32_t now_ms,
                                 bool *held)
{
    OPAQUE(rx);
    *held = false;
    const uint8_t i = rx->n;
    if (i == 0u || (i == 1u && byte != SIG1)) {
        /* looking for the signature: a 117 held back is given back when no 84 follows it */
        if (i != 0u) {
            *held = true;
        }
        if (byte != SIG0) {
            rx->n = 0u;
            return MOTIONCAL_NOT_MINE;
        }
        /* ... and a 117 (again) may start a packet */
        rx->n = 1u;
        rx->start_ms = (uint16_t)now_ms;
        rx->crc = CRC_AFTER_SIG0;
        return MOTIONCAL_TAKEN;
    }
    rx->n = (uint8_t)(i + 1u);
    /* The CRC's own two bytes (low byte first) go through the CRC too: a reflected CRC without
     * a final XOR then ends at 0 exactly when they equal the CRC of the 66 bytes before them
     * (the first cancels the low byte, the shifts bring the high byte down, the second cancels
     * it; two bytes map one-to-one onto the 16 bits, so no other pair ends at 0). */
    rx->crc = motioncal_crc_step(rx->crc, byte);
    if ((uint8_t)(i - 26u) < (uint8_t)sizeof rx->v) {
        /* little-endian float bytes straight into place (AVR and x86 are little-endian);
         * the accelerometer and gyro offsets (bytes 2..25) are not used */
        ((uint8_t *)rx->v)[i - 26u] = byte;
    }
    if (i < MOTIONCAL_PACKET_LEN - 1u) {
        return MOTIONCAL_TAKEN;
    }
    rx->n = 0u;
    return (rx->crc == 0u) ? MOTIONCAL_GOOD : MOTIONCAL_BAD;
}

/* The time since the packet's start in 16 bits: exact up to 65 s, and the main loop polls
 * every few ms (a packet cut short is reported once its time-out is just over). */
motioncal_event_t motioncal_poll(motioncal_rx_t *rx, uint32_t now_ms)
{
    if (rx->n >= 2u && (uint16_t)((uint16_t)now_ms - rx->start_ms) > MOTIONCAL_TIMEOUT_MS) {
        rx->n = 0u;
        return MOTIONCAL_BAD;
    }
    return MOTIONCAL_NOT_MINE;
}
