/* tinyq firmware — the demo: runs the exported network on the recorded observation stacks
 * and prints one line per stack in tinyq infer's format:
 *   int8 build (TQ_MCU_S8):  the 5 int32 Q accumulators and the greedy action, as
 *                            `tinyq infer --numeric s8 --raw`;
 *   float32 build (TQ_MCU_F32): the 5 Q-values (%.9g) and the greedy action, as
 *                            `tinyq infer --numeric f32`.
 * With TQ_MCU_REPORT it instead times each layer with the CMSDK TIMER0 (25 MHz; under QEMU
 * -icount shift=0 one tick is 40 instructions) and prints `layer L ticks T reps R`, a
 * calibration loop of known length first (`calib INSNS ticks T`), and the stack used. */
#include <stdint.h>
#include <string.h>

#include "semihost.h"
#include "obs.h"

#if defined(TQ_MCU_S8)
#include "model_s8.h"
#elif defined(TQ_MCU_F32)
#include <stdio.h>
#include "model_f32.h"
#else
#error "define TQ_MCU_S8 or TQ_MCU_F32"
#endif

void tq_mcu_assert_fail(const char *file, int line);
void tq_mcu_assert_fail(const char *file, int line)
{
    char buf[160], *p = buf;
    const char *m = "tinyq firmware: assertion failed: ";
    while (*m)
        *p++ = *m++;
    for (const char *f = file; *f && p < buf + 120; f++)
        *p++ = *f;
    *p++ = ':';
    p = tq_sh_fmt_i32(p, line);
    *p++ = '\n';
    *p = '\0';
    tq_sh_puts(buf);
    tq_sh_exit(2);
}

/* the stack, painted so its high-water mark can be read at the end (addresses as integers:
 * the linker symbols are not C objects one may walk between) */
#if defined(__arm__)
extern uint32_t _sstack[], _estack[];
static void stack_paint(void)
{
    uintptr_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uintptr_t a = (uintptr_t)_sstack; a + 128u < sp; a += 4)
        *(volatile uint32_t *)a = 0xdeadbeefu;
}
static uint32_t stack_used(void)
{
    uintptr_t a = (uintptr_t)_sstack, end = (uintptr_t)_estack;
    while (a < end && *(volatile uint32_t *)a == 0xdeadbeefu)
        a += 4;
    return (uint32_t)(end - a);
}
#else /* other targets link with their C library's start-up: no painted stack */
static void stack_paint(void)
{
}
static uint32_t stack_used(void)
{
    return 0;
}
#endif

#if defined(TQ_MCU_S8)
/* the input, in RAM as a sensor would leave it; consumed by the forward pass (h2 lies over it
 * once conv1 has read it, net_s8.h), so each stack is loaded again before its forward */
static int8_t x[TQ_NET_IN_SIZE] __attribute__((aligned(4)));
static int8_t ws[TQ_NET_S8_WS_MAX] __attribute__((aligned(4))); /* >= tq_net_infer_ws_size_s8() */
_Static_assert(sizeof(((tq_net_s8 *)0)->conv1_w) == 4096, "model layout");

static void load_stack(int s)
{
    for (int k = 0; k < 4; k++)
        memcpy(x + k * 7056, tq_obs_frames[tq_obs_index[s][k]], 7056);
}
#else
static float x[TQ_NET_IN_SIZE];
static float ws[20512];                    /* tq_net_infer_ws_size_f32() */
static void load_stack(int s)
{
    for (int k = 0; k < 4; k++)
        for (int i = 0; i < 7056; i++)
            x[k * 7056 + i] = (float)(tq_obs_frames[tq_obs_index[s][k]][i] + 128) / 255.0f;
}
#endif

#ifdef TQ_MCU_REPORT
#include "timer.h"

static void put_kv(const char *a, int32_t v1, const char *b, int32_t v2, const char *c,
                   int32_t v3)
{
    char buf[128], *p = buf;
    while (*a)
        *p++ = *a++;
    p = tq_sh_fmt_i32(p, v1);
    if (b) {
        while (*b)
            *p++ = *b++;
        p = tq_sh_fmt_i32(p, v2);
    }
    if (c) {
        while (*c)
            *p++ = *c++;
        p = tq_sh_fmt_i32(p, v3);
    }
    *p++ = '\n';
    *p = '\0';
    tq_sh_puts(buf);
}

int main(void)
{
    stack_paint();
    if (tq_net_infer_ws_size_s8() > sizeof ws)
        return 1;
    tq_timer_start();
    static const int32_t cal[3] = {1000, 100000, 1000000};
    for (int i = 0; i < 3; i++) {
        uint32_t t0 = TIMER0_VALUE;
        known_loop((uint32_t)cal[i]);
        uint32_t t1 = TIMER0_VALUE;
        put_kv("calib ", 2 * cal[i], " ticks ", (int32_t)(t0 - t1), NULL, 0);
    }
    load_stack(TQ_OBS_N - 1);
    int32_t q[5];
    tq_net_infer_s8(q, ws, &tq_model_s8, x); /* every layer's input is valid from here */
    load_stack(TQ_OBS_N - 1);                /* x again (h2 lay over it): conv1's input */
    static const int reps[4] = {4, 8, 8, 400};
    for (int l = 0; l < 4; l++) {
        uint32_t t0 = TIMER0_VALUE;
        for (int r = 0; r < reps[l]; r++)
            tq_net_layer_s8(l, q, ws, &tq_model_s8, x);
        uint32_t t1 = TIMER0_VALUE;
        put_kv("layer ", l, " ticks ", (int32_t)(t0 - t1), " reps ", reps[l]);
    }
    load_stack(TQ_OBS_N - 1);
    uint32_t t0 = TIMER0_VALUE;
    tq_net_infer_s8(q, ws, &tq_model_s8, x);
    uint32_t t1 = TIMER0_VALUE;
    put_kv("forward ", 1, " ticks ", (int32_t)(t0 - t1), " reps ", 1);
    put_kv("stack_used ", (int32_t)stack_used(), NULL, 0, NULL, 0);
    return 0;
}
#else
int main(void)
{
    stack_paint();
#if defined(TQ_MCU_S8)
    if (tq_net_infer_ws_size_s8() > sizeof ws)
        return 1;
#endif
    for (int s = 0; s < TQ_OBS_N; s++) {
        load_stack(s);
        char line[160], *p = line;
#if defined(TQ_MCU_S8)
        int32_t q[5];
        if (tq_net_infer_s8(q, ws, &tq_model_s8, x) != TQ_OK)
            return 1;
        for (int a = 0; a < 5; a++) {
            p = tq_sh_fmt_i32(p, q[a]);
            *p++ = ' ';
        }
        p = tq_sh_fmt_i32(p, tq_net_greedy_s8(q));
#else
        float q[5];
        if (tq_net_infer_f32(q, ws, tq_model_f32, x) != TQ_OK)
            return 1;
        int best = 0;
        for (int a = 0; a < 5; a++) {
            p += snprintf(p, 24, "%.9g ", (double)q[a]);
            best = q[a] > q[best] ? a : best;
        }
        p = tq_sh_fmt_i32(p, best);
#endif
        *p++ = '\n';
        *p = '\0';
        tq_sh_puts(line);
    }
    char buf[64] = "stack_used ", *p = buf + 11;
    p = tq_sh_fmt_i32(p, (int32_t)stack_used());
    *p++ = '\n';
    *p = '\0';
    (void)buf; /* printed by the report build only: the demo's stdout is the comparison */
    return 0;
}
#endif
