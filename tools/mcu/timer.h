/* tinyq firmware — the CMSDK TIMER0 of mps2-an386 (25 MHz down-counter; under QEMU
 * -icount shift=0 one instruction is one virtual ns, so one tick is 40 instructions) and a
 * loop of known length to check that. */
#ifndef TINYQ_MCU_TIMER_H
#define TINYQ_MCU_TIMER_H

#include <stdint.h>

#define TIMER0_CTRL (*(volatile uint32_t *)0x40000000u)
#define TIMER0_VALUE (*(volatile uint32_t *)0x40000004u)
#define TIMER0_RELOAD (*(volatile uint32_t *)0x40000008u)

/* free-running from 0xffffffff */
static inline void tq_timer_start(void)
{
    TIMER0_CTRL = 0;
    TIMER0_RELOAD = 0xffffffffu;
    TIMER0_VALUE = 0xffffffffu;
    TIMER0_CTRL = 1;
}

/* exactly 2n instructions: SUBS + BNE per round */
__attribute__((noinline)) static void known_loop(uint32_t n)
{
    __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n)::"cc");
}

#endif
