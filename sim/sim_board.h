/**
 * @file sim_board.h
 * @brief The simulated board: an ATmega328P at 16 MHz (simavr 1.6) running the firmware ELF,
 * the MPU9250 model on the I2C bus hub, simavr's SSD1306 part, the UART bridge, the EEPROM
 * store and the physics truth; its run loop; power cycles and resets.
 *
 * One global time line: simulated ns since the first power-on. A power cycle makes a fresh
 * avr_t whose cycle counter continues from the old one (plus the time the board was off), so
 * log times, the device models and the physics never see time run backwards.
 */
#ifndef SIM_BOARD_H
#define SIM_BOARD_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <time.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <ssd1306_virt.h>

#include "bus_hub.h"
#include "eeprom_store.h"
#include "mpu9250_model.h"
#include "mpu9250_part.h"
#include "physics.h"
#include "png_out.h"
#include "profile.h"
#include "uart_bridge.h"

#define BOARD_F_CPU 16000000u

typedef enum {
    BOARD_IMU_NONE = 0,
    BOARD_IMU_MPU9250,
    BOARD_IMU_MPU9255,
    BOARD_IMU_MPU6500
} board_imu_t;

/** What is fitted and how (scenario `board` line, command-line options). */
typedef struct {
    board_imu_t imu;
    bool oled;
    bool int_wired;
    bool errors_realistic;
    bool errors_noise;      /**< ideal sensor but with its datasheet noise */
    uint32_t seed;
    double max_time_s;       /**< 0 = no limit */
} board_config_t;

/** Host-side settings that do not change the board. */
typedef struct {
    bool interactive;        /**< terminal is the Serial Monitor */
    bool realtime;           /**< pace simulated time to the wall clock */
    bool pty;
    bool quiet;
    bool echo_lines;         /**< print output lines with their time (scenario runs) */
    const char *png_path;
    double png_every_s;      /**< 0 = only on exit and `png` steps */
    const char *eeprom_path;
    const char *log_path;
    const char *profile_path; /**< NULL = print only */
    bool profile;
    bool stack;
    uint16_t stack_start;    /**< 0 = from the ELF symbols */
} board_host_t;

typedef enum {
    BOARD_RUN_TIME = 0,      /**< the requested time was reached */
    BOARD_RUN_COND,          /**< the condition became true */
    BOARD_RUN_CRASH,         /**< the CPU crashed (cpu_Crashed) */
    BOARD_RUN_MAX_TIME,      /**< --max-time reached */
    BOARD_RUN_QUIT           /**< the user quit, or a signal */
} board_run_t;

typedef enum {
    BOARD_RESET_EXTERNAL = 0,
    BOARD_RESET_BROWNOUT
} board_reset_t;

/** @brief A condition checked after new output lines; true stops board_run(). */
typedef bool (*board_cond_fn)(void *ctx);

typedef struct board {
    board_config_t cfg;
    board_host_t host;
    elf_firmware_t *fw;
    const char *elf_path;

    struct avr_t *avr;
    avr_io_t reset_io;       /* our hook into every avr_reset() */
    int pending_reset;       /* -1: none (a reset we did not start is the watchdog) */
    bool halted;             /* cpu_Done: sleep with interrupts off */
    int event;               /* set by callbacks: stop the current run slice */

    physics_t *phys;
    bus_hub_t *hub;
    int port_imu;
    int port_oled;
    uart_bridge_t *uart;
    eeprom_store_t eeprom;

    mpu_model_config_t mpu_cfg;
    mpu_model_t *mpu;
    mpu9250_part_t mpu_part;
    ssd1306_t ssd;
    bool ssd_live;

    profile_t profile;
    stack_meter_t stack;

    FILE *log;
    uint32_t power_cycles;
    uint32_t mcu_resets;
    uint64_t next_png_ns;
    struct timespec wall0;   /* wall clock at the simulated time wall_sim0_ns */
    uint64_t wall_sim0_ns;
    bool drain_then_quit;    /* stdin ended: run one more second, then quit */
    uint64_t quit_at_ns;
} board_t;

/** @brief Defaults: MPU9250, OLED fitted, INT wired, ideal errors, seed 1, no time limit. */
void board_config_default(board_config_t *cfg);

/** @brief Read the ELF, build every part, power the board on. @return 0 or -1 (printed). */
int board_open(board_t *b, const char *elf_path, const board_config_t *cfg,
               const board_host_t *host);

/** @brief Save the EEPROM, write the PNG, print profile/stack results, free everything. */
void board_close(board_t *b);

/** @brief Simulated time, ns since the first power-on. */
uint64_t board_now_ns(const board_t *b);

/**
 * @brief Run until @p until_ns, or until @p cond (checked whenever a line completes)
 * is true, or until something stops the board (crash, --max-time, the user).
 */
board_run_t board_run(board_t *b, uint64_t until_ns, board_cond_fn cond, void *ctx);

/** @brief Power off for @p off_s seconds, then a fresh power-on (EEPROM kept). */
void board_power_cycle(board_t *b, double off_s);

/** @brief Reset the MCU only (external: EXTRF; brown-out: BORF); devices keep their state. */
void board_reset(board_t *b, board_reset_t kind);

/**
 * @brief Unplug (@p plugged false) or plug back in the device of hub port @p port (b->port_imu,
 * b->port_oled). Unplugged, a breakout has no power: the MPU9250 and its AK8963 lose every
 * register (INT low), the SSD1306 goes dark; plugged back in, each starts from its power-on
 * reset (the MPU's 11 ms start-up, the display off with its RAM cleared). Nothing happens if
 * the port is already in that state.
 */
void board_plug(board_t *b, int port, bool plugged);

/** @brief The OLED picture now (blank when no display is fitted). */
void board_oled_view(const board_t *b, oled_view_t *v);

/** @brief Harness message with the simulated time: stdout (stderr when interactive) unless
 * quiet, and the log. */
void board_note(board_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/** @brief Harness event for the log only. */
void board_log(board_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/** @brief Ask every board_run() to return BOARD_RUN_QUIT soon (async-signal-safe). */
void board_request_stop(void);

/** @brief Simulated ns -> first cycle at or after it (16 MHz). */
uint64_t board_ns_to_cycles(uint64_t ns);

#endif /* SIM_BOARD_H */
