/* tinyq — the paper's network (net.h) in fixed point: a static plan on the fx kernels
 * (nn_fx.h), integer only.
 *
 * Formats (fixed.h: value = q * 2^e, one exponent per tensor):
 *   parameters   int16 block of TQ_NET_N_PARAMS in the f32 block's layout and order
 *                (tq_net_tensors), plus tq_net_fx_scales: one exponent per tensor. Max |q| of
 *                each tensor kept in [2^12, 2^14) by Adam's rule (nn_fx.h).
 *   gradients    int16 block of the same layout + tq_net_fx_scales (requantized per tensor
 *                from the exact wide results, full 15 bits).
 *   Adam         m: int32 block + scales; r = sqrt(v): int32 block + scales (nn_fx.h);
 *                tq_adam_fx_state.
 *   input x      int16 (N, 4, 84, 84) at exponent e_x; observations gray/255 at
 *                TQ_NET_FX_OBS_EXP (tq_net_fx_obs_from_u8).
 *   activations  h1, h2, h3: int16 post-ReLU, one exponent per tensor (whole batch), chosen
 *                at each forward from the exact wide results (fixed.h's requantization rule).
 *   Q-values     int16 (N, 5) + one exponent; dq likewise.
 * Rounding: the forward and backward round to nearest; clipping and the Adam update use the
 * learn config's rounding (stochastic by default, from the caller's RNG).
 *
 * Memory (caller-owned; the workspace is a byte block, 8-byte aligned, e.g. an int64_t array):
 *   tq_net_train_ws_size_fx()  bytes for the batch forward + backward at n <= TQ_MAX_BATCH
 *   tq_net_infer_ws_size_fx()  bytes for the batch-1 forward (tq_net_infer_fx)
 * Layout of a workspace of capacity C samples (C = TQ_MAX_BATCH for training, 1 for infer):
 *   stamp (128 bytes) | h1 int16 (C,6400) | h2 int16 (C,2592) | h3 int16 (C,256)
 *   | col int16 (256*400) | wide int64 (C*6400) | and for the backward only: dcol int64
 *   (256*81) | wdw int64 (32*256) | wdb int64 (256)
 * fc1's weight gradient (663,552 values) does not fit the wide buffer: it is formed in row
 * chunks twice, once for its maximum (the exponent) and once to requantize.
 *
 * A DQN learn step (tq_net_learn_fx): target forward on s' (same workspace), TD target,
 * online forward on s, loss, backward, global-norm clipping, Adam. The target sync is a copy
 * of the parameter block and its scales. */
#ifndef TINYQ_NET_FX_H
#define TINYQ_NET_FX_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/loss.h"
#include "tinyq/net.h"
#include "tinyq/nn_fx.h"

