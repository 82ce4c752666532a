/*
 * board.c - marg-sim: the simulated board's command line (options, set-up, run modes).
 *
 *   marg-sim [options] firmware.elf
 *
 * Precedence of board settings: built-in defaults < the scenario's `board` lines < options.
 * Exit status: 0 PASS (or a plain run that ended normally), 1 FAIL / crash, 2 usage or set-up.
 */
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "scenario.h"
#include "sim_board.h"

#define PTY_LINK "/tmp/marg-sim-uart"
#define DEFAULT_SCENARIO_MAX_S 1800.0
#define DEFAULT_PLAIN_MAX_S 10.0

enum {
    OPT_SCENARIO = 256,
    OPT_INTERACTIVE,
    OPT_PTY,
    OPT_PNG,
    OPT_PNG_EVERY,
    OPT_EEPROM,
    OPT_SEED,
    OPT_IMU,
    OPT_NO_OLED,
    OPT_INT,
    OPT_ERRORS,
    OPT_LOG,
    OPT_MAX_TIME,
    OPT_QUIET,
    OPT_PROFILE,
    OPT_STACK,
    OPT_STACK_START,
    OPT_REALTIME,
    OPT_FAST,
    OPT_HELP
};

static const struct option k_options[] = {
    { "scenario", required_argument, NULL, OPT_SCENARIO },
    { "interactive", no_argument, NULL, OPT_INTERACTIVE },
    { "pty", no_argument, NULL, OPT_PTY },
    { "png", required_argument, NULL, OPT_PNG },
    { "png-every", required_argument, NULL, OPT_PNG_EVERY },
    { "eeprom", required_argument, NULL, OPT_EEPROM },
    { "seed", required_argument, NULL, OPT_SEED },
    { "imu", required_argument, NULL, OPT_IMU },
    { "no-oled", no_argument, NULL, OPT_NO_OLED },
    { "int", required_argument, NULL, OPT_INT },
    { "errors", required_argument, NULL, OPT_ERRORS },
    { "log", required_argument, NULL, OPT_LOG },
    { "max-time", required_argument, NULL, OPT_MAX_TIME },
    { "quiet", no_argument, NULL, OPT_QUIET },
    { "profile", optional_argument, NULL, OPT_PROFILE },
    { "stack", no_argument, NULL, OPT_STACK },
    { "stack-start", required_argument, NULL, OPT_STACK_START },
    { "realtime", no_argument, NULL, OPT_REALTIME },
    { "fast", no_argument, NULL, OPT_FAST },
    { "help", no_argument, NULL, OPT_HELP },
    { NULL, 0, NULL, 0 }
};

static void usage(FILE *out)
{
    fputs("usage: marg-sim [options] firmware.elf\n"
          "  --scenario FILE     run a scenario (sim/SCENARIOS.md); PASS/FAIL, exit 0/1\n"
          "  --interactive       the terminal is the Serial Monitor (Ctrl-C or Ctrl-D quits)\n"
          "  --pty               also expose the UART on a pseudo-terminal (" PTY_LINK ")\n"
          "  --png FILE          OLED picture on exit and on `png` steps\n"
          "  --png-every S       also rewrite the PNG every S simulated seconds\n"
          "  --eeprom FILE       EEPROM kept in FILE (loaded if it exists, saved on exit and\n"
          "                      at every power cycle)\n"
          "  --seed N            seed of the sensor errors, noise and fault draws\n"
          "  --imu mpu9250|mpu9255|mpu6500|none\n"
          "  --no-oled           no display on the bus\n"
          "  --int wired|unwired the MPU's INT line to D2\n"
          "  --errors ideal|noise|realistic\n"
          "  --log FILE          every UART line (and harness event) with its simulated time\n"
          "  --max-time S        hard limit of simulated time (scenarios that hit it fail;\n"
          "                      default 1800 s for scenarios, 10 s for a plain run,\n"
          "                      none when interactive)\n"
          "  --quiet             only the verdict (and the diagnosis of a failure)\n"
          "  --profile[=FILE]    cycles between GPIOR0 markers v and v|0x80, table at exit\n"
          "  --stack             peak stack use from the 0xC5 paint, at exit\n"
          "  --stack-start ADDR  first painted SRAM address (default: _end from the ELF)\n"
          "  --realtime / --fast pace to the wall clock (default when interactive) or not\n",
          out);
}

