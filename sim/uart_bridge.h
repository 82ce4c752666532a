/**
 * @file uart_bridge.h
 * @brief USART0 of the simulated board <-> the host: output lines with their simulated time,
 * paced input (XON/XOFF, SIMAVR.md), terminal (Serial Monitor) and pseudo-terminal.
 *
 * Output: every byte the firmware writes to UDR0 (UART_IRQ_OUTPUT) is assembled into lines
 * (\r dropped, split on \n); a line's time is the instant its \n was written. Lines are kept
 * with absolute indices so a scenario can keep a read cursor.
 * Input: bytes are queued and handed to simavr only while its receive FIFO has room (after
 * UART_IRQ_OUT_XON, until UART_IRQ_OUT_XOFF); simavr then delivers them at its own pace
 * (uart_bridge.c).
 * Bytes queued while the receiver is off wait (a real PC would lose them).
 * Random frames (uart_bridge_noise_start): sent back to back at the wire rate, whatever the
 * firmware does; a frame that finds the receiver's buffer full, or the receiver off, is lost,
 * as on silicon.
 */
#ifndef UART_BRIDGE_H
#define UART_BRIDGE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <simavr/sim_avr.h>

typedef struct {
    uint64_t t_ns;  /**< simulated time of the line's \n */
    char *text;     /**< without \r and \n */
} uart_line_t;

typedef enum {
    UART_ECHO_NONE = 0,  /**< nothing on stdout */
    UART_ECHO_RAW,       /**< bytes to stdout as they come (interactive) */
    UART_ECHO_LINES      /**< complete lines with their time (scenario runs) */
} uart_echo_t;

/** What the host side asked for while polling. */
typedef enum {
    UART_HOST_NONE = 0,
    UART_HOST_QUIT,      /**< Ctrl-C or Ctrl-D on the terminal */
    UART_HOST_EOF        /**< end of a non-terminal stdin */
} uart_host_event_t;

typedef struct uart_bridge uart_bridge_t;

/** The frame format USART0 is set to (asynchronous). */
typedef struct {
    unsigned cycles_per_bit;
    unsigned bits;           /**< start + data + parity + stop */
    double baud;
    uint64_t frame_cycles;
} uart_frame_t;

/** What happened to the frames of uart_bridge_noise_start(). */
typedef struct {
    uint64_t random;         /**< random frames sent */
    uint64_t queued;         /**< queued bytes sent between them, in order */
    uint64_t delivered;      /**< taken by the receiver */
    uint64_t lost_overrun;   /**< lost: the receiver's buffer was full (data overrun) */
    uint64_t lost_rx_off;    /**< lost: the receiver was off (RXEN0 = 0, e.g. after a reset) */
    uint32_t max_waiting;    /**< most characters seen waiting unread when a frame ended */
    uint64_t start_cycle;
    uint64_t end_cycle;      /**< the last frame's end */
} uart_noise_stats_t;

/** @brief New bridge: no echo, no log, receiver not ready. */
uart_bridge_t *uart_bridge_new(void);

/** @brief Free the bridge, its lines and its pseudo-terminal. */
void uart_bridge_free(uart_bridge_t *ub);

/** @brief Hook USART0 of a (new) avr_t and clear simavr's console/poll-sleep flags. */
void uart_bridge_connect(uart_bridge_t *ub, struct avr_t *avr);

/** @brief After any MCU reset: the receiver is off until the firmware enables it again. */
void uart_bridge_mcu_reset(uart_bridge_t *ub);

/** @brief Where output goes on stdout (see uart_echo_t). */
void uart_bridge_set_echo(uart_bridge_t *ub, uart_echo_t mode);

/** @brief Log every output line as "<time> < text", input as "<time> > text" (NULL: off). */
void uart_bridge_set_log(uart_bridge_t *ub, FILE *log);

/** @brief Set *flag = 1 whenever a line completes (the run loop stops its slice). */
void uart_bridge_set_line_flag(uart_bridge_t *ub, int *flag);

/** @brief Queue bytes for the firmware (paced by XON/XOFF). */
void uart_bridge_send(uart_bridge_t *ub, const void *data, size_t len);

/** @brief Bytes queued and not yet handed to simavr. */
size_t uart_bridge_input_pending(const uart_bridge_t *ub);

/** @brief Forget queued input (the board lost power: a real port would drop it too). */
size_t uart_bridge_drop_input(uart_bridge_t *ub);

/** @brief Hand queued bytes to simavr while it has room. */
void uart_bridge_pump(uart_bridge_t *ub);

/** @brief The receiver's frame format from USART0's registers. @return -1 if it is off. */
int uart_bridge_frame_format(const uart_bridge_t *ub, uart_frame_t *f);

/**
 * @brief Put @p frames random bytes (every value, from a splitmix64 stream seeded with
 * @p seed) on the wire, one every @p frame_cycles, back to back, from one frame from now.
 * Queued bytes go out first, between them, in order; the XON pump waits meanwhile. Nothing
 * waits for the firmware: a frame that finds two characters in UDR0 and one in the shift
 * register unread is lost (data overrun), one sent while the receiver is off too. Goes on
 * across MCU resets and power cycles. @return 0, or -1 (no MCU, already running, 0 frames).
 */
int uart_bridge_noise_start(uart_bridge_t *ub, uint64_t frames, uint32_t seed,
                            uint64_t frame_cycles);

/** @brief Nothing queued and nothing waiting unread in simavr's receive FIFO. */
bool uart_bridge_rx_idle(const uart_bridge_t *ub);

/** @brief Whether frames of uart_bridge_noise_start() are still to come. */
bool uart_bridge_noise_active(const uart_bridge_t *ub);

/** @brief The counts of the last (or running) uart_bridge_noise_start(). */
const uart_noise_stats_t *uart_bridge_noise_stats(const uart_bridge_t *ub);

/** @brief Index one past the newest complete line (total lines so far). */
uint64_t uart_bridge_line_end(const uart_bridge_t *ub);

/** @brief The line at absolute @p index, NULL if not there (yet, or trimmed). */
const uart_line_t *uart_bridge_line(const uart_bridge_t *ub, uint64_t index);

/** @brief The incomplete line being received (no \n yet), "" if none. */
const char *uart_bridge_partial(const uart_bridge_t *ub);

/** @brief Free lines before @p keep_from. */
void uart_bridge_trim(uart_bridge_t *ub, uint64_t keep_from);

/* --- host side --- */

/** @brief Read the terminal / stdin (raw mode when it is a terminal). */
bool uart_bridge_use_stdin(uart_bridge_t *ub);

/**
 * @brief Open a pseudo-terminal for the UART; its path goes to @p name and a symlink
 * @p link (if not NULL) points to it. @return 0, or -1 with errno.
 */
int uart_bridge_open_pty(uart_bridge_t *ub, const char *link, char *name, size_t name_len);

/**
 * @brief Move host input into the queue, flush output to stdout / the pty, waiting at most
 * @p timeout_ms for input.
 */
uart_host_event_t uart_bridge_poll_host(uart_bridge_t *ub, int timeout_ms);

/** @brief Flush pending output to stdout and the pty. */
void uart_bridge_flush(uart_bridge_t *ub);

/** @brief Restore the terminal (also done at exit). */
void uart_bridge_restore_terminal(void);

#endif /* UART_BRIDGE_H */
