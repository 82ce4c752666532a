/**
 * @file motioncal.c
 * @brief MotionCal packet receiver: byte by byte, no copy of the packet kept.
 */
#include <string.h>
#include "motioncal.h"

#define SIG0 117u
#define SIG1 84u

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
                                 int16_t *held)
{
    *held = -1;
    if (rx->n == 0u) {
        if (byte != SIG0) {
            return MOTIONCAL_NOT_MINE;
        }
        rx->n = 1u;
        rx->start_ms = now_ms;
        rx->crc = motioncal_crc_step(0xFFFFu, byte);
        return MOTIONCAL_TAKEN;
    }
    if (rx->n == 1u && byte != SIG1) {
        *held = SIG0;  /* the held 117 was text after all */
        if (byte == SIG0) {
            rx->start_ms = now_ms;  /* ... and this one may start a packet */
            return MOTIONCAL_TAKEN;
        }
        rx->n = 0u;
        return MOTIONCAL_NOT_MINE;
    }
    const uint8_t i = rx->n++;
    if (i < 66u) {
        rx->crc = motioncal_crc_step(rx->crc, byte);
        if (i >= 26u) {
            /* little-endian float bytes straight into place (AVR and x86 are little-endian);
             * the accelerometer and gyro offsets (bytes 2..25) are not used */
            ((uint8_t *)rx->v)[i - 26u] = byte;
        }
        return MOTIONCAL_TAKEN;
    }
    if (i == 66u) {
        rx->crc ^= byte;          /* low byte of the CRC */
        return MOTIONCAL_TAKEN;
    }
    rx->n = 0u;
    return ((rx->crc ^ (uint16_t)((uint16_t)byte << 8)) == 0u) ? MOTIONCAL_GOOD : MOTIONCAL_BAD;
}

motioncal_event_t motioncal_poll(motioncal_rx_t *rx, uint32_t now_ms)
{
    if (rx->n >= 2u && now_ms - rx->start_ms > MOTIONCAL_TIMEOUT_MS) {
        rx->n = 0u;
        return MOTIONCAL_BAD;
    }
    return MOTIONCAL_NOT_MINE;
}