static bool parse_double(const char *s, double *out)
{
    char *end = NULL;
    double d = strtod(s, &end);
    if (end == s || *end != '\0' || d < 0.0) {
        return false;
    }
    *out = d;
    return true;
}

static bool parse_imu(const char *s, board_imu_t *imu)
{
    static const struct {
        const char *name;
        board_imu_t imu;
    } k[] = { { "mpu9250", BOARD_IMU_MPU9250 }, { "mpu9255", BOARD_IMU_MPU9255 },
              { "mpu6500", BOARD_IMU_MPU6500 }, { "none", BOARD_IMU_NONE } };
    for (size_t i = 0; i < sizeof(k) / sizeof(k[0]); i++) {
        if (strcmp(s, k[i].name) == 0) {
            *imu = k[i].imu;
            return true;
        }
    }
    return false;
}

static void on_signal(int sig)
{
    (void)sig;
    board_request_stop();
}

static void apply_scenario_board(const scenario_board_t *sb, board_config_t *cfg)
{
    if (sb->has_imu) {
        cfg->imu = sb->cfg.imu;
    }
    if (sb->has_oled) {
        cfg->oled = sb->cfg.oled;
    }
    if (sb->has_int) {
        cfg->int_wired = sb->cfg.int_wired;
    }
    if (sb->has_errors) {
        cfg->errors_realistic = sb->cfg.errors_realistic;
        cfg->errors_noise = sb->cfg.errors_noise;
    }
    if (sb->has_seed) {
        cfg->seed = sb->cfg.seed;
    }
    if (sb->has_max_time) {
        cfg->max_time_s = sb->cfg.max_time_s;
    }
}

/* A run without a scenario: until --max-time, a halt, a crash or the user. */
static int run_plain(board_t *b)
{
    for (;;) {
        board_run_t r = board_run(b, board_now_ns(b) + 10000000u, NULL, NULL);
        if (r == BOARD_RUN_CRASH) {
            uart_bridge_flush(b->uart);
            fprintf(stderr, "marg-sim: the CPU crashed (pc=0x%04x)\n", (unsigned)b->avr->pc);
            return 1;
        }
        if (r == BOARD_RUN_MAX_TIME || r == BOARD_RUN_QUIT) {
            return 0;
        }
        if (b->halted && !b->host.interactive) {
            return 0;
        }
    }
}

