/* tinyq firmware — DQN training in fixed point on the Cortex-M4 (QEMU mps2-an386): K learn
 * steps of the paper's network (tq_net_learn_fx: target forward, online forward and backward,
 * clipping, Adam; target sync every TQ_TR_SYNC steps) on transitions recorded on the host and
 * linked into the image, then a hash of the weights and a few of their values, the lines of
 * `tinyq learn` on the host (learn.h), compared bit for bit by make mcu-check.
 *
 * Data (flash): train_obs.h (tinyq export --stacks: the distinct frames, int8 gray - 128, and
 * the frame index of each stack), train_data.h (tinyq learn --header: actions, rewards, done
 * flags, the initial fx parameters, K, batch, sync period, seed).
 * Memory: the fx training state (online, target and gradient int16 blocks, Adam's int32 m and
 * r, the batch's s and s' stacks at the paper's batch of 32) in QEMU's 16 MiB PSRAM at
 * 0x21000000 (section .psram, not loaded), the 2.5 MiB training workspace in the 4 MiB SRAM
 * at 0x20000000 (.bss).
 *
 * With TQ_MCU_REPORT: one learn step timed whole, then its phases one by one (target forward,
 * TD target, online forward, loss, backward, clipping, Adam) with the CMSDK TIMER0, after the
 * calibration loops of timer.h: lines `calib INSNS ticks T`, `learn ticks T`,
 * `phase NAME ticks T`, `stack_used B`. */
#include <stdint.h>
#include <string.h>

#include "learn.h"
#include "semihost.h"
#include "train_data.h"
#include "train_obs.h"

_Static_assert(TQ_OBS_N == TQ_TR_N + 1, "train_obs.h holds the stacks of the transitions and one more");
_Static_assert(TQ_TR_BATCH >= 1 && TQ_TR_BATCH <= TQ_MAX_BATCH, "batch");

#define PSRAM __attribute__((section(".psram"), aligned(8)))
PSRAM static int16_t params[TQ_NET_N_PARAMS];
PSRAM static int16_t target[TQ_NET_N_PARAMS];
PSRAM static int16_t grads[TQ_NET_N_PARAMS];
PSRAM static int32_t adam_m[TQ_NET_N_PARAMS];
PSRAM static int32_t adam_r[TQ_NET_N_PARAMS];
PSRAM static int16_t batch_s[TQ_MAX_BATCH * TQ_NET_IN_SIZE];
PSRAM static int16_t batch_s_next[TQ_MAX_BATCH * TQ_NET_IN_SIZE];
#define TQ_TRAIN_WS_BYTES 2668672 /* tq_net_train_ws_size_fx() at TQ_MAX_BATCH 32 */
static int64_t ws[TQ_TRAIN_WS_BYTES / 8];

void tq_mcu_assert_fail(const char *file, int line);
void tq_mcu_assert_fail(const char *file, int line)
{
    tq_sh_puts("tinyq train firmware: assertion failed: ");
    tq_sh_puts(file);
    char b[16] = ":", *p = tq_sh_fmt_i32(b + 1, line);
    p[0] = '\n', p[1] = '\0';
    tq_sh_puts(b);
    tq_sh_exit(2);
}

static const tq_mcu_learn_data data = {
    .frames = tq_obs_frames,
    .index = tq_obs_index,
    .action = tq_tr_action,
    .reward = tq_tr_reward,
    .done = tq_tr_done,
    .e_reward = TQ_TR_E_REWARD,
    .n_transitions = TQ_TR_N,
    .init_params = tq_tr_init_params,
    .init_scales = tq_tr_init_scales,
};
static const tq_mcu_learn_setup setup = {TQ_TR_STEPS, TQ_TR_BATCH, TQ_TR_SYNC, TQ_TR_SEED};
static const tq_mcu_learn_mem mem = {params, target, grads, adam_m, adam_r, ws,
                                     batch_s, batch_s_next};

static void put(const char *line, void *ctx)
{
    (void)ctx;
    tq_sh_puts(line);
}

#ifndef TQ_MCU_REPORT
int main(void)
{
    if (tq_net_train_ws_size_fx() > sizeof ws) {
        tq_sh_puts("tinyq train firmware: workspace too small\n");
        return 1;
    }
    return tq_mcu_learn_run(&data, &setup, &mem, put, NULL) ? 1 : 0;
}
#else
#include "timer.h"

extern uint32_t _sstack[], _estack[];

static void put_ticks(const char *what, uint32_t t0, uint32_t t1)
{
    char line[96], *p = line;
    while (*what)
        *p++ = *what++;
    p = tq_mcu_fmt_i64(p, (int64_t)(t0 - t1));
    *p++ = '\n';
    *p = '\0';
    tq_sh_puts(line);
}

