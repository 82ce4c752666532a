/*
 * uart_bridge.c - USART0 <-> host (see uart_bridge.h).
 *
 * simavr 1.6 (simavr/sim/avr_uart.c): UART_IRQ_OUTPUT carries each byte written to UDR0;
 * UART_IRQ_OUT_XON is raised on every status poll and UDR0 read that finds the receive FIFO
 * empty (so its callback must stay cheap); UART_IRQ_OUT_XOFF(1) when the FIFO is full. The
 * FIFO holds 63 bytes and is drained at the configured baud rate. Random frames
 * (send_random) bypass XON/XOFF: a cycle timer raises UART_IRQ_INPUT once per frame time.
 */
#include "uart_bridge.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/sim_time.h>

#define LINE_MAX_LEN 4096u
#define OUTBUF_MAX   65536u

/* USART0 of the ATmega328P (DS "Register Description"): data addresses and bits */
#define REG_UCSR0A 0xC0u
#define REG_UCSR0B 0xC1u
#define REG_UCSR0C 0xC2u
#define REG_UBRR0L 0xC4u
#define REG_UBRR0H 0xC5u
#define BIT_U2X0   0x02u  /* UCSR0A */
#define BIT_RXEN0  0x10u  /* UCSR0B */
#define BIT_UCSZ02 0x04u  /* UCSR0B */
#define BIT_UPM01  0x20u  /* UCSR0C: parity on */
#define BIT_USBS0  0x08u  /* UCSR0C: two stop bits */

/* simavr works out the receiver's frame time only when UBRR0L is written, from U2X0 and the
 * character size at that moment, and counts a parity bit that is not there: the firmware sets
 * U2X0 after UBRR0L, so simavr hands it a received byte every 2,992 cycles (5,348 a second)
 * instead of every 1,360 (11,765). XON-paced input does not mind; random frames at the wire
 * rate would mostly be lost by that alone. While they run, the receiver is given the true
 * frame time (set again at every frame: a reset and the firmware's set-up recompute it). */

/* The receiver of the ATmega328P holds two received characters in UDR0 (a two-level FIFO)
 * and a third in its shift register; the next frame while all three wait is lost (DS "Data
 * OverRun"). simavr's receive FIFO holds the characters that have arrived and not been read,
 * so a frame that finds this many there is lost, whatever room simavr's 63 bytes still have. */
#define UB_RX_HOLD 3u

struct uart_bridge {
    struct avr_t *avr;
    avr_irq_t *uart_in;
    bool rx_ready;

    uint8_t *in;             /* input queue */
    size_t in_head;
    size_t in_len;
    size_t in_cap;

    uart_line_t *lines;      /* lines[i] has absolute index base + i */
    size_t nlines;
    size_t lines_cap;
    uint64_t base;
    char partial[LINE_MAX_LEN + 1];
    size_t partial_len;
    int *line_flag;

    uart_echo_t echo;
    FILE *log;

    /* send_random: frames on the wire at their own rate (uart_bridge_noise_start) */
    avr_uart_t *usart;       /* simavr's USART0, for the fill of its receive FIFO */
    bool noise_on;
    uint64_t noise_frame;    /* cycles per frame */
    uint64_t noise_left;     /* random frames still to send */
    uint64_t noise_state;    /* PRNG */
    avr_cycle_count_t usart_frame_saved;  /* simavr's own frame time, given back at the end */
    uart_noise_stats_t noise;

    bool stdin_on;
    bool stdin_tty;
    int pty_master;
    int pty_slave;
    uint8_t out_stdout[OUTBUF_MAX];
    size_t out_stdout_len;
    uint8_t out_pty[OUTBUF_MAX];
    size_t out_pty_len;
};

static struct termios term_saved;
static bool term_is_raw;

static double ub_now_s(const uart_bridge_t *ub)
{
    if (ub->avr == NULL) {
        return 0.0;
    }
    return (double)avr_cycles_to_nsec(ub->avr, ub->avr->cycle) / 1e9;
}

/* ------------------------------------------------------------------ output side */

