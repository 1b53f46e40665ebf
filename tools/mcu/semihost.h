/* tinyq firmware — ARM semihosting (QEMU -semihosting-config enable=on,target=native). */
#ifndef TINYQ_MCU_SEMIHOST_H
#define TINYQ_MCU_SEMIHOST_H

#include <stdint.h>

void tq_sh_puts(const char *s);              /* SYS_WRITE0 to the host's stdout */
__attribute__((noreturn)) void tq_sh_exit(int status); /* SYS_EXIT_EXTENDED: QEMU exits */
/* decimal of v appended at *p (returns the new end) */
char *tq_sh_fmt_i32(char *p, int32_t v);

#endif
