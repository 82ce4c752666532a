/**
 * @file scenario.h
 * @brief Scenario scripts for the simulated board: parser, executor and checks.
 *
 * One step per line, run in order; time passes only in steps that take time. The format is
 * documented in sim/SCENARIOS.md. A run ends with `PASS <name>` or
 * `FAIL <name>: line <n>: <reason>` followed by the last output lines.
 */
#ifndef SCENARIO_H
#define SCENARIO_H

#include <stdbool.h>
#include <stddef.h>

#include "sim_board.h"

typedef struct scenario scenario_t;

/** Board settings a scenario's `board` lines asked for (has_* = the key was given). */
typedef struct {
    bool has_imu;
    bool has_oled;
    bool has_int;
    bool has_errors;
    bool has_seed;
    bool has_max_time;
    board_config_t cfg;
} scenario_board_t;

/**
 * @brief Parse a scenario file.
 * @param err receives "line <n>: <reason>" (or a file error) when NULL is returned
 */
scenario_t *scenario_load(const char *path, char *err, size_t err_len);

/** @brief Free a parsed scenario (NULL is fine). */
void scenario_free(scenario_t *s);

/** @brief The file's base name, used in PASS/FAIL lines. */
const char *scenario_name(const scenario_t *s);

/** @brief The `board` settings of the scenario. */
const scenario_board_t *scenario_board(const scenario_t *s);

/**
 * @brief Run every step on @p b and print the verdict.
 * @return 0 PASS, 1 FAIL, 2 the user quit before the end (interactive)
 */
int scenario_run(scenario_t *s, board_t *b);

#endif /* SCENARIO_H */
