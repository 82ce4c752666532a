/**
 * @file fusion_bench.c
 * @brief AVR program for `make bench`: the two rates of src/fusion.c as the firmware runs them,
 * cycle-counted in the simulator between GPIOR0 markers: a prediction for every sample (1 kHz)
 * and a correction every 10 samples (100 Hz, the magnetometer's rate), plus the Euler angles.
 * The filter is timed alone here because it does not fit in the firmware beside the rest yet.
 * Runs 2,000 samples of a slowly turning board, then halts.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>

#include <avr/avr_mcu_section.h>

#include "fusion.h"

AVR_MCU(F_CPU, "atmega328p");

#define MARK_CORRECT_MAG 3u
#define MARK_CORRECT_NOMAG 4u
#define MARK_EULER 5u
#define MARK_PREDICT 6u

static fusion_t f;

int main(void)
{
    fusion_init(&f);
    float acc[3] = { 0.3f, -0.2f, -9.78f };
    float gyr[3] = { 0.5f, -0.3f, 10.0f };
    float mag[3] = { 24.0f, 1.0f, 41.5f };
    /* the half angle of one 1 ms sample, as src/app.c makes it from the raw gyro */
    const float h[3] = { gyr[0] * 8.7266e-6f, gyr[1] * 8.7266e-6f, gyr[2] * 8.7266e-6f };
    float roll = 0.0f;
    float pitch = 0.0f;
    float yaw = 0.0f;
    for (uint16_t i = 0u; i < 2000u; i++) {
        GPIOR0 = MARK_PREDICT;
        fusion_predict(&f, h);
        GPIOR0 = MARK_PREDICT | 0x80u;
        if ((i % 10u) != 9u) {
            continue;
        }
        /* a little variation so that no branch is always taken */
        acc[0] = 0.3f + (float)(i & 7u) * 0.01f;
        mag[1] = 1.0f + (float)(i & 15u) * 0.05f;
        if ((i % 20u) == 9u) {
            GPIOR0 = MARK_CORRECT_MAG;
            fusion_correct(&f, gyr, acc, mag, 0.01f, 0.001f);
            GPIOR0 = MARK_CORRECT_MAG | 0x80u;
        } else {
            GPIOR0 = MARK_CORRECT_NOMAG;
            fusion_correct(&f, gyr, acc, 0, 0.01f, 0.001f);
            GPIOR0 = MARK_CORRECT_NOMAG | 0x80u;
        }
        GPIOR0 = MARK_EULER;
        fusion_euler(&f, &roll, &pitch, &yaw);
        GPIOR0 = MARK_EULER | 0x80u;
    }
    cli();
    sleep_cpu();  /* ends the simulation (cpu_Done) */
    return (int)(roll + pitch + yaw);
}