#ifdef __cplusplus
extern "C" {
#endif

/* exponent of observations from tq_net_fx_obs_from_u8: q = round(gray * 2^14 / 255) */
#define TQ_NET_FX_OBS_EXP (-14)

/* One exponent per parameter tensor, in tq_net_tensors order. */
typedef struct tq_net_fx_scales {
    int e[TQ_NET_N_TENSORS];
} tq_net_fx_scales;

/* Tensor t of a block is elements bounds[t] .. bounds[t+1]-1 (TQ_NET_N_TENSORS + 1 entries;
 * constant data), the form the fx clipping and Adam take. */
const size_t *tq_net_fx_bounds(void);

/* Bytes of the training and the batch-1 workspaces. */
size_t tq_net_train_ws_size_fx(void);
size_t tq_net_infer_ws_size_fx(void);

/* Observation bytes (gray levels 0..255) to the network input at TQ_NET_FX_OBS_EXP,
 * round half up (error at most 2^-15 in value). */
void tq_net_fx_obs_from_u8(int16_t *x,          /* (count) */
                           const uint8_t *gray, /* (count) */
                           size_t count);

/* Xavier-uniform in integers (eq. 50): tensor bound a = sqrt(6 / (fan_in + fan_out)) as
 * L = round-down(a 2^-e) in [2^13, 2^14) by the integer square root, weights uniform integers
 * in -L..L (tq_rng_below), biases 0. Not the f32 init's numbers (that draws floats). */
void tq_net_init_fx(int16_t *params,         /* (TQ_NET_N_PARAMS) */
                    tq_net_fx_scales *scales, /* out */
                    tq_rng *rng);

/* Q-values of a batch, keeping the activations in ws for tq_net_backward_fx.
 * TQ_ERR_ARG for n outside 1..TQ_MAX_BATCH, a NULL pointer or an exponent out of range;
 * TQ_ERR_RANGE for an input or parameter of -32768 (outside fx16; also dq in the backward). */
tq_status tq_net_forward_fx(int16_t *q,                     /* (N, 5) */
                            int *e_q,                       /* scalar out */
                            void *ws,                       /* (tq_net_train_ws_size_fx() bytes) */
                            const int16_t *params,          /* (TQ_NET_N_PARAMS) */
                            const tq_net_fx_scales *scales, /* of params */
                            const int16_t *x,               /* (N, 4, 84, 84) at e_x */
                            int e_x, int n);
/* The `_ex` calls below are the calls without it run on an execution context's kernels
 * (exec.h): NULL or ref = the plain-C kernels (the firmware's), fast = the host's AVX2 fx
 * kernels where the CPU has them (nn_fx.h). Both give the same bits: training with either
 * is the same run. */
tq_status tq_net_forward_ex_fx(int16_t *q, int *e_q, void *ws, const int16_t *params,
                               const tq_net_fx_scales *scales, const int16_t *x, int e_x, int n,
                               const tq_exec *ex);

/* Gradient of every parameter given dq (at e_dq), from the activations of the last
 * tq_net_forward_fx on ws; grads and g_scales are overwritten, ws's activations used up.
 * TQ_ERR_STATE, nothing computed, unless the last call on ws was the forward with the same
 * params, x and n (as tq_net_backward_f32). */
tq_status tq_net_backward_fx(int16_t *grads,                 /* (TQ_NET_N_PARAMS) */
                             tq_net_fx_scales *g_scales,     /* out */
                             void *ws,                       /* (tq_net_train_ws_size_fx() bytes) */
                             const int16_t *params,          /* (TQ_NET_N_PARAMS) */
                             const tq_net_fx_scales *scales, /* of params */
                             const int16_t *x,               /* (N, 4, 84, 84), as forward */
                             const int16_t *dq,              /* (N, 5) at e_dq */
                             int e_dq, int n);
tq_status tq_net_backward_ex_fx(int16_t *grads, tq_net_fx_scales *g_scales, void *ws,
                                const int16_t *params, const tq_net_fx_scales *scales,
                                const int16_t *x, const int16_t *dq, int e_dq, int n,
                                const tq_exec *ex);

/* Q-values of one observation in the small workspace (the batch forward at capacity 1: the
 * same results as tq_net_forward_fx with n = 1, bit for bit). */
tq_status tq_net_infer_fx(int16_t *q,                     /* (5) */
                          int *e_q,                       /* scalar out */
                          void *infer_ws,                 /* (tq_net_infer_ws_size_fx() bytes) */
                          const int16_t *params,          /* (TQ_NET_N_PARAMS) */
                          const tq_net_fx_scales *scales, /* of params */
                          const int16_t *x,               /* (4, 84, 84) at e_x */
                          int e_x);
tq_status tq_net_infer_ex_fx(int16_t *q, int *e_q, void *infer_ws, const int16_t *params,
                             const tq_net_fx_scales *scales, const int16_t *x, int e_x,
                             const tq_exec *ex);

/* The post-ReLU activations the last forward (or infer) left in ws, valid until a backward
 * uses them up; TQ_ERR_STATE if there are none. For measurements and tests. */
typedef struct tq_net_fx_acts {
    const int16_t *h1, *h2, *h3; /* (N, 16, 20, 20), (N, 2592), (N, 256) */
    int e_h1, e_h2, e_h3;        /* their exponents */
    int n;                       /* batch of that forward */
} tq_net_fx_acts;
tq_status tq_net_fx_activations(tq_net_fx_acts *a, const void *ws);

/* ---- float exchange (src/nn/fixed_convert.c: host side, uses float) ---------------------- */

/* fx parameters from a float32 parameter block: each tensor at the exponent that puts its max
 * in [2^13, 2^14) (14 bits, the Adam rule's range), rounded to nearest. TQ_ERR_RANGE for a
 * non-finite value or an exponent out of range (params untouched up to that tensor). */
tq_status tq_net_fx_from_f32(int16_t *params,          /* (TQ_NET_N_PARAMS) */
                             tq_net_fx_scales *scales, /* out */
                             const float *params_f32); /* (TQ_NET_N_PARAMS) */
/* The float32 block of fx parameters (or of a gradient block): exact. */
void tq_net_fx_to_f32(float *params_f32,               /* (TQ_NET_N_PARAMS) */
                      const int16_t *params,           /* (TQ_NET_N_PARAMS) */
                      const tq_net_fx_scales *scales);

/* ---- learn step ---------------------------------------------------------------------------- */

typedef struct tq_net_fx_learn_config {
    uint32_t gamma_q30;       /* discount * 2^30, 0..2^30; default 0.99 */
    tq_loss_kind loss;        /* TQ_LOSS_MSE (default, eq. 8) or TQ_LOSS_HUBER */
    uint32_t huber_delta_q16; /* Huber delta * 2^16, >= 1; default 1.0 */
    uint32_t max_norm_q16;    /* global gradient-norm clip * 2^16; 0 = no clipping; default 10 */
    tq_adam_fx_config adam;   /* tq_adam_fx_default_config(); its rounding also rounds the
                                 clipping */
} tq_net_fx_learn_config;
tq_net_fx_learn_config tq_net_fx_learn_default_config(void);

/* The optimizer's caller-owned state. */
typedef struct tq_net_fx_opt {
    int32_t *m;             /* (TQ_NET_N_PARAMS) first moment, zero at the start */
    tq_net_fx_scales m_scales;
    int32_t *r;             /* (TQ_NET_N_PARAMS) sqrt of the second moment, zero at the start */
    tq_net_fx_scales r_scales;
    tq_adam_fx_state adam;  /* tq_adam_fx_state_init */
} tq_net_fx_opt;
/* m and r zeroed, scales 0, Adam state at step 0. */
void tq_net_fx_opt_init(tq_net_fx_opt *opt, int32_t *m, /* (TQ_NET_N_PARAMS) */
                        int32_t *r);                    /* (TQ_NET_N_PARAMS) */

/* What one learn step measured. */
typedef struct tq_net_fx_learn_stats {
    int32_t loss;       /* TD loss before the update, at e_loss */
    int e_loss;
    uint64_t grad_norm; /* gradient norm before clipping, at e_grad_norm */
    int e_grad_norm;
} tq_net_fx_learn_stats;

/* One DQN learn step on a batch (s, a, r, done, s') in fx. grads is the gradient block it
 * leaves behind (clipped). TQ_ERR_ARG for a bad argument or config (nothing changed). */
tq_status tq_net_learn_fx(tq_net_fx_learn_stats *stats,         /* out, or NULL */
                          int16_t *params,                      /* (TQ_NET_N_PARAMS), updated */
                          tq_net_fx_scales *scales,             /* updated */
                          tq_net_fx_opt *opt,                   /* updated */
                          int16_t *grads,                       /* (TQ_NET_N_PARAMS) scratch out */
                          tq_net_fx_scales *g_scales,           /* out */
                          void *ws,                             /* (tq_net_train_ws_size_fx()) */
                          tq_rng *rng,                          /* for stochastic rounding */
                          const int16_t *target_params,         /* (TQ_NET_N_PARAMS) */
                          const tq_net_fx_scales *target_scales,
                          const int16_t *s,                     /* (N, 4, 84, 84) at e_s */
                          int e_s,
                          const uint8_t *action,                /* (N) */
                          const int16_t *reward,                /* (N) at e_r */
                          int e_r,
                          const uint8_t *done,                  /* (N) */
                          const int16_t *s_next,                /* (N, 4, 84, 84) at e_s */
                          int n, const tq_net_fx_learn_config *cfg);
tq_status tq_net_learn_ex_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                             tq_net_fx_scales *scales, tq_net_fx_opt *opt, int16_t *grads,
                             tq_net_fx_scales *g_scales, void *ws, tq_rng *rng,
                             const int16_t *target_params,
                             const tq_net_fx_scales *target_scales, const int16_t *s, int e_s,
                             const uint8_t *action, const int16_t *reward, int e_r,
                             const uint8_t *done, const int16_t *s_next, int n,
                             const tq_net_fx_learn_config *cfg, const tq_exec *ex);

