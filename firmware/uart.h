/**
 * @file uart.h
 * @brief USART0 at 115200 baud 8N1 (U2X, UBRR 16) with interrupt-driven ring buffers.
 */
#ifndef UART_H
#define UART_H

#include <stdbool.h>
#include <stdint.h>

/** Power of two. 128: a MotionCal packet (68 bytes, 5.9 ms on the wire) and more fit while the
 *  loop is busy elsewhere (a correction and a record take up to about 8 ms: 92 bytes). */
#define UART_RX_SIZE 128u
#define UART_TX_SIZE 64u   /**< power of two */

void uart_init(void);

/** @brief Next received byte, or -1 when none is waiting. */
int16_t uart_getc(void);

/** @brief Queue one byte; waits (bounded: 2 ms) while the ring is full. With interrupts on only:
 *  the ring drains by the UDRE interrupt. */
void uart_putc(char c);

/** @brief Queue a RAM string. */
void uart_puts(const char *s);

/** @brief Queue a string held in flash (PSTR). */
void uart_puts_P(const char *s);

/** @brief Free space in the transmit ring, in bytes. */
uint8_t uart_tx_free(void);

/** @brief True when a received byte waits in the ring (call with interrupts off to decide
 * whether to sleep: the RX interrupt cannot slip in between). */
bool uart_rx_pending(void);

/** @brief True (once, then cleared) if received bytes were lost because the ring was full. */
bool uart_rx_overflow_take(void);

#endif /* UART_H */