int main(void)
{
    uintptr_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uintptr_t a = (uintptr_t)_sstack; a + 128u < sp; a += 4)
        *(volatile uint32_t *)a = 0xdeadbeefu;
    if (tq_net_train_ws_size_fx() > sizeof ws)
        return 1;
    tq_timer_start();
    static const uint32_t cal[3] = {1000, 100000, 1000000};
    for (int i = 0; i < 3; i++) {
        char line[64] = "calib ", *p = tq_mcu_fmt_i64(line + 6, 2 * (int64_t)cal[i]);
        memcpy(p, " ticks ", 8);
        uint32_t t0 = TIMER0_VALUE;
        known_loop(cal[i]);
        uint32_t t1 = TIMER0_VALUE;
        put_ticks(line, t0, t1);
    }
    tq_mcu_learn_state st;
    memset(&st, 0, sizeof st);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    const int n = TQ_TR_BATCH;
    tq_mcu_learn_begin(&st, &data, &setup, &mem);
    tq_mcu_learn_batch(&st, &data, n, &mem);
    uint32_t t0 = TIMER0_VALUE;
    tq_status s = tq_net_learn_fx(NULL, params, &st.scales, &st.opt, grads, &st.g_scales, ws,
                                  &st.rng, target, &st.target_scales, batch_s,
                                  TQ_NET_FX_OBS_EXP, st.action, st.reward, TQ_TR_E_REWARD,
                                  st.done, batch_s_next, n, &cfg);
    uint32_t t1 = TIMER0_VALUE;
    if (s != TQ_OK)
        return 1;
    put_ticks("learn ticks ", t0, t1);
    /* the same step again on the next batch, phase by phase (tq_net_learn_fx's sequence) */
    tq_mcu_learn_batch(&st, &data, n, &mem);
    int16_t qn[TQ_MAX_BATCH * 5], q[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH], dq[TQ_MAX_BATCH * 5];
    int e_qn, e_q, e_y, e_dq, e_loss, e_norm;
    int32_t loss;
    uint64_t norm;
    const size_t *b = tq_net_fx_bounds();
    t0 = TIMER0_VALUE;
    s = tq_net_forward_fx(qn, &e_qn, ws, target, &st.target_scales, batch_s_next,
                          TQ_NET_FX_OBS_EXP, n);
    t1 = TIMER0_VALUE;
    put_ticks("phase target_forward ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    s |= tq_td_target_fx(y, &e_y, qn, e_qn, st.reward, TQ_TR_E_REWARD, st.done, cfg.gamma_q30,
                         n, 5);
    t1 = TIMER0_VALUE;
    put_ticks("phase td_target ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    s |= tq_net_forward_fx(q, &e_q, ws, params, &st.scales, batch_s, TQ_NET_FX_OBS_EXP, n);
    t1 = TIMER0_VALUE;
    put_ticks("phase forward ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    s |= tq_td_loss_fx(&loss, &e_loss, dq, &e_dq, q, e_q, st.action, y, e_y, n, 5, cfg.loss,
                       cfg.huber_delta_q16);
    t1 = TIMER0_VALUE;
    put_ticks("phase loss ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    s |= tq_net_backward_fx(grads, &st.g_scales, ws, params, &st.scales, batch_s, dq, e_dq, n);
    t1 = TIMER0_VALUE;
    put_ticks("phase backward ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    tq_clip_grad_norm_fx(grads, st.g_scales.e, &norm, &e_norm, b, TQ_NET_N_TENSORS,
                         cfg.max_norm_q16, cfg.adam.rounding, &st.rng);
    t1 = TIMER0_VALUE;
    put_ticks("phase clip ticks ", t0, t1);
    t0 = TIMER0_VALUE;
    s |= tq_adam_step_fx(params, st.scales.e, adam_m, st.opt.m_scales.e, adam_r,
                         st.opt.r_scales.e, &st.opt.adam, grads, st.g_scales.e, b,
                         TQ_NET_N_TENSORS, &cfg.adam, &st.rng);
    t1 = TIMER0_VALUE;
    put_ticks("phase adam ticks ", t0, t1);
    if (s != TQ_OK)
        return 1;
    uintptr_t a = (uintptr_t)_sstack, end = (uintptr_t)_estack;
    while (a < end && *(volatile uint32_t *)a == 0xdeadbeefu)
        a += 4;
    put_ticks("stack_used ", (uint32_t)(end - a), 0);
    return 0;
}
#endif
