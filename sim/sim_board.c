/*
 * sim_board.c - the simulated board: build, run loop, power cycles, resets (see sim_board.h).
 *
 * simavr 1.6 facts this relies on:
 * - avr_init() ends with avr_reset() and then sets PORF (sim_avr.c; the 328P core declares
 *   reset_flags in cores/sim_core_declare.h), so a fresh avr_t reads MCUSR = PORF;
 * - avr_reset() zeroes every I/O register (MCUSR included) and empties the cycle-timer pool
 *   of every part, then calls each avr_io_t's reset; the watchdog's reset sets WDRF when it
 *   caused the reset (avr_watchdog.c), so EXTRF / BORF are set here after our own resets;
 * - a watchdog reset happens inside avr_run() (the watchdog swaps avr->run for one call);
 * - the default sleep callback sleeps in wall-clock time: replaced by a no-op;
 * - with gdb_port = 0 a crash returns cpu_Crashed instead of waiting for gdb.
 */
#include "sim_board.h"

#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <simavr/avr_ioport.h>
#include <simavr/sim_io.h>
#include <simavr/sim_time.h>

#define REG_PIND  0x29u
#define REG_MCUSR 0x54u
#define MCUSR_PORF  0x01u
#define MCUSR_EXTRF 0x02u
#define MCUSR_BORF  0x04u

static volatile sig_atomic_t g_stop_requested;
static FILE *g_log;
static int g_stderr_level = LOG_WARNING;  /* LOG_ERROR when quiet */

void board_request_stop(void)
{
    g_stop_requested = 1;
}

/* ------------------------------------------------------------------ small helpers */

uint64_t board_ns_to_cycles(uint64_t ns)
{
    unsigned __int128 c = (unsigned __int128)ns * BOARD_F_CPU + 999999999u;
    return (uint64_t)(c / 1000000000u);
}

uint64_t board_now_ns(const board_t *b)
{
    return mpu9250_part_time_ns(b->avr);
}

static void board_vmsg(board_t *b, bool to_stdout, const char *fmt, va_list ap)
{
    char buf[1024];
    vsnprintf(buf, sizeof(buf), fmt, ap);
    double t = (double)board_now_ns(b) / 1e9;
    if (to_stdout && !b->host.quiet) {
        /* interactive: stdout is the Serial Monitor, harness messages go beside it */
        FILE *out = b->host.interactive ? stderr : stdout;
        fflush(stdout);
        fprintf(out, "[%10.6f] %s\n", t, buf);
        fflush(out);
    }
    if (b->log != NULL) {
        fprintf(b->log, "%12.6f * %s\n", t, buf);
    }
}

void board_note(board_t *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    board_vmsg(b, true, fmt, ap);
    va_end(ap);
}

void board_log(board_t *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    board_vmsg(b, false, fmt, ap);
    va_end(ap);
}

static void board_hub_trace(void *ctx, const char *text)
{
    board_log(ctx, "%s", text);
}

/* simavr's messages: warnings and errors to stderr (and the log), trace/debug dropped */
static void board_logger(struct avr_t *avr, const int level, const char *format, va_list ap)
{
    (void)avr;
    if (level > LOG_WARNING) {
        return;
    }
    char buf[512];
    vsnprintf(buf, sizeof(buf), format, ap);
    size_t n = strlen(buf);
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r')) {
        buf[--n] = '\0';
    }
    if (level <= g_stderr_level) {
        fprintf(stderr, "simavr: %s\n", buf);
    }
    if (g_log != NULL) {
        fprintf(g_log, "%12s * simavr: %s\n", "", buf);
    }
}

