/* tinyq program — building and running the Cortex-M4 firmware for `tinyq report` (mcu_run.h). */
#include "mcu_run.h"

#include <glob.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int tqm_mcu_build(const char *what, const char *src, const char *dir, const char *defs,
                  const char *const *sources, int stack, const char *elf)
{
    static char cmd[65536];
    size_t len = (size_t)snprintf(
        cmd, sizeof cmd,
        "arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard "
        "-std=c11 -O2 -ffp-contract=off -ffunction-sections -fdata-sections -I'%s/include' "
        "-I'%s/tools/mcu' -I'%s' -DTQ_USER_CONFIG='\"mcu_config.h\"' %s",
        src, src, dir, defs);
    for (const char *const *s = sources; *s; s++) {
        glob_t gl;
        char pat[4200];
        snprintf(pat, sizeof pat, "%s/%s", src, *s);
        if (glob(pat, 0, NULL, &gl) == 0) {
            for (size_t i = 0; i < gl.gl_pathc && len + 4200 < sizeof cmd; i++)
                len += (size_t)snprintf(cmd + len, sizeof cmd - len, " '%s'", gl.gl_pathv[i]);
            globfree(&gl);
        }
    }
    snprintf(cmd + len, sizeof cmd - len,
             " -nostartfiles --specs=nosys.specs -Wl,--gc-sections -T "
             "'%s/tools/mcu/mps2-an386.ld' -Wl,--defsym=TQ_MCU_STACK=%d -o '%s'",
             src, stack, elf);
    if (system(cmd) != 0) {
        fprintf(stderr, "tinyq report: building the %s failed: %s\n", what, cmd);
        return 1;
    }
    return 0;
}

int tqm_mcu_run(const char *what, const char *elf, const char *out)
{
    char cmd[9000];
    snprintf(cmd, sizeof cmd,
             "timeout 600 qemu-system-arm -M mps2-an386 -display none -monitor none "
             "-serial none -chardev stdio,id=sh0 -semihosting-config "
             "enable=on,target=native,chardev=sh0 -icount shift=0 -kernel '%s' > '%s'",
             elf, out);
    if (system(cmd) != 0) {
        fprintf(stderr, "tinyq report: the %s failed under QEMU: %s\n", what, cmd);
        return 1;
    }
    return 0;
}

void tqm_mcu_sizes(const char *elf, tqm_elf_sizes *s)
{
    s->text = s->data = s->bss = s->stack = -1;
    s->obs = s->psram = 0;
    char cmd[4400], line[256], name[64];
    snprintf(cmd, sizeof cmd, "arm-none-eabi-size -A '%s'", elf);
    FILE *p = popen(cmd, "r");
    while (p && fgets(line, sizeof line, p)) {
        long sz;
        if (sscanf(line, "%63s %ld", name, &sz) != 2)
            continue;
        long *dst = !strcmp(name, ".text")    ? &s->text
                    : !strcmp(name, ".data")  ? &s->data
                    : !strcmp(name, ".bss")   ? &s->bss
                    : !strcmp(name, ".stack") ? &s->stack
                    : !strcmp(name, ".obs")   ? &s->obs
                    : !strcmp(name, ".psram") ? &s->psram
                                              : NULL;
        if (dst)
            *dst = sz;
    }
    if (p)
        pclose(p);
}

int tqm_mcu_calib_line(const char *line, int *n, int *ok, char *text, size_t cap)
{
    long a, b;
    if (sscanf(line, "calib %ld ticks %ld", &a, &b) != 2)
        return 0;
    *ok &= a == 40 * b; /* 2N instructions = N/20 ticks */
    size_t l = strlen(text);
    snprintf(text + l, cap - l, "%s%ld insns = %ld ticks", (*n)++ ? ", " : "", a, b);
    return 1;
}
