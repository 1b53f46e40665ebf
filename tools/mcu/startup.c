/* tinyq firmware — Cortex-M4F start-up for QEMU mps2-an386: vector table, FPU enabled
 * (CPACR CP10/CP11 full access) before any float instruction, .data copied, .bss zeroed,
 * main(), then a semihosting exit with main's status. Faults exit with status 3. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t _etext, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void tq_reset_handler(void);
void tq_fault_handler(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&_estack,
    tq_reset_handler,
    tq_fault_handler, /* NMI */
    tq_fault_handler, /* HardFault */
    tq_fault_handler, /* MemManage */
    tq_fault_handler, /* BusFault */
    tq_fault_handler, /* UsageFault */
};

void tq_fault_handler(void)
{
    tq_sh_puts("tinyq firmware: fault\n");
    tq_sh_exit(3);
}

void tq_reset_handler(void)
{
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    *cpacr |= 0xFu << 20; /* CP10, CP11: full access */
    __asm volatile("dsb\n\tisb" ::: "memory");
    const uint32_t *src = &_etext;
    for (uint32_t *d = &_sdata; d < &_edata;)
        *d++ = *src++;
    for (uint32_t *d = &_sbss; d < &_ebss;)
        *d++ = 0;
    tq_sh_exit(main());
}