static void board_sleep_noop(struct avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

/* the model asks for the truth in its chip frames */
static void board_truth(void *ctx, uint64_t t_ns, mpu_truth_t *out)
{
    board_t *b = ctx;
    phys_truth_t t;
    double a[3];
    double g[3];
    double m[3];
    physics_truth(b->phys, t_ns, &t);
    physics_body_to_chip_imu(t.accel_mps2, a);
    physics_body_to_chip_imu(t.gyro_dps, g);
    physics_body_to_chip_mag(t.mag_ut, m);
    for (int i = 0; i < 3; i++) {
        out->accel_mps2[i] = (float)a[i];
        out->gyro_dps[i] = (float)g[i];
        out->mag_ut[i] = (float)m[i];
    }
    out->temp_c = (float)t.temp_c;
}

static uint16_t board_symbol(const elf_firmware_t *fw, const char *name)
{
    for (uint32_t i = 0; i < fw->symbolcount; i++) {
        if (strcmp(fw->symbol[i]->symbol, name) == 0) {
            return (uint16_t)(fw->symbol[i]->addr & 0xFFFFu);  /* data space is 0x800000+ */
        }
    }
    return 0;
}

/*
 * Attach (or re-attach after a reset) the MPU part without raising a low level on PD2:
 * simavr's INT0 in its reset mode (EICRA ISC0 = 00, low level) starts a poll that runs every
 * cycle for as long as the pin stays low after any raise of 0 (avr_extint.c,
 * avr_extint_poll_level_trig), which slows the whole simulation about 4x. The pin is low
 * after reset anyway, so only a high level is raised here; the part raises the edges.
 */
static void board_attach_mpu(board_t *b)
{
    mpu9250_part_attach(&b->mpu_part, bus_hub_port_to_slave(b->hub, b->port_imu),
                        bus_hub_port_from_slave(b->hub, b->port_imu), false);
    if (b->cfg.int_wired) {
        b->mpu_part.int_pin = avr_io_getirq(b->avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
        if (b->mpu_part.int_level) {
            avr_raise_irq(b->mpu_part.int_pin, 1);
        }
    }
}

/* ------------------------------------------------------------------ MCU reset hook */

static void board_reset_hook(avr_io_t *io)
{
    board_t *b = (board_t *)(void *)((char *)io - offsetof(board_t, reset_io));
    b->mcu_resets++;
    int kind = b->pending_reset;
    b->pending_reset = -1;
    if (kind < 0) {
        board_note(b, "MCU reset by the watchdog");
    }
    b->halted = false;
    uart_bridge_mcu_reset(b->uart);
    bus_hub_mcu_reset(b->hub);
    eeprom_store_mcu_reset(&b->eeprom);
    if (b->mpu != NULL) {
        /* avr_reset() emptied the cycle-timer pool: re-arm the model's sample clock, and
         * give PD2 back the level the MPU drives (simavr zeroed PIND) */
        board_attach_mpu(b);
        if (b->cfg.int_wired && b->mpu_part.int_level) {
            b->avr->data[REG_PIND] |= 0x04u;
        }
    }
}

/* ------------------------------------------------------------------ build / tear down */

static void board_ssd_init_quiet(board_t *b)
{
    /* ssd1306_init() prints a timing line on stdout: keep stdout for the Serial Monitor */
    fflush(stdout);
    int saved = dup(STDOUT_FILENO);
    int null_fd = open("/dev/null", O_WRONLY);
    if (saved >= 0 && null_fd >= 0) {
        dup2(null_fd, STDOUT_FILENO);
    }
    ssd1306_init(b->avr, &b->ssd, 128, 64);
    fflush(stdout);
    if (saved >= 0 && null_fd >= 0) {
        dup2(saved, STDOUT_FILENO);
    }
    if (saved >= 0) {
        close(saved);
    }
    if (null_fd >= 0) {
        close(null_fd);
    }
}

/* Development aid: MARG_SIM_SP_TRACE=file samples SP every 23 cycles and writes, at exit,
 * the live stack (SP+1 .. RAMEND) at its lowest point, preceded by that SP: the exact call
 * chain of the deepest moment (tools read it with the ELF's return addresses). */
static struct {
    uint16_t min_sp;
    uint32_t pc;
    uint64_t cycle;
    uint8_t live[0x800];
} g_sp_trace = { 0xFFFFu, 0u, 0u, { 0 } };

/* A frame set-up writes SPH, then SPL (`out`, two instructions): SP is not a real value in
 * between. Push, pop, call and return write SPL, then SPH, inside one instruction (one value
 * of avr->cycle), which the cycle timer never splits: SP is whole after them. */
static bool g_sp_half;
static uint64_t g_spl_cycle = UINT64_MAX;

static void sp_write_cb(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    if (addr == 0x5Du) {
        g_spl_cycle = avr->cycle;
        g_sp_half = false;
    } else {
        g_sp_half = (avr->cycle != g_spl_cycle);
    }
}

static void sp_trace_check(struct avr_t *avr)
{
    const uint16_t sp = (uint16_t)(avr->data[0x5D] | (avr->data[0x5E] << 8));
    if (g_sp_half) {
        return;
    }

    if (sp < g_sp_trace.min_sp && sp >= 0x100u && sp <= 0x8FFu) {
        g_sp_trace.min_sp = sp;
        g_sp_trace.pc = avr->pc;
        g_sp_trace.cycle = avr->cycle;
        memcpy(g_sp_trace.live, &avr->data[sp + 1u], 0x8FFu - sp);
    }
}

static avr_cycle_count_t sp_trace_cb(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    sp_trace_check(avr);
    return when + 23u;
}

static void sp_trace_save(void)
{
    const char *path = getenv("MARG_SIM_SP_TRACE");
    FILE *f = (path != NULL && g_sp_trace.min_sp != 0xFFFFu) ? fopen(path, "wb") : NULL;
    if (f != NULL) {
        fwrite(&g_sp_trace.min_sp, 2, 1, f);
        fwrite(&g_sp_trace.pc, 4, 1, f);
        fwrite(&g_sp_trace.cycle, 8, 1, f);
        fwrite(g_sp_trace.live, 1, 0x8FFu - g_sp_trace.min_sp, f);
        fclose(f);
    }
}

/* The 4-pin module's RES# is an on-board RC network, not an AVR pin: one reset pulse at
 * power-on puts the controller in its datasheet reset state (display off, page addressing;
 * simavr's part also clears its RAM). */
static void board_ssd_power_on(board_t *b)
{
    avr_raise_irq(b->ssd.irq + IRQ_SSD1306_RESET, 1);
    avr_raise_irq(b->ssd.irq + IRQ_SSD1306_RESET, 0);
    avr_raise_irq(b->ssd.irq + IRQ_SSD1306_RESET, 1);
}

static int board_build_avr(board_t *b, uint64_t start_cycle)
{
    struct avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (avr == NULL) {
        fprintf(stderr, "marg-sim: simavr does not know the atmega328p\n");
        return -1;
    }
    /* Development aid, never used by the tests: MARG_SIM_FLASH_KB=64 gives the core more flash
     * than the ATmega328P's 32 KB, to try a feature before the firmware has been made to fit
     * (link it with -Wl,--noinhibit-exec). Everything else stays the 328P. */
    const char *flash_kb = getenv("MARG_SIM_FLASH_KB");
    if (flash_kb != NULL && atoi(flash_kb) > 32 && atoi(flash_kb) <= 128) {
        avr->flashend = (uint32_t)atoi(flash_kb) * 1024u - 1u;
        fprintf(stderr, "marg-sim: development flash of %s KB (not a real ATmega328P)\n",
                flash_kb);
    }
    avr_init(avr);
    avr->frequency = BOARD_F_CPU;
    avr_load_firmware(avr, b->fw);
    avr->frequency = BOARD_F_CPU;  /* the board's crystal, whatever the ELF says */
    avr->gdb_port = 0;
    avr->sleep = board_sleep_noop;
    avr->log = LOG_WARNING;
    avr->cycle = start_cycle;      /* no timer is pending yet: safe to move the clock */
    avr->data[REG_MCUSR] = MCUSR_PORF;
    if (getenv("MARG_SIM_SP_TRACE") != NULL) {
        avr_cycle_timer_register(avr, 23u, sp_trace_cb, NULL);
        avr_register_io_write(avr, 0x5Du, sp_write_cb, NULL);
        avr_register_io_write(avr, 0x5Eu, sp_write_cb, NULL);
    }
    b->avr = avr;
    b->halted = false;
    b->pending_reset = -1;

    eeprom_store_attach(&b->eeprom, avr);
    bus_hub_connect(b->hub, avr);
    b->ssd_live = false;
    bus_hub_set_ssd1306_guard(b->hub, b->cfg.oled);
    if (b->cfg.oled) {
        board_ssd_init_quiet(b);
        avr_connect_irq(bus_hub_port_to_slave(b->hub, b->port_oled),
                        b->ssd.irq + IRQ_SSD1306_TWI_OUT);
        avr_connect_irq(b->ssd.irq + IRQ_SSD1306_TWI_IN,
                        bus_hub_port_from_slave(b->hub, b->port_oled));
        board_ssd_power_on(b);
        b->ssd_live = true;
    }
    if (b->mpu != NULL) {
        mpu_model_power_on(b->mpu, board_now_ns(b));
        mpu9250_part_init(avr, &b->mpu_part, b->mpu);
        board_attach_mpu(b);
    }
    uart_bridge_connect(b->uart, avr);
    memset(&b->reset_io, 0, sizeof(b->reset_io));
    b->reset_io.kind = "board";
    b->reset_io.reset = board_reset_hook;
    avr_register_io(avr, &b->reset_io);
    if (b->host.profile) {
        profile_attach(&b->profile, avr);
    }
    return 0;
}

static void board_destroy_avr(board_t *b)
{
    if (b->avr == NULL) {
        return;
    }
    eeprom_store_capture(&b->eeprom);
    if (b->host.stack) {
        stack_meter_measure(&b->stack, b->avr);
        /* development aid: MARG_SIM_SRAM_DUMP=file writes the SRAM (0x100..0x8ff) at exit, so
         * that the return addresses left below the stack show its deepest call chain */
        sp_trace_save();
        const char *dump = getenv("MARG_SIM_SRAM_DUMP");
        FILE *f = (dump != NULL) ? fopen(dump, "wb") : NULL;
        if (f != NULL) {
            fwrite(&b->avr->data[0x100], 1, 0x800, f);
            fclose(f);
        }
    }
    avr_terminate(b->avr);
    free(b->avr);
    b->avr = NULL;
    b->ssd_live = false;
}

void board_config_default(board_config_t *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->imu = BOARD_IMU_MPU9250;
    cfg->oled = true;
    cfg->int_wired = true;
    cfg->errors_realistic = false;
    cfg->seed = 1;
    cfg->max_time_s = 0.0;
}

int board_open(board_t *b, const char *elf_path, const board_config_t *cfg,
               const board_host_t *host)
{
    memset(b, 0, sizeof(*b));
    b->cfg = *cfg;
    b->host = *host;
    b->elf_path = elf_path;
    b->port_imu = -1;
    b->port_oled = -1;
    g_stderr_level = host->quiet ? LOG_ERROR : LOG_WARNING;
    avr_global_logger_set(board_logger);

    if (host->log_path != NULL) {
        b->log = fopen(host->log_path, "w");
        if (b->log == NULL) {
            perror(host->log_path);
            return -1;
        }
        setvbuf(b->log, NULL, _IOLBF, 0);
        g_log = b->log;
    }
    b->fw = calloc(1, sizeof(*b->fw));
    if (b->fw == NULL || elf_read_firmware(elf_path, b->fw) != 0) {
        fprintf(stderr, "marg-sim: cannot read firmware %s\n", elf_path);
        return -1;
    }
    if (b->fw->mmcu[0] != '\0' && strcmp(b->fw->mmcu, "atmega328p") != 0) {
        fprintf(stderr, "marg-sim: warning: %s is built for %s, simulating an atmega328p\n",
                elf_path, b->fw->mmcu);
    }
    b->stack.start = host->stack_start;
    if (b->stack.start == 0) {
        uint16_t cand[3] = { board_symbol(b->fw, "_end"), board_symbol(b->fw, "__heap_start"),
                             board_symbol(b->fw, "__bss_end") };
        for (int i = 0; i < 3; i++) {
            if (cand[i] > b->stack.start) {
                b->stack.start = cand[i];
            }
        }
    }

    b->phys = physics_new();
    b->hub = bus_hub_new(cfg->seed * 2654435761u + 1u);
    b->uart = uart_bridge_new();
    if (b->phys == NULL || b->hub == NULL || b->uart == NULL) {
        fprintf(stderr, "marg-sim: out of memory\n");
        return -1;
    }
    bus_hub_set_trace(b->hub, board_hub_trace, b);
    b->port_imu = bus_hub_port_add(b->hub, "imu");
    b->port_oled = bus_hub_port_add(b->hub, "oled");
    uart_bridge_set_log(b->uart, b->log);
    uart_bridge_set_line_flag(b->uart, &b->event);
    if (host->interactive) {
        uart_bridge_set_echo(b->uart, UART_ECHO_RAW);
    } else if (host->echo_lines && !host->quiet) {
        uart_bridge_set_echo(b->uart, UART_ECHO_LINES);
    }

    if (eeprom_store_init(&b->eeprom, host->eeprom_path) != 0) {
        return -1;
    }
    b->eeprom.event_flag = &b->event;

    if (cfg->imu != BOARD_IMU_NONE) {
        if (cfg->errors_realistic) {
            mpu_model_config_realistic(&b->mpu_cfg, cfg->seed);
        } else {
            mpu_model_config_ideal(&b->mpu_cfg);
            b->mpu_cfg.seed = cfg->seed;
            if (cfg->errors_noise) {
                /* no bias, scale or iron errors, only the white noise of a real part */
                mpu_model_config_t real;
                mpu_model_config_realistic(&real, cfg->seed);
                b->mpu_cfg.accel_noise_mps2 = real.accel_noise_mps2;
                b->mpu_cfg.gyro_noise_dps = real.gyro_noise_dps;
                b->mpu_cfg.mag_noise_ut = real.mag_noise_ut;
            }
        }
        if (cfg->imu == BOARD_IMU_MPU9255) {
            b->mpu_cfg.who_am_i = 0x73u;
            b->mpu_cfg.has_mag = true;
        } else if (cfg->imu == BOARD_IMU_MPU6500) {
            b->mpu_cfg.who_am_i = 0x70u;
            b->mpu_cfg.has_mag = false;
        } else {
            b->mpu_cfg.who_am_i = 0x71u;
            b->mpu_cfg.has_mag = true;
        }
        b->mpu = mpu_model_new(&b->mpu_cfg, board_truth, b);
        if (b->mpu == NULL) {
            fprintf(stderr, "marg-sim: out of memory\n");
            return -1;
        }
    }
    if (board_build_avr(b, 0) != 0) {
        return -1;
    }
    if (host->png_path != NULL && host->png_every_s > 0.0) {
        b->next_png_ns = (uint64_t)(host->png_every_s * 1e9);
    }
    clock_gettime(CLOCK_MONOTONIC, &b->wall0);
    b->wall_sim0_ns = 0;
    board_log(b, "power on: %s, imu=%s oled=%s int=%s errors=%s seed=%u", elf_path,
              cfg->imu == BOARD_IMU_NONE ? "none" : cfg->imu == BOARD_IMU_MPU9255 ? "mpu9255"
              : cfg->imu == BOARD_IMU_MPU6500 ? "mpu6500" : "mpu9250",
              cfg->oled ? "on" : "off", cfg->int_wired ? "wired" : "unwired",
              cfg->errors_realistic ? "realistic" : cfg->errors_noise ? "noise" : "ideal", (unsigned)cfg->seed);
    return 0;
}

void board_plug(board_t *b, int port, bool plugged)
{
    if (bus_hub_port_is_absent(b->hub, port) == !plugged) {
        return;
    }
    bus_hub_set_port_absent(b->hub, port, !plugged);
    /* unplugged: no power, every register lost; plugged in: the power-on reset. Both are the
     * chip's reset state, the second one restarts its start-up time. */
    if (port == b->port_imu && b->mpu != NULL) {
        mpu_model_power_on(b->mpu, board_now_ns(b));
        mpu9250_part_sync(&b->mpu_part);
    } else if (port == b->port_oled && b->ssd_live) {
        board_ssd_power_on(b);
    }
    board_log(b, "%s %s (%s)", port == b->port_imu ? "imu" : "oled",
              plugged ? "plugged in" : "unplugged", plugged ? "power-on reset" : "no power");
}

void board_oled_view(const board_t *b, oled_view_t *v)
{
    if (b->ssd_live) {
        oled_view_from_ssd1306(&b->ssd, v);
    } else {
        oled_view_blank(v);
    }
}

void board_close(board_t *b)
{
    if (b->avr != NULL && b->host.png_path != NULL) {
        oled_view_t v;
        board_oled_view(b, &v);
        if (png_out_write(b->host.png_path, &v) != 0) {
            fprintf(stderr, "marg-sim: cannot write %s\n", b->host.png_path);
        }
    }
    uart_bridge_flush(b->uart);
    if (bus_hub_stats(b->hub)->ssd1306_refused != 0) {
        fprintf(stderr, "marg-sim: warning: %u SSD1306 control bytes other than 0x00/0x40 were "
                "refused (simavr's part cannot take them)\n",
                (unsigned)bus_hub_stats(b->hub)->ssd1306_refused);
    }
    board_destroy_avr(b);
    if (eeprom_store_save(&b->eeprom) != 0) {
        fprintf(stderr, "marg-sim: cannot save the EEPROM to %s\n", b->eeprom.path);
    }
    if (b->host.stack) {
        stack_meter_print(&b->stack, stdout);
    }
    if (b->host.profile) {
        profile_print(&b->profile, stdout);
        if (b->host.profile_path != NULL) {
            FILE *f = fopen(b->host.profile_path, "w");
            if (f != NULL) {
                profile_print(&b->profile, f);
                fclose(f);
            } else {
                perror(b->host.profile_path);
            }
        }
    }
    fflush(stdout);
    if (b->mpu != NULL) {
        mpu_model_free(b->mpu);
    }
    uart_bridge_free(b->uart);
    bus_hub_free(b->hub);
    physics_free(b->phys);
    if (b->log != NULL) {
        fclose(b->log);
        g_log = NULL;
    }
    free(b->fw);
    b->fw = NULL;
}

void board_power_cycle(board_t *b, double off_s)
{
    uint64_t off_cycles = off_s > 0.0 ? board_ns_to_cycles((uint64_t)(off_s * 1e9)) : 0;
    uint64_t next = b->avr->cycle + off_cycles;
    size_t dropped = uart_bridge_drop_input(b->uart);
    board_log(b, "power off%s", dropped != 0 ? " (unsent input dropped)" : "");
    /* the slaves let go of SDA as the power goes (while the avr_t, the clock of the hub's
     * log line, is still there) */
    bus_hub_power_cycle(b->hub);
    board_destroy_avr(b);
    if (eeprom_store_save(&b->eeprom) != 0) {
        fprintf(stderr, "marg-sim: cannot save the EEPROM to %s\n", b->eeprom.path);
    }
    b->power_cycles++;
    if (board_build_avr(b, next) != 0) {
        fprintf(stderr, "marg-sim: power-on failed\n");
        exit(2);
    }
    board_log(b, "power on (power cycle %u)", (unsigned)b->power_cycles);
}

void board_reset(board_t *b, board_reset_t kind)
{
    b->pending_reset = (int)kind;
    avr_reset(b->avr);
    b->avr->data[REG_MCUSR] = kind == BOARD_RESET_BROWNOUT ? MCUSR_BORF : MCUSR_EXTRF;
    board_log(b, "MCU reset (%s)", kind == BOARD_RESET_BROWNOUT ? "brown-out" : "external");
}

/* ------------------------------------------------------------------ run loop */

static void board_run_cycles(board_t *b, uint64_t stop_cycle)
{
    struct avr_t *avr = b->avr;
    if (b->halted) {
        if (avr->cycle < stop_cycle) {
            avr->cycle = stop_cycle;  /* a halted CPU: time passes, nothing runs */
        }
        return;
    }
    while (avr->cycle < stop_cycle && !b->event) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            break;
        }
    }
}

