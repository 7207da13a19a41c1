/*
 * The few STM32F405/407 and Cortex-M4 registers this firmware uses, from the reference
 * manual RM0090 (memory map, RCC, GPIO, TIM1/TIM3, USART, DAC, IWDG) and the ARMv7-M
 * architecture manual (SysTick, NVIC, SCB). Addresses and bit positions only.
 */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H

#include <stdint.h>

#define REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* RCC */
#define RCC_BASE 0x40023800u
#define RCC_CR REG(RCC_BASE + 0x00u)
#define RCC_PLLCFGR REG(RCC_BASE + 0x04u)
#define RCC_CFGR REG(RCC_BASE + 0x08u)
#define RCC_AHB1ENR REG(RCC_BASE + 0x30u)
#define RCC_APB1ENR REG(RCC_BASE + 0x40u)
#define RCC_APB2ENR REG(RCC_BASE + 0x44u)
#define RCC_CSR REG(RCC_BASE + 0x74u)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_RMVF (1u << 24)

#define FLASH_ACR REG(0x40023C00u)

/* GPIO ports A..E */
#define GPIO_BASE(port) (0x40020000u + 0x400u * (uint32_t)(port))
#define GPIO_MODER(p) REG(GPIO_BASE(p) + 0x00u)
#define GPIO_PUPDR(p) REG(GPIO_BASE(p) + 0x0Cu)
#define GPIO_IDR(p) REG(GPIO_BASE(p) + 0x10u)
#define GPIO_BSRR(p) REG(GPIO_BASE(p) + 0x18u)
#define GPIO_AFR(p, pin) REG(GPIO_BASE(p) + 0x20u + 4u * ((uint32_t)(pin) >> 3))
#define PORT_A 0
#define PORT_B 1
#define PORT_D 3
#define PORT_E 4

/* General-purpose / advanced timers */
#define TIM1_BASE 0x40010000u
#define TIM3_BASE 0x40000400u
#define TIM_CR1(t) REG((t) + 0x00u)
#define TIM_SMCR(t) REG((t) + 0x08u)
#define TIM_CCMR1(t) REG((t) + 0x18u)
#define TIM_CCER(t) REG((t) + 0x20u)
#define TIM_CNT(t) REG((t) + 0x24u)
#define TIM_PSC(t) REG((t) + 0x28u)
#define TIM_ARR(t) REG((t) + 0x2Cu)

/* USART */
#define USART1_BASE 0x40011000u
#define USART2_BASE 0x40004400u
#define USART_SR(u) REG((u) + 0x00u)
#define USART_DR(u) REG((u) + 0x04u)
#define USART_BRR(u) REG((u) + 0x08u)
#define USART_CR1(u) REG((u) + 0x0Cu)
#define USART_SR_ORE (1u << 3)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE (1u << 7)
#define USART_CR1_RE (1u << 2)
#define USART_CR1_TE (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TXEIE (1u << 7)
#define USART_CR1_UE (1u << 13)
#define USART1_IRQ 37u
#define USART2_IRQ 38u

/* DAC */
#define DAC_CR REG(0x40007400u)
#define DAC_DHR12R1 REG(0x40007408u)

/* Independent watchdog */
#define IWDG_KR REG(0x40003000u)
#define IWDG_PR REG(0x40003004u)
#define IWDG_RLR REG(0x40003008u)

/* Cortex-M4 core */
#define SYST_CSR REG(0xE000E010u)
#define SYST_RVR REG(0xE000E014u)
#define SYST_CVR REG(0xE000E018u)
#define NVIC_ISER(n) REG(0xE000E100u + 4u * (n))
#define NVIC_ICER(n) REG(0xE000E180u + 4u * (n))
#define SCB_CPACR REG(0xE000ED88u)
#define SCB_ICSR REG(0xE000ED04u)
#define SCB_ICSR_PENDSTSET (1u << 26)

static inline void nvic_enable(uint32_t irq)
{
    NVIC_ISER(irq >> 5) = 1u << (irq & 31u);
}

static inline void irq_disable(void)
{
    __asm__ volatile("cpsid i" ::: "memory");
}

static inline void irq_enable(void)
{
    __asm__ volatile("cpsie i" ::: "memory");
}

static inline void wait_for_interrupt(void)
{
    __asm__ volatile("wfi");
}

/* Sleep until an interrupt unless more_work(): with interrupts masked around the test, a byte
 * that arrives between the check and WFI still wakes the core (WFI returns on a pending
 * interrupt even when PRIMASK masks it), and its handler runs at irq_enable. */
#define SLEEP_UNLESS(more_work)      \
    do {                             \
        irq_disable();               \
        if (!(more_work))            \
            wait_for_interrupt();    \
        irq_enable();                \
    } while (0)

#endif
