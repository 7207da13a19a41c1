/* Monotonic microsecond clock from SysTick (1 ms interrupts plus the current count). */
#ifndef STM32F4_CLOCK_H
#define STM32F4_CLOCK_H

#include <stdint.h>

void clock_init(uint32_t cpu_hz);
uint32_t clock_micros(void);

#endif
