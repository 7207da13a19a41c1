/* Reset and vector table for the STM32F405/407 (Cortex-M4F): copy .data, zero .bss, enable the FPU, main(). */
#include <stdint.h>

#include "regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(void);
void reset_handler(void);
void default_handler(void);
void systick_handler(void);
void usart1_handler(void);
void usart2_handler(void);

void default_handler(void)
{
    /* An unexpected exception: stop here, quietly (SysTick and every interrupt off, so the
     * core sleeps rather than spins); the independent watchdog (board build) resets the
     * MCU, and the reset state of the pins leaves the motor driver disabled. */
    uint32_t i;
    irq_disable();
    SYST_CSR = 0;
    for (i = 0; i < 8u; i++)
        NVIC_ICER(i) = 0xFFFFFFFFu;
    for (;;)
        wait_for_interrupt();
}

void reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata)
        *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;)
        *dst++ = 0;
    SCB_CPACR |= 0xFu << 20; /* CP10, CP11 full access: the FPU */
    __asm__ volatile("dsb\n\tisb");
    (void)main();
    default_handler();
}

#define WEAK_ALIAS __attribute__((weak, alias("default_handler")))
void nmi_handler(void) WEAK_ALIAS;
void hardfault_handler(void) WEAK_ALIAS;
void systick_handler(void) WEAK_ALIAS;
void usart1_handler(void) WEAK_ALIAS;
void usart2_handler(void) WEAK_ALIAS;

#define N_IRQ 82
typedef void (*vector)(void);
typedef struct {
    uint32_t *stack;
    vector core[15];
    vector irq[N_IRQ];
} vector_table;

__attribute__((section(".isr_vector"), used)) static const vector_table vectors = {
    &_estack,
    {reset_handler, nmi_handler, hardfault_handler, default_handler, default_handler, default_handler, 0, 0, 0, 0,
     default_handler, default_handler, 0, default_handler, systick_handler},
    {[0 ... USART1_IRQ - 1] = default_handler,
     [USART1_IRQ] = usart1_handler,
     [USART2_IRQ] = usart2_handler,
     [USART2_IRQ + 1 ... N_IRQ - 1] = default_handler},
};
