/**
 * @file board.h
 * @brief Arduino Uno wiring (PROTOCOL.md "Board wiring").
 *
 *   SDA / SCL   A4 / A5   PC4 / PC5   400 kHz, MPU9250 0x68, SSD1306 0x3C
 *   MPU INT     D2        PD2 (INT0)  data-ready, active high, push-pull
 *   serial      D0 / D1   PD0 / PD1   USART0, 115200 8N1
 */
#ifndef BOARD_H
#define BOARD_H

#define BOARD_INT_SETTLE_MS 20u   /**< no INT edge within this after set-up: poll instead */
#define BOARD_READ_LIMIT_MS 3u    /**< a background burst taking longer is aborted */
#define BOARD_BOOT_SCREEN_MS 1500u /**< the boot screen stays this long before the compass */
#define BOARD_IMU_FAILS 4u       /**< failed IMU transfers in a row (8 ms of them) make a fault */
#define BOARD_STOPPED_MS 100u     /**< no new sample this long from an answering IMU: a fault */
#define BOARD_RESTART_MS 1000u    /**< between two set-ups of an answering IMU without samples */
#define BOARD_PROBE_MS 50u        /**< between two bus clears or IMU probes while in fault */
#define BOARD_OLED_PROBE_MS 500u  /**< between two set-ups of a missing display */
#define BOARD_FRAME_MS 90u        /**< compass frame period from frame start: a frame takes
                                       about 97 ms with the sensor served in its waits, so
                                       this gives 10 frames per second or more */

#endif /* BOARD_H */