static uint64_t wall_ns_since(const struct timespec *t0)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    int64_t s = (int64_t)now.tv_sec - (int64_t)t0->tv_sec;
    int64_t ns = (int64_t)now.tv_nsec - (int64_t)t0->tv_nsec;
    int64_t total = s * 1000000000 + ns;
    return total > 0 ? (uint64_t)total : 0;
}

static board_run_t board_after_slice(board_t *b, uint64_t now)
{
    if (b->avr->state == cpu_Crashed) {
        return BOARD_RUN_CRASH;
    }
    if (b->avr->state == cpu_Done && !b->halted) {
        b->halted = true;
        board_note(b, "CPU halted (sleep with interrupts disabled)");
    }
    if (b->eeprom.cut_now) {
        b->eeprom.cut_now = false;
        board_note(b, "power cut after EEPROM byte write %llu",
                   (unsigned long long)b->eeprom.writes_done);
        board_power_cycle(b, 0.0);
    }
    bus_hub_poll(b->hub);
    uart_bridge_pump(b->uart);

    bool host_io = b->host.interactive || b->host.pty;
    int timeout_ms = 0;
    if (b->host.realtime) {
        uint64_t wall = wall_ns_since(&b->wall0);
        uint64_t sim = now - b->wall_sim0_ns;
        if (sim > wall) {
            uint64_t ahead_ms = (sim - wall) / 1000000u;
            timeout_ms = ahead_ms > 20u ? 20 : (int)ahead_ms;
        }
    }
    if (host_io) {
        uart_host_event_t ev = uart_bridge_poll_host(b->uart, timeout_ms);
        if (ev == UART_HOST_QUIT) {
            return BOARD_RUN_QUIT;
        }
        if (ev == UART_HOST_EOF && !b->drain_then_quit) {
            b->drain_then_quit = true;
            b->quit_at_ns = now + 1000000000u;
        }
    } else if (timeout_ms > 0) {
        usleep((useconds_t)timeout_ms * 1000u);
    }
    if (b->drain_then_quit && board_now_ns(b) >= b->quit_at_ns) {
        return BOARD_RUN_QUIT;
    }
    if (b->host.png_path != NULL && b->host.png_every_s > 0.0 && now >= b->next_png_ns) {
        oled_view_t v;
        board_oled_view(b, &v);
        png_out_write(b->host.png_path, &v);
        b->next_png_ns = now + (uint64_t)(b->host.png_every_s * 1e9);
    }
    if (g_stop_requested) {
        return BOARD_RUN_QUIT;
    }
    return BOARD_RUN_TIME;
}