static void ub_line_done(uart_bridge_t *ub)
{
    if (ub->nlines == ub->lines_cap) {
        size_t cap = ub->lines_cap != 0 ? ub->lines_cap * 2 : 256;
        uart_line_t *grown = realloc(ub->lines, cap * sizeof(*grown));
        if (grown == NULL) {
            ub->partial_len = 0;
            return;
        }
        ub->lines = grown;
        ub->lines_cap = cap;
    }
    ub->partial[ub->partial_len] = '\0';
    uart_line_t *l = &ub->lines[ub->nlines];
    l->t_ns = avr_cycles_to_nsec(ub->avr, ub->avr->cycle);
    l->text = strdup(ub->partial);
    if (l->text == NULL) {
        ub->partial_len = 0;
        return;
    }
    ub->nlines++;
    ub->partial_len = 0;
    ub->partial[0] = '\0';
    if (ub->log != NULL) {
        fprintf(ub->log, "%12.6f < %s\n", (double)l->t_ns / 1e9, l->text);
    }
    if (ub->echo == UART_ECHO_LINES) {
        printf("[%10.6f] %s\n", (double)l->t_ns / 1e9, l->text);
    }
    if (ub->line_flag != NULL) {
        *ub->line_flag = 1;
    }
}

static void ub_out_append(uint8_t *buf, size_t *len, uint8_t c)
{
    if (*len < OUTBUF_MAX) {
        buf[(*len)++] = c;
    }
}

static void ub_output_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    uart_bridge_t *ub = param;
    uint8_t c = (uint8_t)value;
    if (ub->echo == UART_ECHO_RAW) {
        ub_out_append(ub->out_stdout, &ub->out_stdout_len, c);
    }
    if (ub->pty_master >= 0) {
        ub_out_append(ub->out_pty, &ub->out_pty_len, c);
    }
    if (c == '\r') {
        return;
    }
    if (c == '\n') {
        ub_line_done(ub);
        return;
    }
    ub->partial[ub->partial_len++] = (char)c;
    ub->partial[ub->partial_len] = '\0';
    if (ub->partial_len >= LINE_MAX_LEN) {
        ub_line_done(ub);
    }
}

/* ------------------------------------------------------------------ input side */

static void ub_xon_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    uart_bridge_t *ub = param;
    ub->rx_ready = true;
    if (ub->in_len != 0) {
        uart_bridge_pump(ub);
    }
}

static void ub_xoff_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    uart_bridge_t *ub = param;
    if (value) {
        ub->rx_ready = false;
    }
}

void uart_bridge_pump(uart_bridge_t *ub)
{
    /* while random frames are on the wire, queued bytes go out between them, in order */
    while (!ub->noise_on && ub->rx_ready && ub->in_len != 0 && ub->uart_in != NULL) {
        uint8_t c = ub->in[ub->in_head];
        ub->in_head = (ub->in_head + 1) % ub->in_cap;
        ub->in_len--;
        avr_raise_irq(ub->uart_in, c);  /* may raise XOFF, which stops the loop */
    }
}

void uart_bridge_send(uart_bridge_t *ub, const void *data, size_t len)
{
    const uint8_t *p = data;
    if (ub->in_len + len > ub->in_cap) {
        size_t cap = ub->in_cap != 0 ? ub->in_cap : 1024;
        while (cap < ub->in_len + len) {
            cap *= 2;
        }
        uint8_t *grown = malloc(cap);
        if (grown == NULL) {
            return;
        }
        for (size_t i = 0; i < ub->in_len; i++) {
            grown[i] = ub->in[(ub->in_head + i) % ub->in_cap];
        }
        free(ub->in);
        ub->in = grown;
        ub->in_cap = cap;
        ub->in_head = 0;
    }
    for (size_t i = 0; i < len; i++) {
        ub->in[(ub->in_head + ub->in_len) % ub->in_cap] = p[i];
        ub->in_len++;
    }
    if (ub->log != NULL && len != 0) {
        fprintf(ub->log, "%12.6f > ", ub_now_s(ub));
        for (size_t i = 0; i < len; i++) {
            if (p[i] >= 0x20 && p[i] < 0x7F && p[i] != '\\') {
                fputc(p[i], ub->log);
            } else if (p[i] == '\r') {
                fputs("\\r", ub->log);
            } else if (p[i] == '\n') {
                fputs("\\n", ub->log);
            } else {
                fprintf(ub->log, "\\x%02x", p[i]);
            }
        }
        fputc('\n', ub->log);
    }
    uart_bridge_pump(ub);
}

size_t uart_bridge_drop_input(uart_bridge_t *ub)
{
    size_t n = ub->in_len;
    ub->in_len = 0;
    ub->in_head = 0;
    return n;
}

size_t uart_bridge_input_pending(const uart_bridge_t *ub)
{
    return ub->in_len;
}

/* ------------------------------------------------------------------ random frames */

/* splitmix64 (Steele, Lea, Flood 2014): any seed, 0 included, gives a full-period stream */
static uint8_t ub_noise_byte(uart_bridge_t *ub)
{
    uint64_t z = (ub->noise_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (uint8_t)(z >> 56);
}

static avr_uart_t *ub_find_usart0(struct avr_t *avr)
{
    for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
        if (io->kind != NULL && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == '0') {
            return (avr_uart_t *)io;
        }
    }
    return NULL;
}

