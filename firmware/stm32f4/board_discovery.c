/*
 * STM32F407 Discovery (STM32F407VG) board HAL, register level (RM0090), and main().
 *
 *   arm encoder (GetA)       TIM1 encoder mode: PE9 = A (TIM1_CH1, AF1), PE11 = B (TIM1_CH2, AF1)
 *   pendulum encoder (GetB)  TIM3 encoder mode: PB4 = A (TIM3_CH1, AF2), PB5 = B (TIM3_CH2, AF2)
 *   motor voltage            DAC channel 1 on PA4 (0 .. VREF+, mid-scale = 0 V; external +-5 V stage);
 *                            PA4 also reaches the on-board CS43L22's LRCK input: PD4 low holds it in reset
 *   driver enable            PD0 push-pull output, high = enabled (external pull-down: off in reset)
 *   driver fault             PD1 input with pull-up, low = fault (open-drain FAULT of the driver)
 *   encoder alarm            PD2 input with pull-up, low = line receiver alarm (leave open if none)
 *   protocol UART            USART2: PA2 = TX, PA3 = RX (AF7), 921600 Bd 8N1
 *   clocks                   8 MHz crystal -> PLL 168 MHz; APB1 42 MHz, APB2 84 MHz; SysTick 1 ms
 *   independent watchdog     IWDG ~20 ms: a hung main loop resets the MCU (outputs off)
 * See docs/firmware.md for the wiring.
 */
#include <stdint.h>

#include "clock.h"
#include "regs.h"
#include "rig_core.h"
#include "uart.h"

#define CPU_HZ 168000000u
#define APB1_HZ 42000000u
#define BAUD 921600u
#define COUNTS_PER_TURN 16384u /* 4096-line encoders, x4 quadrature decoding: 14 bits */

static uart link;

void usart2_handler(void);
void usart2_handler(void)
{
    uart_isr(&link);
}

static void pin_mode(int port, unsigned pin, uint32_t mode, uint32_t pull, uint32_t af)
{
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << (2u * pin))) | (mode << (2u * pin));
    GPIO_PUPDR(port) = (GPIO_PUPDR(port) & ~(3u << (2u * pin))) | (pull << (2u * pin));
    GPIO_AFR(port, pin) = (GPIO_AFR(port, pin) & ~(0xFu << (4u * (pin & 7u)))) | (af << (4u * (pin & 7u)));
}
#define MODE_IN 0u
#define MODE_OUT 1u
#define MODE_AF 2u
#define MODE_ANALOG 3u
#define PULL_NONE 0u
#define PULL_UP 1u

static void clocks_168mhz(void)
{
    RCC_CR |= RCC_CR_HSEON;
    while (!(RCC_CR & RCC_CR_HSERDY)) {
    }
    /* PLL from HSE: M = 8, N = 336, P = 2 (168 MHz), Q = 7 (48 MHz) */
    RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
    RCC_CR |= RCC_CR_PLLON;
    while (!(RCC_CR & RCC_CR_PLLRDY)) {
    }
    FLASH_ACR = 5u | (1u << 8) | (1u << 9) | (1u << 10); /* 5 wait states, prefetch, I and D cache */
    RCC_CFGR = (5u << 10) | (4u << 13) | 2u;              /* APB1 /4, APB2 /2, SYSCLK = PLL */
    while (((RCC_CFGR >> 2) & 3u) != 2u) {
    }
}

static void encoder_timer(uint32_t tim)
{
    TIM_CR1(tim) = 0;
    TIM_PSC(tim) = 0;
    TIM_ARR(tim) = COUNTS_PER_TURN - 1u;               /* wraps once per turn */
    TIM_CCMR1(tim) = 1u | (3u << 4) | (1u << 8) | (3u << 12); /* CC1S = TI1, CC2S = TI2, filter N = 8 */
    TIM_CCER(tim) = 0;                                  /* both inputs non-inverted, rising */
    TIM_SMCR(tim) = 3u;                                 /* encoder mode 3: count on both edges of both */
    TIM_CNT(tim) = 0;                                   /* power up with both links hanging: counts 0 */
    TIM_CR1(tim) = 1u;
}

static int32_t signed_count(uint32_t cnt)
{
    int32_t c = (int32_t)(cnt & (COUNTS_PER_TURN - 1u));
    return c >= (int32_t)(COUNTS_PER_TURN / 2u) ? c - (int32_t)COUNTS_PER_TURN : c;
}