board_run_t board_run(board_t *b, uint64_t until_ns, board_cond_fn cond, void *ctx)
{
    if (cond != NULL && cond(ctx)) {
        return BOARD_RUN_COND;
    }
    bool host_io = b->host.interactive || b->host.pty;
    uint64_t slice_ns = host_io || b->host.realtime ? 1000000u : 20000000u;
    uint64_t max_ns = b->cfg.max_time_s > 0.0 ? (uint64_t)(b->cfg.max_time_s * 1e9) : UINT64_MAX;
    for (;;) {
        uint64_t now = board_now_ns(b);
        if (now >= max_ns) {
            return BOARD_RUN_MAX_TIME;
        }
        if (now >= until_ns) {
            return BOARD_RUN_TIME;
        }
        uint64_t end = until_ns;
        if (end > max_ns) {
            end = max_ns;
        }
        if (end > now + slice_ns) {
            end = now + slice_ns;
        }
        uint64_t hub_ev = bus_hub_next_event_ns(b->hub);
        if (hub_ev > now && hub_ev < end) {
            end = hub_ev;
        }
        b->event = 0;
        board_run_cycles(b, board_ns_to_cycles(end));
        bool had_event = b->event != 0;
        board_run_t r = board_after_slice(b, board_now_ns(b));
        if (r != BOARD_RUN_TIME) {
            return r;
        }
        if (had_event && cond != NULL && cond(ctx)) {
            return BOARD_RUN_COND;
        }
    }
}
