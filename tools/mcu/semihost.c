/* tinyq firmware — semihosting: on Arm our own calls (BKPT 0xAB, operation in r0, argument
 * in r1); on RISC-V picolibc's (its libsemihost behind stdio and exit). */
#include "semihost.h"

#if defined(__arm__)

static uint32_t sh_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm("r0") = op;
    register const void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void tq_sh_puts(const char *s)
{
    sh_call(0x04, s);
}

void tq_sh_exit(int status)
{
    const uint32_t block[2] = {0x20026u /* ADP_Stopped_ApplicationExit */, (uint32_t)status};
    sh_call(0x20, block);
    for (;;)
        sh_call(0x18, (const void *)0x20026u);
}

#else /* picolibc: --oslib=semihost --crt0=semihost */
#include <stdio.h>
#include <stdlib.h>

void tq_sh_puts(const char *s)
{
    fputs(s, stdout);
    fflush(stdout);
}

void tq_sh_exit(int status)
{
    exit(status);
}
#endif

char *tq_sh_fmt_i32(char *p, int32_t v)
{
    char tmp[12];
    int n = 0;
    uint32_t u = v < 0 ? 0u - (uint32_t)v : (uint32_t)v;
    do {
        tmp[n++] = (char)('0' + u % 10u);
        u /= 10u;
    } while (u);
    if (v < 0)
        *p++ = '-';
    while (n)
        *p++ = tmp[--n];
    *p = '\0';
    return p;
}