/* One frame whose stop bit ends now: into the receiver, or lost as on silicon. */
static void ub_wire_frame(uart_bridge_t *ub, uint8_t c)
{
    if ((ub->avr->data[REG_UCSR0B] & BIT_RXEN0) == 0u || ub->usart == NULL) {
        ub->noise.lost_rx_off++;  /* the receiver is off: nothing samples the line */
        return;
    }
    ub->usart->cycles_per_byte = ub->noise_frame;
    const uart_fifo_t *q = &ub->usart->input;  /* fifo_declare.h: read and write cursors */
    uint32_t waiting = ((uint32_t)q->write + uart_fifo_fifo_size - q->read)
                       & (uart_fifo_fifo_size - 1u);
    if (waiting > ub->noise.max_waiting) {
        ub->noise.max_waiting = waiting;
    }
    if (waiting >= UB_RX_HOLD) {
        ub->noise.lost_overrun++;
        return;
    }
    avr_raise_irq(ub->uart_in, c);
    ub->noise.delivered++;
}

static avr_cycle_count_t ub_noise_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    uart_bridge_t *ub = param;
    if (!ub->noise_on) {
        return 0;
    }
    if (ub->in_len != 0) {
        /* bytes queued before (or typed during) the noise keep their place on the wire */
        uint8_t c = ub->in[ub->in_head];
        ub->in_head = (ub->in_head + 1) % ub->in_cap;
        ub->in_len--;
        ub->noise.queued++;
        ub_wire_frame(ub, c);
    } else {
        ub_wire_frame(ub, ub_noise_byte(ub));
        ub->noise.random++;
        ub->noise_left--;
    }
    if (ub->noise_left == 0 && ub->in_len == 0) {
        ub->noise_on = false;
        ub->noise.end_cycle = when;
        if (ub->usart != NULL) {
            ub->usart->cycles_per_byte = ub->usart_frame_saved;
        }
        return 0;
    }
    return when + ub->noise_frame;
}

static void ub_noise_arm(uart_bridge_t *ub)
{
    if (ub->noise_on && ub->avr != NULL) {
        avr_cycle_timer_register(ub->avr, ub->noise_frame, ub_noise_timer, ub);
    }
}

int uart_bridge_frame_format(const uart_bridge_t *ub, uart_frame_t *f)
{
    if (ub->avr == NULL) {
        return -1;
    }
    const uint8_t *d = ub->avr->data;
    if ((d[REG_UCSR0B] & BIT_RXEN0) == 0u || (d[REG_UCSR0C] & 0xC0u) != 0u) {
        return -1;  /* receiver off, or not asynchronous */
    }
    static const uint8_t data_bits[8] = { 5, 6, 7, 8, 8, 8, 8, 9 };  /* DS Table UCSZn */
    unsigned ucsz = ((d[REG_UCSR0C] >> 1) & 3u) | ((d[REG_UCSR0B] & BIT_UCSZ02) ? 4u : 0u);
    unsigned ubrr = ((unsigned)(d[REG_UBRR0H] & 0x0Fu) << 8) | d[REG_UBRR0L];
    /* DS "Internal Clock Generation": f_bit = f_osc / (16 (UBRR + 1)), or 8 with U2X0 */
    f->cycles_per_bit = (ubrr + 1u) * ((d[REG_UCSR0A] & BIT_U2X0) ? 8u : 16u);
    f->bits = 1u + data_bits[ucsz] + ((d[REG_UCSR0C] & BIT_UPM01) ? 1u : 0u)
              + ((d[REG_UCSR0C] & BIT_USBS0) ? 2u : 1u);
    f->baud = (double)ub->avr->frequency / (double)f->cycles_per_bit;
    f->frame_cycles = (uint64_t)f->cycles_per_bit * f->bits;
    return 0;
}

int uart_bridge_noise_start(uart_bridge_t *ub, uint64_t frames, uint32_t seed,
                            uint64_t frame_cycles)
{
    /* frames = 0: only the bytes queued (before, or until the first frame's time), at the
     * wire rate */
    if (ub->avr == NULL || ub->noise_on || frame_cycles == 0) {
        return -1;
    }
    memset(&ub->noise, 0, sizeof(ub->noise));
    ub->noise.start_cycle = ub->avr->cycle;
    ub->noise_on = true;
    ub->noise_frame = frame_cycles;
    ub->noise_left = frames;
    ub->noise_state = seed;
    ub->usart_frame_saved = ub->usart != NULL ? ub->usart->cycles_per_byte : 0;
    ub_noise_arm(ub);
    if (ub->log != NULL) {
        fprintf(ub->log, "%12.6f * send_random: %llu random bytes, seed %u, one every %llu "
                "cycles\n",
                ub_now_s(ub), (unsigned long long)frames, (unsigned)seed,
                (unsigned long long)frame_cycles);
    }
    return 0;
}

