/* Interrupt-driven USART byte transport (RX and TX ring buffers, no DMA) for the STM32F4. */
#ifndef STM32F4_UART_H
#define STM32F4_UART_H

#include <stddef.h>
#include <stdint.h>

#define UART_RING 256u /* power of two */

typedef struct {
    uint32_t base;
    volatile uint8_t rx[UART_RING];
    volatile uint8_t tx[UART_RING];
    volatile uint32_t rx_head, rx_tail, tx_head, tx_tail;
    volatile uint32_t overruns; /* bytes lost: hardware overrun or a full RX ring */
} uart;

/* 8N1 at baud from a peripheral clock of pclk_hz (ignored by QEMU), interrupts enabled. */
void uart_init(uart *u, uint32_t base, uint32_t irq, uint32_t pclk_hz, uint32_t baud);
size_t uart_read(uart *u, uint8_t *buf, size_t max);
/* Whether received bytes are waiting. */
int uart_rx_pending(const uart *u);
/* Queue bytes; waits for room when the TX ring is full (never from an interrupt). */
void uart_write(uart *u, const uint8_t *buf, size_t n);
/* Call from the USART's interrupt handler. */
void uart_isr(uart *u);

#endif
