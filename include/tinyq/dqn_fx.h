/* tinyq — the DQN agent's learner in fixed point (fx, integer only; src/rl/dqn_fx.c): the
 * online and target networks, gradients and Adam state of net_fx.h, the batch-1 greedy action
 * from uint8 frames, and the learn step (target forward, TD target — eq. 8 or double DQN —,
 * online forward, loss, backward, clipping, Adam) on a minibatch of uint8 stacks.
 *
 * The environment loop, the replay and the epsilon schedule stay the agent's (dqn.h): a
 * tq_dqn whose config has numeric = TQ_NUMERIC_FX keeps one of these and calls it wherever
 * the float32 agent calls its network. Firmware without an FPU can drive it directly: fill a
 * minibatch with tq_dqn_fx_put_sample, then tq_dqn_fx_learn.
 *
 * Formats (fixed.h: value = q * 2^e, one exponent per tensor; net_fx.h has them all):
 *   online, target  int16 (TQ_NET_N_PARAMS) + tq_net_fx_scales, in the f32 block's layout
 *   grads           int16 (TQ_NET_N_PARAMS) + scales (scratch of the learn step)
 *   Adam m, r       int32 (TQ_NET_N_PARAMS) + scales, and tq_adam_fx_state (tq_net_fx_opt)
 *   observations    int16 at TQ_NET_FX_OBS_EXP (round(gray 2^14 / 255))
 *   rewards         int16 at 2^reward_exp (the caller quantizes them)
 *
 * Memory: tq_dqn_fx_mem_size(cfg) bytes of caller memory, any alignment (blocks are aligned
 * inside to 64 bytes): three int16 and two int32 parameter blocks, the training and batch-1
 * workspaces, the batch-1 input and the minibatch. */
#ifndef TINYQ_DQN_FX_H
#define TINYQ_DQN_FX_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net_fx.h"
#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_DQN_FX_REWARD_EXP_MIN (-14) /* finest reward unit 2^-14 (range +-2) */
#define TQ_DQN_FX_REWARD_EXP_MAX 0     /* coarsest: whole units (range +-32767) */

typedef struct tq_dqn_fx_config {
    tq_net_fx_learn_config learn; /* discount, loss, Huber delta, clip, Adam (net_fx.h); from
                                     tq_net_fx_learn_default_config() but max_norm_q16 0
                                     (no clipping, as the float32 agent's default) */
    int reward_exp;               /* rewards are int16 at 2^reward_exp,
                                     TQ_DQN_FX_REWARD_EXP_MIN..MAX; default -8 (unit 1/256,
                                     range +-127.996: CarRacing's -100 fits) */
    int double_dqn;               /* 1: online network picks a', target values it; 0: eq. 8 */
    int batch;                    /* minibatch, 1..TQ_MAX_BATCH; default 32 */
} tq_dqn_fx_config;

tq_dqn_fx_config tq_dqn_fx_default_config(void);

/* TQ_OK or TQ_ERR_ARG; *field (if not NULL) names the first field out of range. */
tq_status tq_dqn_fx_config_check(const tq_dqn_fx_config *cfg, const char **field);

typedef struct tq_dqn_fx {
    tq_dqn_fx_config cfg;
    int16_t *online, *target, *grads;      /* (TQ_NET_N_PARAMS) each */
    tq_net_fx_scales online_scales, target_scales, grad_scales;
    tq_net_fx_opt opt;                     /* m, r: (TQ_NET_N_PARAMS) int32 each */
    void *ws;                              /* (tq_net_train_ws_size_fx() bytes) */
    void *infer_ws;                        /* (tq_net_infer_ws_size_fx() bytes) */
    int16_t *x;                            /* (4, 84, 84) batch-1 input */
    int16_t *bs, *bs_next;                 /* (batch, 4, 84, 84) s, s' */
    int16_t *reward_b;                     /* (batch) at 2^reward_exp */
    uint8_t *action_b, *done_b;            /* (batch) */
    const tq_exec *exec;                   /* kernels of the network calls (net_fx.h's _ex
                                              calls; fast and ref give the same bits); NULL
                                              after tq_dqn_fx_init = the reference */
} tq_dqn_fx;

/* Bytes of memory for this config (0 if it is invalid). */
size_t tq_dqn_fx_mem_size(const tq_dqn_fx_config *cfg);

/* Lays f out in mem, initialises the online network with tq_net_init_fx from init_rng, copies
 * it to the target, zeroes Adam. TQ_ERR_ARG for an invalid config or NULL pointer,
 * TQ_ERR_SIZE if mem_bytes is short. */
tq_status tq_dqn_fx_init(tq_dqn_fx *f, void *mem, size_t mem_bytes, const tq_dqn_fx_config *cfg,
                         tq_rng *init_rng);

/* Q-values of the stack (4 frames, oldest first) with the online network (tq_net_infer_fx)
 * and its greedy action (lowest index among ties). q and e_q may be NULL. */
tq_status tq_dqn_fx_greedy(int *action, int16_t *q, /* (5) or NULL */
                           int *e_q, tq_dqn_fx *f,
                           const uint8_t *const *frames); /* (4) pointers to (84, 84) */

/* Sample b (0..batch-1) of the next minibatch: s and s' as 4 frames each, the action (0..4),
 * the reward at 2^reward_exp (-32767..32767) and done (0/1). TQ_ERR_ARG otherwise. */
tq_status tq_dqn_fx_put_sample(tq_dqn_fx *f, int b,
                               const uint8_t *const *s,      /* (4) pointers to (84, 84) */
                               const uint8_t *const *s_next, /* (4) pointers to (84, 84) */
                               int action, int16_t reward, int done);

/* One learn step on the minibatch put (all batch samples): TD target from the target network
 * (double DQN: at the online network's greedy action on s'), then tq_net_learn_target_fx
 * (forward, loss, backward, clip, Adam) with rng for the stochastic rounding. */
tq_status tq_dqn_fx_learn(tq_net_fx_learn_stats *stats, /* out, or NULL */
                          tq_dqn_fx *f, tq_rng *rng);

/* Copies the online parameters and their exponents to the target network. */
void tq_dqn_fx_sync_target(tq_dqn_fx *f);

/* TQ_OK if every exponent (parameters, target, Adam m and r) is in TQ_FX_EXP_MIN..MAX, no
 * parameter is -32768, no moment is below -2^31 + 1 and r >= 0; else TQ_ERR_RANGE with *what
 * naming the first problem (for state read from a file). */
tq_status tq_dqn_fx_check(const tq_dqn_fx *f, const char **what);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_DQN_FX_H */