bool uart_bridge_rx_idle(const uart_bridge_t *ub)
{
    if (ub->in_len != 0) {
        return false;
    }
    return ub->usart == NULL || ub->usart->input.read == ub->usart->input.write;
}

bool uart_bridge_noise_active(const uart_bridge_t *ub)
{
    return ub->noise_on;
}

const uart_noise_stats_t *uart_bridge_noise_stats(const uart_bridge_t *ub)
{
    return &ub->noise;
}

/* ------------------------------------------------------------------ lifecycle */

uart_bridge_t *uart_bridge_new(void)
{
    uart_bridge_t *ub = calloc(1, sizeof(*ub));
    if (ub == NULL) {
        return NULL;
    }
    ub->pty_master = -1;
    ub->pty_slave = -1;
    return ub;
}

void uart_bridge_free(uart_bridge_t *ub)
{
    if (ub == NULL) {
        return;
    }
    for (size_t i = 0; i < ub->nlines; i++) {
        free(ub->lines[i].text);
    }
    free(ub->lines);
    free(ub->in);
    if (ub->pty_master >= 0) {
        close(ub->pty_master);
    }
    if (ub->pty_slave >= 0) {
        close(ub->pty_slave);
    }
    free(ub);
}

void uart_bridge_connect(uart_bridge_t *ub, struct avr_t *avr)
{
    ub->avr = avr;
    ub->rx_ready = false;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    ub->uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            ub_output_notify, ub);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            ub_xon_notify, ub);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            ub_xoff_notify, ub);
    ub->usart = ub_find_usart0(avr);
    ub_noise_arm(ub);  /* a power cycle does not stop the sender */
    /* a line cut by the power cycle ends there */
    if (ub->partial_len != 0) {
        ub_line_done(ub);
    }
}

void uart_bridge_mcu_reset(uart_bridge_t *ub)
{
    ub->rx_ready = false;
    ub_noise_arm(ub);  /* avr_reset() emptied the cycle-timer pool; the sender goes on */
}

void uart_bridge_set_echo(uart_bridge_t *ub, uart_echo_t mode)
{
    ub->echo = mode;
}

void uart_bridge_set_log(uart_bridge_t *ub, FILE *log)
{
    ub->log = log;
}

void uart_bridge_set_line_flag(uart_bridge_t *ub, int *flag)
{
    ub->line_flag = flag;
}

uint64_t uart_bridge_line_end(const uart_bridge_t *ub)
{
    return ub->base + ub->nlines;
}

const uart_line_t *uart_bridge_line(const uart_bridge_t *ub, uint64_t index)
{
    if (index < ub->base || index >= ub->base + ub->nlines) {
        return NULL;
    }
    return &ub->lines[index - ub->base];
}

const char *uart_bridge_partial(const uart_bridge_t *ub)
{
    return ub->partial;
}

void uart_bridge_trim(uart_bridge_t *ub, uint64_t keep_from)
{
    if (keep_from <= ub->base) {
        return;
    }
    size_t drop = (size_t)(keep_from - ub->base);
    if (drop > ub->nlines) {
        drop = ub->nlines;
    }
    for (size_t i = 0; i < drop; i++) {
        free(ub->lines[i].text);
    }
    memmove(ub->lines, ub->lines + drop, (ub->nlines - drop) * sizeof(*ub->lines));
    ub->nlines -= drop;
    ub->base += drop;
}

/* ------------------------------------------------------------------ host side */

void uart_bridge_restore_terminal(void)
{
    if (term_is_raw) {
        tcsetattr(STDIN_FILENO, TCSANOW, &term_saved);
        term_is_raw = false;
    }
}

bool uart_bridge_use_stdin(uart_bridge_t *ub)
{
    ub->stdin_on = true;
    ub->stdin_tty = isatty(STDIN_FILENO) != 0;
    if (ub->stdin_tty && !term_is_raw && tcgetattr(STDIN_FILENO, &term_saved) == 0) {
        struct termios t = term_saved;
        /* byte at a time, no echo, Ctrl-C/Ctrl-D arrive as bytes; Enter stays \r.
         * Output processing is kept so harness messages ending in \n still return. */
        t.c_lflag &= (tcflag_t)~(ICANON | ECHO | ISIG | IEXTEN);
        t.c_iflag &= (tcflag_t)~(ICRNL | INLCR | IGNCR | IXON);
        t.c_cc[VMIN] = 1;
        t.c_cc[VTIME] = 0;
        if (tcsetattr(STDIN_FILENO, TCSANOW, &t) == 0) {
            term_is_raw = true;
            atexit(uart_bridge_restore_terminal);
        }
    }
    return ub->stdin_tty;
}

