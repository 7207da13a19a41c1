/* SysTick clock; see clock.h (ARMv7-M ARM, B3.3 SysTick). */
#include "clock.h"

#include "regs.h"

static volatile uint32_t millis;
static uint32_t ticks_per_us;
static uint32_t reload;

void systick_handler(void);
void systick_handler(void)
{
    millis++;
}

void clock_init(uint32_t cpu_hz)
{
    ticks_per_us = cpu_hz / 1000000u;
    reload = cpu_hz / 1000u - 1u;
    SYST_RVR = reload;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* processor clock, interrupt, enable */
}

uint32_t clock_micros(void)
{
    uint32_t ms, count;
    irq_disable();
    ms = millis;
    count = SYST_CVR;
    if (SCB_ICSR & SCB_ICSR_PENDSTSET) { /* wrapped, its interrupt not yet run: count after the wrap */
        count = SYST_CVR;
        ms++;
    }
    irq_enable(); /* called from the main loop only, where interrupts are enabled */
    return ms * 1000u + (reload - count) / ticks_per_us;
}
