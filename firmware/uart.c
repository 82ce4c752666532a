/**
 * @file uart.c
 * @brief USART0, 115200 baud 8N1, interrupt-driven receive and transmit rings (HARDWARE.md 6.2).
 *
 * Rings use free-running uint8_t indices: fill = (uint8_t)(head - tail), slot = index & mask.
 * That is exact because both sizes divide 256, and lets every slot be used. Each index has one
 * writer (RX: head by the ISR, tail by the main code; TX: the other way round) and a uint8_t is
 * read and written in one instruction, so only read-modify-writes shared with an ISR need a
 * critical section.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <util/atomic.h>
#include <util/delay.h>

#include "uart.h"

/* DS "USART0", Table "Examples of UBRRn Settings": U2X0 = 1, UBRR0 = 16 -> 117,647 baud at
 * 16 MHz (+2.1 %), the setting Optiboot uses (HARDWARE.md 6.2). */
#define UART_UBRR_115200_U2X 16u

#define UART_RX_MASK ((uint8_t)(UART_RX_SIZE - 1u))
#define UART_TX_MASK ((uint8_t)(UART_TX_SIZE - 1u))

#if ((UART_RX_SIZE & (UART_RX_SIZE - 1u)) != 0u) || (UART_RX_SIZE > 128u)
#error "UART_RX_SIZE must be a power of two <= 128"
#endif
#if ((UART_TX_SIZE & (UART_TX_SIZE - 1u)) != 0u) || (UART_TX_SIZE > 128u)
#error "UART_TX_SIZE must be a power of two <= 128"
#endif

/* One character is 10 bits = 85 us at 117,647 baud. A wait for a free slot is bounded by a
 * generous 2 ms (about 23 characters) so a stopped transmitter cannot hang us. */
#define UART_WAIT_LIMIT_US 2000u

static volatile uint8_t s_rx_buf[UART_RX_SIZE];
static volatile uint8_t s_rx_head;  /* written by the RX ISR */
static volatile uint8_t s_rx_tail;  /* written by uart_getc */
static volatile bool s_rx_overflow;

static volatile uint8_t s_tx_buf[UART_TX_SIZE];
static volatile uint8_t s_tx_head;  /* written by uart_putc */
static volatile uint8_t s_tx_tail;  /* written by the UDRE ISR (or uart_putc with I = 0) */

void uart_init(void)
{
    /* Called once, after reset: the ring indices and the overflow flag start as .bss, 0. */
    UCSR0B = 0u;

    /* UBRR0H first: writing UBRR0L updates the baud prescaler at once (DS UBRRnL/H). */
    UBRR0H = 0u;
    UBRR0L = UART_UBRR_115200_U2X;
    UCSR0A = _BV(U2X0);
    UCSR0C = (uint8_t)(_BV(UCSZ01) | _BV(UCSZ00));  /* async, 8 data bits, no parity, 1 stop */
    UCSR0B = (uint8_t)(_BV(RXCIE0) | _BV(RXEN0) | _BV(TXEN0));
}

int16_t uart_getc(void)
{
    const uint8_t tail = s_rx_tail;
    if (tail == s_rx_head) {
        return -1;
    }
    const uint8_t c = s_rx_buf[tail & UART_RX_MASK];
    s_rx_tail = (uint8_t)(tail + 1u);
    return (int16_t)c;
}

bool uart_rx_pending(void)
{
    return s_rx_tail != s_rx_head;
}

/*
 * The UDRE ISR frees a slot every 85 us, so a full ring is waited for, bounded (per byte): the
 * bound only matters if the transmitter has stopped, and then the byte is dropped rather than
 * the caller hung. The firmware prints with interrupts on only (never from an interrupt or a
 * critical section): with them off the ring would not drain, and a byte that finds it full is
 * dropped after the bound; one that finds room is queued and leaves once they are on again.
 */
void uart_putc(char c)
{
    uint16_t us = UART_WAIT_LIMIT_US;
    for (;;) {
        const uint8_t head = s_tx_head;
        if ((uint8_t)(head - s_tx_tail) < UART_TX_SIZE) {
            s_tx_buf[head & UART_TX_MASK] = (uint8_t)c;
            /* UCSR0B is outside the sbi/cbi range: its read-modify-write must not interleave
             * with the ISR clearing UDRIE0. */
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
                s_tx_head = (uint8_t)(head + 1u);
                UCSR0B |= _BV(UDRIE0);
            }
            return;
        }
        if (us == 0u) {
            return;
        }
        --us;
        _delay_us(1);
    }
}

void uart_puts(const char *s)
{
    while (*s != '\0') {
        uart_putc(*s);
        ++s;
    }
}

void uart_puts_P(const char *s)
{
    for (;;) {
        const char c = (char)pgm_read_byte(s);
        if (c == '\0') {
            break;
        }
        uart_putc(c);
        ++s;
    }
}

uint8_t uart_tx_free(void)
{
    return (uint8_t)(UART_TX_SIZE - (uint8_t)(s_tx_head - s_tx_tail));
}

bool uart_rx_overflow_take(void)
{
    bool v = false;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        v = s_rx_overflow;
        s_rx_overflow = false;
    }
    return v;
}

ISR(USART_RX_vect)
{
    /* The error flags belong to the byte in UDR0: read UCSR0A first (DS UCSRnA). DOR0 means the
     * hardware already lost a byte, which is reported like a full ring. */
    const uint8_t status = UCSR0A;
    const uint8_t c = UDR0;
    const uint8_t head = s_rx_head;

    bool lost = (status & _BV(DOR0)) != 0u;
    if ((uint8_t)(head - s_rx_tail) >= UART_RX_SIZE) {
        lost = true;
    } else {
        s_rx_buf[head & UART_RX_MASK] = c;
        s_rx_head = (uint8_t)(head + 1u);
    }
    if (lost) {
        s_rx_overflow = true;
    }
}

ISR(USART_UDRE_vect)
{
    uint8_t tail = s_tx_tail;
    const uint8_t head = s_tx_head;
    if (tail != head) {
        UDR0 = s_tx_buf[tail & UART_TX_MASK];
        tail = (uint8_t)(tail + 1u);
        s_tx_tail = tail;
    }
    if (tail == head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);  /* ring empty: stop the interrupt */
    }
}