/* The part of tq_net_learn_fx after the TD target: online forward on s, loss against the
 * given targets y (e.g. a double-DQN target built by the caller), backward, clipping, Adam.
 * tq_net_learn_fx is the target forward, tq_td_target_fx and this call. */
tq_status tq_net_learn_target_fx(tq_net_fx_learn_stats *stats,         /* out, or NULL */
                                 int16_t *params,                      /* (TQ_NET_N_PARAMS) */
                                 tq_net_fx_scales *scales,             /* updated */
                                 tq_net_fx_opt *opt,                   /* updated */
                                 int16_t *grads,                       /* (TQ_NET_N_PARAMS) */
                                 tq_net_fx_scales *g_scales,           /* out */
                                 void *ws,                             /* (tq_net_train_ws_size_fx()) */
                                 tq_rng *rng,                          /* stochastic rounding */
                                 const int16_t *s,                     /* (N, 4, 84, 84) at e_s */
                                 int e_s,
                                 const uint8_t *action,                /* (N) */
                                 const int16_t *y,                     /* (N) TD targets at e_y */
                                 int e_y, int n, const tq_net_fx_learn_config *cfg);
tq_status tq_net_learn_target_ex_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                                    tq_net_fx_scales *scales, tq_net_fx_opt *opt,
                                    int16_t *grads, tq_net_fx_scales *g_scales, void *ws,
                                    tq_rng *rng, const int16_t *s, int e_s,
                                    const uint8_t *action, const int16_t *y, int e_y, int n,
                                    const tq_net_fx_learn_config *cfg, const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_NET_FX_H */