int main(int argc, char **argv)
{
    board_config_t cfg;
    board_config_default(&cfg);
    board_host_t host;
    memset(&host, 0, sizeof(host));
    const char *scenario_path = NULL;
    bool given_imu = false, given_oled = false, given_int = false, given_errors = false;
    bool given_seed = false, given_max = false, given_realtime = false;
    board_config_t cli = cfg;
    int opt;
    while ((opt = getopt_long(argc, argv, "h", k_options, NULL)) != -1) {
        switch (opt) {
        case OPT_SCENARIO:
            scenario_path = optarg;
            break;
        case OPT_INTERACTIVE:
            host.interactive = true;
            break;
        case OPT_PTY:
            host.pty = true;
            break;
        case OPT_PNG:
            host.png_path = optarg;
            break;
        case OPT_PNG_EVERY:
            if (!parse_double(optarg, &host.png_every_s)) {
                fprintf(stderr, "marg-sim: --png-every wants seconds\n");
                return 2;
            }
            break;
        case OPT_EEPROM:
            host.eeprom_path = optarg;
            break;
        case OPT_SEED: {
            char *end = NULL;
            unsigned long v = strtoul(optarg, &end, 0);
            if (end == optarg || *end != '\0' || v > 0xFFFFFFFFul) {
                fprintf(stderr, "marg-sim: --seed wants a number\n");
                return 2;
            }
            cli.seed = (uint32_t)v;
            given_seed = true;
            break;
        }
        case OPT_IMU:
            if (!parse_imu(optarg, &cli.imu)) {
                fprintf(stderr, "marg-sim: --imu mpu9250|mpu9255|mpu6500|none\n");
                return 2;
            }
            given_imu = true;
            break;
        case OPT_NO_OLED:
            cli.oled = false;
            given_oled = true;
            break;
        case OPT_INT:
            if (strcmp(optarg, "wired") != 0 && strcmp(optarg, "unwired") != 0) {
                fprintf(stderr, "marg-sim: --int wired|unwired\n");
                return 2;
            }
            cli.int_wired = strcmp(optarg, "wired") == 0;
            given_int = true;
            break;
        case OPT_ERRORS:
            if (strcmp(optarg, "ideal") != 0 && strcmp(optarg, "noise") != 0 &&
                strcmp(optarg, "realistic") != 0) {
                fprintf(stderr, "marg-sim: --errors ideal|noise|realistic\n");
                return 2;
            }
            cli.errors_realistic = strcmp(optarg, "realistic") == 0;
            cli.errors_noise = strcmp(optarg, "noise") == 0;
            given_errors = true;
            break;
        case OPT_LOG:
            host.log_path = optarg;
            break;
        case OPT_MAX_TIME:
            if (!parse_double(optarg, &cli.max_time_s)) {
                fprintf(stderr, "marg-sim: --max-time wants seconds\n");
                return 2;
            }
            given_max = true;
            break;
        case OPT_QUIET:
            host.quiet = true;
            break;
        case OPT_PROFILE:
            host.profile = true;
            host.profile_path = optarg;
            break;
        case OPT_STACK:
            host.stack = true;
            break;
        case OPT_STACK_START: {
            char *end = NULL;
            unsigned long v = strtoul(optarg, &end, 0);
            if (end == optarg || *end != '\0' || v < 0x100 || v > 0x8FF) {
                fprintf(stderr, "marg-sim: --stack-start wants an SRAM address 0x100..0x8ff\n");
                return 2;
            }
            host.stack = true;
            host.stack_start = (uint16_t)v;
            break;
        }
        case OPT_REALTIME:
            host.realtime = true;
            given_realtime = true;
            break;
        case OPT_FAST:
            host.realtime = false;
            given_realtime = true;
            break;
        case OPT_HELP:
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (optind != argc - 1) {
        usage(stderr);
        return 2;
    }
    const char *elf = argv[optind];

    scenario_t *scn = NULL;
    if (scenario_path != NULL) {
        char err[512];
        scn = scenario_load(scenario_path, err, sizeof(err));
        if (scn == NULL) {
            const char *slash = strrchr(scenario_path, '/');
            printf("FAIL %s: %s\n", slash != NULL ? slash + 1 : scenario_path, err);
            return 1;
        }
        apply_scenario_board(scenario_board(scn), &cfg);
    }
    if (given_imu) {
        cfg.imu = cli.imu;
    }
    if (given_oled) {
        cfg.oled = cli.oled;
    }
    if (given_int) {
        cfg.int_wired = cli.int_wired;
    }
    if (given_errors) {
        cfg.errors_realistic = cli.errors_realistic;
        cfg.errors_noise = cli.errors_noise;
    }
    if (given_seed) {
        cfg.seed = cli.seed;
    }
    if (given_max) {
        cfg.max_time_s = cli.max_time_s;
    } else if (!host.interactive && !(scn != NULL && scenario_board(scn)->has_max_time)) {
        cfg.max_time_s = scn != NULL ? DEFAULT_SCENARIO_MAX_S : DEFAULT_PLAIN_MAX_S;
    }
    if (!given_realtime) {
        host.realtime = host.interactive;
    }
    host.echo_lines = !host.interactive;

    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    board_t *b = calloc(1, sizeof(*b));
    if (b == NULL || board_open(b, elf, &cfg, &host) != 0) {
        free(b);
        scenario_free(scn);
        return 2;
    }
    if (host.pty) {
        char name[256];
        if (uart_bridge_open_pty(b->uart, PTY_LINK, name, sizeof(name)) != 0) {
            perror("marg-sim: openpty");
            board_close(b);
            free(b);
            scenario_free(scn);
            return 2;
        }
        fprintf(stderr, "marg-sim: UART on %s (link %s)\n", name, PTY_LINK);
    }
    if (host.interactive) {
        if (uart_bridge_use_stdin(b->uart)) {
            fprintf(stderr, "marg-sim: interactive, simulated time paced to the wall clock%s;"
                    " Ctrl-C or Ctrl-D quits\n", host.realtime ? "" : " (off: --fast)");
        }
    }

    int rc = 0;
    if (scn != NULL) {
        rc = scenario_run(scn, b);
        if (host.interactive && rc != 2) {
            fprintf(stderr, "marg-sim: scenario done; the board keeps running\n");
            run_plain(b);
        }
        if (rc == 2) {
            if (!host.interactive) {
                printf("FAIL %s: interrupted\n", scenario_name(scn));
            }
            rc = host.interactive ? 0 : 1;
        }
    } else {
        rc = run_plain(b);
    }
    board_close(b);
    free(b);
    scenario_free(scn);
    uart_bridge_restore_terminal();
    return rc;
}
