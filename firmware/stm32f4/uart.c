/* USART driver; see uart.h. RM0090 section 30 (USART). */
#include "uart.h"

#include "regs.h"

void uart_init(uart *u, uint32_t base, uint32_t irq, uint32_t pclk_hz, uint32_t baud)
{
    /* Oversampling by 16: BRR = pclk / baud as 12.4 fixed point, rounded. */
    uint32_t div16 = (pclk_hz + baud / 2u) / baud;
    u->base = base;
    u->rx_head = u->rx_tail = u->tx_head = u->tx_tail = 0;
    u->overruns = 0;
    USART_CR1(base) = 0;
    USART_BRR(base) = div16;
    USART_CR1(base) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    nvic_enable(irq);
}

size_t uart_read(uart *u, uint8_t *buf, size_t max)
{
    size_t n = 0;
    while (n < max && u->rx_tail != u->rx_head) {
        buf[n++] = u->rx[u->rx_tail & (UART_RING - 1u)];
        u->rx_tail++;
    }
    return n;
}

/* Move queued bytes to the data register while it is empty; enable the TXE interrupt for
 * the rest. (QEMU's model keeps TXE set and raises no TXE interrupt, so there every byte
 * leaves here at once; on the chip the interrupt sends the rest.) Interrupts masked. */
static void kick(uart *u)
{
    while (u->tx_tail != u->tx_head && (USART_SR(u->base) & USART_SR_TXE)) {
        USART_DR(u->base) = u->tx[u->tx_tail & (UART_RING - 1u)];
        u->tx_tail++;
    }
    if (u->tx_tail != u->tx_head)
        USART_CR1(u->base) |= USART_CR1_TXEIE;
    else
        USART_CR1(u->base) &= ~USART_CR1_TXEIE;
}

int uart_rx_pending(const uart *u)
{
    return u->rx_tail != u->rx_head;
}

void uart_write(uart *u, const uint8_t *buf, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        while (u->tx_head - u->tx_tail >= UART_RING) {
        }
        u->tx[u->tx_head & (UART_RING - 1u)] = buf[i];
        u->tx_head++;
        if (u->tx_head - u->tx_tail == UART_RING || i + 1 == n) {
            irq_disable();
            kick(u);
            irq_enable();
        }
    }
}

void uart_isr(uart *u)
{
    uint32_t sr = USART_SR(u->base);
    if (sr & (USART_SR_RXNE | USART_SR_ORE)) {
        uint8_t byte = (uint8_t)USART_DR(u->base); /* reading DR also clears ORE */
        if (sr & USART_SR_ORE)
            u->overruns++;
        if (u->rx_head - u->rx_tail < UART_RING) {
            u->rx[u->rx_head & (UART_RING - 1u)] = byte;
            u->rx_head++;
        } else {
            u->overruns++;
        }
    }
    if ((sr & USART_SR_TXE) && (USART_CR1(u->base) & USART_CR1_TXEIE))
        kick(u);
}