static uint32_t b_micros(void *ctx)
{
    (void)ctx;
    return clock_micros();
}

static int b_read_encoders(void *ctx, int32_t *a, int32_t *b)
{
    (void)ctx;
    if (!(GPIO_IDR(PORT_D) & (1u << 2)))
        return -1; /* line receiver alarm: a broken or unplugged encoder cable */
    *a = signed_count(TIM_CNT(TIM1_BASE));
    *b = signed_count(TIM_CNT(TIM3_BASE));
    return 0;
}

static void b_write_dac(void *ctx, int16_t code)
{
    (void)ctx;
    DAC_DHR12R1 = (uint32_t)(code + 2048); /* -2048 .. 2047 -> 0 .. 4095, mid-scale = 0 V */
}

static void b_motor_enable(void *ctx, int on)
{
    (void)ctx;
    GPIO_BSRR(PORT_D) = on ? 1u : (1u << 16);
}

static int b_rig_fault(void *ctx)
{
    (void)ctx;
    return !(GPIO_IDR(PORT_D) & (1u << 1));
}

static size_t b_read(void *ctx, uint8_t *buf, size_t max, uint64_t *peer)
{
    (void)ctx;
    *peer = 0;
    return uart_read(&link, buf, max);
}

static void b_write(void *ctx, const uint8_t *buf, size_t n)
{
    (void)ctx;
    uart_write(&link, buf, n);
}

static const rig_hal hal = {b_micros, b_read_encoders, b_write_dac, b_motor_enable, b_rig_fault,
                            b_read, b_write, 0, 0, 0};

int main(void)
{
    static rig_core rig;
    clocks_168mhz();
    RCC_AHB1ENR |= (1u << PORT_A) | (1u << PORT_B) | (1u << PORT_D) | (1u << PORT_E);
    RCC_APB1ENR |= (1u << 1) | (1u << 17) | (1u << 29); /* TIM3, USART2, DAC */
    RCC_APB2ENR |= 1u << 0;                              /* TIM1 */
    /* outputs safe first: driver disabled, DAC at mid-scale (0 V) */
    GPIO_BSRR(PORT_D) = 1u << 16;
    pin_mode(PORT_D, 0, MODE_OUT, PULL_NONE, 0);
    GPIO_BSRR(PORT_D) = 1u << (16 + 4); /* CS43L22 audio codec in reset: PA4 is ours */
    pin_mode(PORT_D, 4, MODE_OUT, PULL_NONE, 0);
    pin_mode(PORT_A, 4, MODE_ANALOG, PULL_NONE, 0);
    DAC_DHR12R1 = 2048u;
    DAC_CR = 1u; /* channel 1 enabled, output buffer on */
    pin_mode(PORT_D, 1, MODE_IN, PULL_UP, 0);
    pin_mode(PORT_D, 2, MODE_IN, PULL_UP, 0);
    pin_mode(PORT_E, 9, MODE_AF, PULL_UP, 1);
    pin_mode(PORT_E, 11, MODE_AF, PULL_UP, 1);
    pin_mode(PORT_B, 4, MODE_AF, PULL_UP, 2);
    pin_mode(PORT_B, 5, MODE_AF, PULL_UP, 2);
    encoder_timer(TIM1_BASE);
    encoder_timer(TIM3_BASE);
    pin_mode(PORT_A, 2, MODE_AF, PULL_NONE, 7);
    pin_mode(PORT_A, 3, MODE_AF, PULL_UP, 7);
    clock_init(CPU_HZ);
    uart_init(&link, USART2_BASE, USART2_IRQ, APB1_HZ, BAUD);
    /* IWDG: LSI ~32 kHz / 4 = 8 kHz, reload 160: ~20 ms */
    IWDG_KR = 0x5555u;
    IWDG_PR = 0u;
    IWDG_RLR = 160u;
    IWDG_KR = 0xCCCCu;
    rig_init(&rig, &hal);
    irq_enable();
    for (;;) {
        IWDG_KR = 0xAAAAu;
        rig_poll(&rig);
        SLEEP_UNLESS(uart_rx_pending(&link)); /* a received byte or the 1 ms SysTick wakes the loop */
    }
}
