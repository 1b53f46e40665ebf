/* tinyq program — building a firmware of tools/mcu/ for the Cortex-M4F with arm-none-eabi-gcc,
 * running it under qemu-system-arm -M mps2-an386 -icount shift=0 (one instruction per virtual
 * ns: the CMSDK TIMER0 at 25 MHz ticks every 40 instructions) and reading its section sizes:
 * the measurements of `tinyq report --target cortex-m4`. Each prints "tinyq report: ..." on
 * failure and returns non-zero. */
#ifndef TINYQ_TOOL_MCU_RUN_H
#define TINYQ_TOOL_MCU_RUN_H

#include <stddef.h>

/* Builds elf from the sources (paths relative to the source tree src, globs allowed; NULL
 * ends the list) with -O2 -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard, the include
 * paths src/include, src/tools/mcu and dir (generated headers), the extra defines defs, the
 * mps2-an386 linker script and stack bytes of stack. what names it in messages. */
int tqm_mcu_build(const char *what, const char *src, const char *dir, const char *defs,
                  const char *const *sources, int stack, const char *elf);

/* Runs elf under QEMU with -icount shift=0, its semihosting output into out. */
int tqm_mcu_run(const char *what, const char *elf, const char *out);

/* arm-none-eabi-size -A of elf: bytes of .text, .data, .bss, .stack, .obs, .psram (-1 for a
 * section that is not there, 0 for .obs and .psram). */
typedef struct tqm_elf_sizes {
    long text, data, bss, stack, obs, psram;
} tqm_elf_sizes;
void tqm_mcu_sizes(const char *elf, tqm_elf_sizes *s);

/* Reads a `calib INSNS ticks T` line: returns 1 (and adds to *n, clears *ok unless INSNS is
 * 40 T), else 0. */
int tqm_mcu_calib_line(const char *line, int *n, int *ok, char *text, size_t cap);

#endif /* TINYQ_TOOL_MCU_RUN_H */