int uart_bridge_open_pty(uart_bridge_t *ub, const char *link, char *name, size_t name_len)
{
    int m = -1;
    int s = -1;
    char path[256];
    if (openpty(&m, &s, path, NULL, NULL) != 0) {
        return -1;
    }
    struct termios t;
    if (tcgetattr(s, &t) == 0) {
        cfmakeraw(&t);
        tcsetattr(s, TCSANOW, &t);
    }
    int fl = fcntl(m, F_GETFL);
    fcntl(m, F_SETFL, fl | O_NONBLOCK);
    ub->pty_master = m;
    ub->pty_slave = s;  /* kept open: a client may come and go without a hang-up */
    snprintf(name, name_len, "%s", path);
    if (link != NULL) {
        unlink(link);
        if (symlink(path, link) != 0) {
            return 0;  /* the pty works without the link */
        }
    }
    return 0;
}

static void ub_write_all(int fd, uint8_t *buf, size_t *len, bool drop_on_block)
{
    size_t off = 0;
    while (off < *len) {
        ssize_t n = write(fd, buf + off, *len - off);
        if (n > 0) {
            off += (size_t)n;
            continue;
        }
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (drop_on_block) {
            break;  /* nobody reads the pty: drop, like a closed Serial Monitor */
        }
        if (n < 0 && errno == EAGAIN) {
            struct pollfd p = { fd, POLLOUT, 0 };
            poll(&p, 1, 100);
            continue;
        }
        break;
    }
    *len = 0;
}

void uart_bridge_flush(uart_bridge_t *ub)
{
    if (ub->out_stdout_len != 0) {
        fflush(stdout);
        ub_write_all(STDOUT_FILENO, ub->out_stdout, &ub->out_stdout_len, false);
    }
    if (ub->out_pty_len != 0 && ub->pty_master >= 0) {
        ub_write_all(ub->pty_master, ub->out_pty, &ub->out_pty_len, true);
    }
    if (ub->echo == UART_ECHO_LINES) {
        fflush(stdout);
    }
}

uart_host_event_t uart_bridge_poll_host(uart_bridge_t *ub, int timeout_ms)
{
    uart_bridge_flush(ub);
    struct pollfd fds[2];
    int n = 0;
    int i_stdin = -1;
    int i_pty = -1;
    if (ub->stdin_on) {
        fds[n].fd = STDIN_FILENO;
        fds[n].events = POLLIN;
        fds[n].revents = 0;
        i_stdin = n++;
    }
    if (ub->pty_master >= 0) {
        fds[n].fd = ub->pty_master;
        fds[n].events = POLLIN;
        fds[n].revents = 0;
        i_pty = n++;
    }
    if (n == 0) {
        return UART_HOST_NONE;
    }
    if (poll(fds, (nfds_t)n, timeout_ms) <= 0) {
        return UART_HOST_NONE;
    }
    uart_host_event_t ev = UART_HOST_NONE;
    uint8_t buf[512];
    if (i_stdin >= 0 && (fds[i_stdin].revents & (POLLIN | POLLHUP | POLLERR))) {
        ssize_t r = read(STDIN_FILENO, buf, sizeof(buf));
        if (r == 0 || (r < 0 && errno != EINTR && errno != EAGAIN)) {
            ub->stdin_on = false;
            ev = ub->stdin_tty ? UART_HOST_QUIT : UART_HOST_EOF;
        } else if (r > 0) {
            size_t keep = 0;
            for (ssize_t k = 0; k < r; k++) {
                if (ub->stdin_tty && (buf[k] == 0x03 || buf[k] == 0x04)) {
                    ev = UART_HOST_QUIT;  /* Ctrl-C, Ctrl-D */
                    break;
                }
                buf[keep++] = buf[k];
            }
            uart_bridge_send(ub, buf, keep);
        }
    }
    if (i_pty >= 0 && (fds[i_pty].revents & POLLIN)) {
        ssize_t r = read(ub->pty_master, buf, sizeof(buf));
        if (r > 0) {
            uart_bridge_send(ub, buf, (size_t)r);
        }
    }
    return ev;
}
