/**
 * @file scenario_steps.h
 * @brief Internal: the parsed form of a scenario, shared by the parser (scenario.c) and the
 * executor (scenario_run.c).
 */
#ifndef SCENARIO_STEPS_H
#define SCENARIO_STEPS_H

#include <regex.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "physics.h"
#include "scenario.h"

typedef enum {
    STEP_BOARD = 0,
    STEP_FIELD,
    STEP_ORIENT,
    STEP_HOLD,
    STEP_ROTATE,
    STEP_SPIN,
    STEP_VIBRATE,
    STEP_ACCEL,
    STEP_SEND,
    STEP_SENDRAW,
    STEP_SEND_RANDOM,
    STEP_EXPECT,
    STEP_EXPECT_LINE,
    STEP_REJECT,
    STEP_CHECK_CAL,
    STEP_CHECK_ANGLES,
    STEP_CHECK_RMS,
    STEP_CHECK_DRIFT,
    STEP_CHECK_TRUTH,
    STEP_TUMBLE,
    STEP_FAULT,
    STEP_POWER_CYCLE,
    STEP_RESET,
    STEP_BROWNOUT,
    STEP_PNG,
    STEP_OLED_TEXT,
    STEP_NOTE,
    STEP_CUT_POWER,
    STEP_LOOP,
    STEP_END,
    STEP_FAULT_SCHEDULE,
    STEP_CAPTURE,
    STEP_EXPECT_SAME,
    STEP_CHECK_REG,
    STEP_CHECK_OLED
} step_kind_t;

typedef enum {
    FAULT_PORT_ABSENT = 0,   /* imu|oled absent on|off */
    FAULT_ADDR_ABSENT,       /* absent <addr> on|off */
    FAULT_NACK,              /* nack <addr> <n> */
    FAULT_SDA_LOW,           /* sda_low <seconds> [clocks=<k|random>] */
    FAULT_IMU_STUCK,
    FAULT_MAG_FROZEN,
    FAULT_IMU_NACK_AFTER,    /* imu nack_after <n> (the model's own) */
    FAULT_NACK_STORM,        /* nack_storm <addr> <seconds> [p=<probability>] */
    FAULT_GLITCH             /* glitch <addr> <k> [sda_low=<clocks|random>] */
} fault_kind_t;

#define SCN_TUMBLE_RATE_DPS 90.0  /* tumble's default rate */
#define SCN_MAX_ACC 8        /* named accumulators of check_angles into=<name> */
#define SCN_ACC_NAME 32
#define SCN_MAX_CAP 8        /* named captures of capture <name> */

/* check_angles / check_rms: the angles compared, index into step_t tol. roll, pitch and
 * heading keep the indices 0..2 they always had; yaw (the fused attitude's yaw, `angles` stream
 * only) is optional */
enum { ANG_ROLL = 0, ANG_PITCH, ANG_HEADING, ANG_YAW, SCN_NANG };

/* check_truth: which calibration value (index into step_t tol) */
enum { TRUTH_GYRO = 0, TRUTH_ACCEL, TRUTH_MAG };

typedef struct {
    step_kind_t kind;
    int line;
    double secs;             /* duration or time-out */
    double v[3];             /* angles, rates, field, acceleration */
    double tol[SCN_NANG];    /* check_cal: acc, gyro, mag: every error; check_angles,
                                check_rms: roll, pitch, heading, yaw (ANG_*; < 0 = not
                                checked); check_truth: gyro, accel, mag (< 0 = not asked) */
    double mean_tol[3];      /* check_cal: signed mean error per component; < 0 = off */
    long n;                  /* records, loop count, cut count, nack n, clocks, tumble and
                                send_random seed */
    int acc;                 /* check_angles into= / check_rms / check_drift (the later
                                window): accumulator, -1 = none */
    int acc_from;            /* check_drift: the earlier window's accumulator */
    bool report;             /* check_rms: print only */
    bool yaw;                /* check_angles, check_rms, check_drift: yaw= given */
    int axis;
    phys_frame_t frame;
    bool nowait;
    bool on;
    fault_kind_t fault;
    char port[8];            /* "imu" / "oled"; check_reg: "imu" / "mag" */
    uint8_t addr;            /* fault: 7-bit address; check_reg: the register */
    int clocks;              /* fault glitch: SDA hold clocks (0 none, -1 random) */
    uint8_t value;           /* check_reg */
    uint8_t mask;
    bool has_seed;           /* fault_schedule: seed= given (in n), else the board's */
    int cap;                 /* capture / expect_same: index of the name */
    char *text;              /* send / expect / reject / note / file names */
    uint8_t *bytes;          /* sendraw */
    size_t nbytes;
    regex_t re;
    bool has_re;
    size_t match;            /* loop <-> end */
} step_t;

struct scenario {
    char *path;
    char *name;
    step_t *steps;
    size_t count;
    scenario_board_t board;
    char acc_name[SCN_MAX_ACC][SCN_ACC_NAME];  /* accumulator names, in order of first use */
    int nacc;
    char cap_name[SCN_MAX_CAP][SCN_ACC_NAME];  /* capture names, in order */
    int ncap;
};

#endif /* SCENARIO_STEPS_H */
