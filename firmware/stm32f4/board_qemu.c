/*
 * Processor in the loop: the firmware core on QEMU's netduinoplus2 machine (STM32F405RG,
 * Cortex-M4F) with the simulated HAL (sim/: the eq. 2.1 plant computed on the target).
 * QEMU models the USARTs and SysTick of this SoC but neither the encoder mode of the
 * timers nor the DAC, so the encoders and the DAC are the simulated rig's.
 *
 *   USART1 (QEMU -serial #1): the rig protocol
 *   USART2 (QEMU -serial #2): the event log, CSV lines time,event,seq,enabled,dac,status
 * No clock setup: QEMU runs the SoC at 168 MHz from reset and does not model the RCC.
 */
#include <stdint.h>

#include "clock.h"
#include "regs.h"
#include "rig_core.h"
#include "sim_hal.h"
#include "uart.h"

#define CPU_HZ 168000000u

static uart link, log_uart;
static sim_hal sim;

void usart1_handler(void);
void usart1_handler(void)
{
    uart_isr(&link);
}

void usart2_handler(void);
void usart2_handler(void)
{
    uart_isr(&log_uart);
}

static uint32_t q_micros(void *ctx)
{
    (void)ctx;
    return clock_micros();
}

static int q_read_encoders(void *ctx, int32_t *a, int32_t *b)
{
    (void)ctx;
    sim_hal_advance(&sim, clock_micros());
    return sim_hal_read_encoders(&sim, a, b);
}

static void q_write_dac(void *ctx, int16_t code)
{
    (void)ctx;
    sim_hal_write_dac(&sim, code, clock_micros());
}

static void q_motor_enable(void *ctx, int on)
{
    (void)ctx;
    sim_hal_motor_enable(&sim, on, clock_micros());
}

static int q_rig_fault(void *ctx)
{
    (void)ctx;
    return sim_hal_fault(&sim);
}

static size_t q_read(void *ctx, uint8_t *buf, size_t max, uint64_t *peer)
{
    (void)ctx;
    *peer = 0;
    return uart_read(&link, buf, max);
}

static void q_write(void *ctx, const uint8_t *buf, size_t n)
{
    (void)ctx;
    uart_write(&link, buf, n);
}

static char *put_uint(char *p, uint32_t v, int min_digits)
{
    char tmp[10];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v || n < min_digits);
    while (n)
        *p++ = tmp[--n];
    return p;
}

static char *put_int(char *p, int32_t v)
{
    if (v < 0) {
        *p++ = '-';
        return put_uint(p, (uint32_t)(-(v + 1)) + 1u, 1);
    }
    return put_uint(p, (uint32_t)v, 1);
}

static void q_log(void *ctx, const rig_event *e)
{
    static const char *const names[] = {"command", "watchdog", "rig fault", "encoder fault",
                                        "open", "close", "expired", "rejected"};
    char line[80], *p = line;
    const char *s;
    (void)ctx;
    p = put_uint(p, e->time_us / 1000000u, 1);
    *p++ = '.';
    p = put_uint(p, e->time_us % 1000000u, 6);
    *p++ = ',';
    for (s = names[e->kind]; *s;)
        *p++ = *s++;
    *p++ = ',';
    p = put_int(p, e->seq);
    *p++ = ',';
    p = put_int(p, e->enabled);
    *p++ = ',';
    p = put_int(p, e->dac);
    *p++ = ',';
    p = put_uint(p, e->status, 1);
    *p++ = '\n';
    uart_write(&log_uart, (const uint8_t *)line, (size_t)(p - line));
}

static const rig_hal hal = {q_micros, q_read_encoders, q_write_dac, q_motor_enable, q_rig_fault,
                            q_read, q_write, q_log, 0, 0};

/* The initial state, held until the controller takes over: by default that of the HIL tests
 * (tests/test_firmware.py), the pendulum 0.05 rad and the arm 0.1 rad off upright;
 * `make qemu-hanging` builds both links hanging (pi), as the bring-up check needs. */
#ifndef PHI0
#define PHI0 0.05
#endif
#ifndef PSI0
#define PSI0 0.1
#endif

int main(void)
{
    static rig_core rig;
    static const char banner[] = "time,event,seq,enabled,dac,status\n";
    sim_hal_init(&sim);
    (void)sim_hal_set(&sim, "phi0", PHI0);
    (void)sim_hal_set(&sim, "psi0", PSI0);
    clock_init(CPU_HZ);
    uart_init(&link, USART1_BASE, USART1_IRQ, 84000000u, 921600u);
    uart_init(&log_uart, USART2_BASE, USART2_IRQ, 42000000u, 921600u);
    irq_enable();
    uart_write(&log_uart, (const uint8_t *)banner, sizeof banner - 1u);
    rig_init(&rig, &hal);
    for (;;) {
        sim_hal_advance(&sim, clock_micros());
        rig_poll(&rig);
        SLEEP_UNLESS(uart_rx_pending(&link)); /* a received byte or the 1 ms SysTick wakes the loop */
    }
}
