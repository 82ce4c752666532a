/**
 * @file fusion_bench.c
 * @brief AVR program for `make bench`: the fusion update and the Euler conversion of
 * src/fusion.c, cycle-counted in the simulator between GPIOR0 markers (the filter is not in the
 * firmware yet: it does not fit beside the rest). Runs 2,000 updates of a slowly turning board,
 * then halts.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>

#include <avr/avr_mcu_section.h>

#include "fusion.h"

AVR_MCU(F_CPU, "atmega328p");

#define MARK_UPDATE_MAG 3u
#define MARK_UPDATE_NOMAG 4u
#define MARK_EULER 5u

static fusion_t f;

int main(void)
{
    fusion_init(&f, 0);
    float acc[3] = { 0.3f, -0.2f, -9.78f };
    float gyr[3] = { 0.5f, -0.3f, 10.0f };
    float mag[3] = { 24.0f, 1.0f, 41.5f };
    float roll;
    float pitch;
    float yaw;
    for (uint16_t i = 0u; i < 2000u; i++) {
        /* a little variation so that no branch is always taken */
        acc[0] = 0.3f + (float)(i & 7u) * 0.01f;
        mag[1] = 1.0f + (float)(i & 15u) * 0.05f;
        if ((i % 10u) == 0u) {
            GPIOR0 = MARK_UPDATE_MAG;
            fusion_update(&f, gyr, acc, mag, 0.001f);
            GPIOR0 = MARK_UPDATE_MAG | 0x80u;
        } else {
            GPIOR0 = MARK_UPDATE_NOMAG;
            fusion_update(&f, gyr, acc, 0, 0.001f);
            GPIOR0 = MARK_UPDATE_NOMAG | 0x80u;
        }
        GPIOR0 = MARK_EULER;
        fusion_euler(&f, &roll, &pitch, &yaw);
        GPIOR0 = MARK_EULER | 0x80u;
    }
    cli();
    sleep_cpu();  /* ends the simulation (cpu_Done) */
    return (int)(roll + pitch + yaw);
}
