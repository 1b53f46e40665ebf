/* tinyq — the DQN agent (paper §III, §V): epsilon-greedy acting with the batch-1 forward,
 * experience replay of uint8 frames, learning with batch forward/backward against a target
 * network (eq. 8), Adam (eq. 45-49), periodic target sync. The agent reaches its environment
 * only through env.h (tq_env), so any environment with 5 discrete actions and RGB observations
 * of at least 84 x 90 pixels (preprocess.h) can drive it.
 *
 * One agent step (tq_dqn_episode_step): choose an action from the current stack, repeat it
 * action_repeat frames in the env (fewer if the episode ends), preprocess the LAST frame of
 * the block (no max-pooling) into the stack and the replay, then every train_freq steps from
 * learning_starts on one gradient step, and every target_sync steps copy the online weights
 * to the target network. "Steps" below are agent steps (actions) unless said otherwise;
 * with action_repeat 1 they are environment frames.
 *
 * Numeric fx (cfg.numeric = TQ_NUMERIC_FX): the same loop, replay, epsilon schedule and
 * checkpoints, with the network in fixed point (dqn_fx.h): acting from the uint8 stack with
 * tq_net_infer_fx, learning with the fx learn step on replay minibatches, the target sync a
 * copy of the int16 block; loss and gradient norm are reported as float for the log only.
 *
 * Memory: tq_dqn_mem_size(cfg) bytes, owned by the caller, any alignment (blocks are aligned
 * inside): online and target parameters, gradients, Adam m and v, the training workspace
 * (online), a second training workspace (target forward: tq_net_backward_f32 refuses a
 * workspace another forward has used), the batch-1 workspace, the sampled minibatch and the
 * replay (tq_replay_mem_size(replay_capacity), 706 MB at the default 100,000). */
#ifndef TINYQ_DQN_H
#define TINYQ_DQN_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/adam.h"
#include "tinyq/dqn_fx.h"
#include "tinyq/env.h"
#include "tinyq/exec.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"
#include "tinyq/preprocess.h"
#include "tinyq/replay.h"
#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Numeric format of the agent's network. */
typedef enum tq_numeric {
    TQ_NUMERIC_F32 = 0, /* float32 (net.h) */
    TQ_NUMERIC_FX = 1   /* fixed point, integer only (net_fx.h, dqn_fx.h) */
} tq_numeric;

typedef struct tq_dqn_config {
    tq_adam_config adam;      /* Adam: lr 1e-4 (> 0), beta1 0.9, beta2 0.999, eps 1e-8 */
    float gamma;              /* discount, in [0, 1]; default 0.99 */
    float eps_start;          /* exploration probability at step 0, in [0, 1]; default 1.0 */
    float eps_end;            /* exploration probability after the decay, in [0, 1]; 0.1 */
    uint32_t eps_decay_steps; /* agent steps of the linear decay eps_start -> eps_end,
                                 0..2^31 (0: eps_end from the start); default 100,000 */
    int batch;                /* minibatch size, 1..TQ_MAX_BATCH; default 32 */
    uint32_t replay_capacity; /* replay entries (frames; one per agent step plus one per
                                 episode), TQ_REPLAY_MIN_CAPACITY..2^31; default 100,000 */
    uint32_t target_sync;     /* agent steps between target-network copies, >= 1; 1,000 */
    uint32_t train_freq;      /* agent steps per gradient step, >= 1; default 1 */
    uint32_t learning_starts; /* agent steps before the first gradient step; learning also
                                 waits for at least `batch` steps (the first full batch);
                                 0..2^31; default 0 */
    tq_loss_kind loss;        /* TQ_LOSS_MSE (default, the paper) or TQ_LOSS_HUBER */
    float huber_delta;        /* Huber threshold, > 0, used by TQ_LOSS_HUBER; default 1 */
    float grad_clip;          /* global gradient-norm clip, >= 0 (0 = off, default) */
    int double_dqn;           /* 1: the online network picks the next action and the target
                                 network values it (van Hasselt 2016); 0 (default): max of
                                 the target network, eq. 8 */
    int action_repeat;        /* environment frames per action (frame skip), 1..64; 1 */
    int n_step;               /* n-step returns: the TD target sums the rewards of up to
                                 n_step agent steps and bootstraps gamma^m from the state
                                 after them (tq_replay_fill_nstep_f32), 1..TQ_REPLAY_MAX_NSTEP;
                                 1 (default): one-step targets, eq. 8; numeric f32 only */
    uint32_t no_reward_steps; /* early end: an episode stops after this many consecutive agent
                                 steps without positive reward, treated as a truncation
                                 (bootstraps) unless early_end_terminal; 0 = off (default);
                                 1..2^31 */
    int early_end_terminal;   /* 1: an early end is stored as a termination instead (its TD
                                 targets do not bootstrap: a car stuck or driving back over
                                 visited tiles is worth nothing more); 0 (default); numeric
                                 f32 only */
    tq_numeric numeric;       /* TQ_NUMERIC_F32 (default) or TQ_NUMERIC_FX: the network, its
                                 learning and the greedy action in fixed point; then lr < 1,
                                 adam_eps <= 2^-10, huber_delta in [2^-16, 65536),
                                 grad_clip < 65536 (the fx constants' ranges, fixed.h) */
    int fx_reward_exp;        /* fx only: rewards enter the learner as int16 at
                                 2^fx_reward_exp, rounded to nearest, -14..0; default -8
                                 (unit 1/256, range +-127.99); a reward outside the range
                                 saturates and is counted (tq_dqn.fx_reward_clamped) */
} tq_dqn_config;

/* The fx learner's config for an agent config with numeric fx (the float constants as
 * fixed.h's binary fractions, rounded to nearest). TQ_ERR_ARG naming the field through *field
 * when one does not fit its fx range. */
tq_status tq_dqn_fx_config_of(tq_dqn_fx_config *fx, const char **field,
                              const tq_dqn_config *cfg);

/* The paper's settings (§V-A): Adam lr 1e-4, gamma 0.99, epsilon 1.0 -> 0.1 linearly over
 * 100,000 steps, batch 32, replay 100,000, target sync every 1,000 steps, MSE, one gradient
 * step per environment step from the first full batch, no clipping, no double DQN, no action
 * repeat, no early end. (Xavier init is tq_net_init_f32's.) */
tq_dqn_config tq_dqn_default_config(void);

/* TQ_OK, or TQ_ERR_ARG naming nothing; *field (if not NULL) receives the name of the first
 * field outside its range. */
tq_status tq_dqn_config_check(const tq_dqn_config *cfg, const char **field);

/* Outcome of one agent step. */
typedef struct tq_dqn_step_info {
    int action;      /* action taken, 0..4 */
    int explored;    /* 1: it was a random (epsilon) action */
    int frames;      /* environment frames stepped, 1..action_repeat */
    double reward;   /* sum of the frames' rewards */
    int terminated;  /* the env terminated (no bootstrap) */
    int truncated;   /* the env truncated (time limit) */
    int early_end;   /* no_reward_steps reached */
    int done;        /* the episode is over (any of the three) */
    int learned;     /* a gradient step was taken in this step */
    float loss;      /* its loss (0 if none) */
    float grad_norm; /* its gradient norm before clipping (0 if none) */
} tq_dqn_step_info;

/* The agent. Fields are public for checkpoints and reports; use the functions to change it. */
typedef struct tq_dqn {
    tq_dqn_config cfg;
    float *online, *target;   /* (TQ_NET_N_PARAMS) each */
    float *grads, *adam_m, *adam_v; /* (TQ_NET_N_PARAMS) each */
    float *ws, *ws_target;    /* (tq_net_train_ws_size_f32()) each */
    float *infer_ws;          /* (tq_net_infer_ws_size_f32()) */
    float *x;                 /* (4, 84, 84) the current stack as network input */
    float *bs, *bs_next;      /* (batch, 4, 84, 84) sampled s, s' */
    float *q, *q_next, *dq;   /* (batch, 5) */
    float *reward_b, *target_b; /* (batch) */
    uint8_t *action_b, *done_b; /* (batch) */
    uint8_t *steps_b;         /* (batch) each row's n-step window m (1 with n_step 1) */
    uint8_t *frame;           /* (84, 84) the last preprocessed frame */
    tq_frame_stack *stack;    /* the current stack */
    tq_replay replay;
    tq_rng rng;               /* exploration and replay sampling */
    uint32_t adam_step;       /* Adam's t */
    uint64_t agent_steps;     /* actions taken, all episodes */
    uint64_t env_steps;       /* environment frames stepped, all episodes */
    uint64_t grad_steps;      /* gradient steps taken */
    uint64_t target_syncs;    /* target copies made */
    uint32_t steps_no_reward; /* consecutive agent steps without positive reward */
    int in_episode;           /* 1 between episode_begin and the step that ends it */
    const tq_exec *exec;      /* kernels and threads of the network calls (exec.h); NULL =
                                 the portable reference kernels (tq_dqn_set_exec) */
    tq_dqn_fx fx;             /* numeric fx: the network state (dqn_fx.h); the float blocks
                                 above (online .. dq, x, bs, bs_next) are then NULL */
    uint64_t fx_reward_clamped; /* numeric fx: rewards saturated to the int16 range */
} tq_dqn;

/* Bytes of memory for an agent with this config (0 if the config is invalid). */
size_t tq_dqn_mem_size(const tq_dqn_config *cfg);

/* Lays the agent out in mem, Xavier-initialises the online network from a PCG32 seeded
 * (seed, stream 0), copies it to the target, zeroes Adam, seeds the agent's own RNG
 * (seed, stream 1). TQ_ERR_ARG for an invalid config, TQ_ERR_SIZE if mem_bytes is short. */
tq_status tq_dqn_init(tq_dqn *a, void *mem, size_t mem_bytes, const tq_dqn_config *cfg,
                      uint64_t seed);

/* Runs the agent's network calls with ex's kernels and threads (exec.h), NULL for the
 * portable reference kernels (the default after tq_dqn_init). ex must outlive its use. Fast
 * and reference kernels round differently: a run continued from a checkpoint gives the same
 * bits only with the same kernel family (the thread count does not matter). */
void tq_dqn_set_exec(tq_dqn *a, const tq_exec *ex);

/* Exploration probability for the next action (linear schedule over agent_steps). */
float tq_dqn_epsilon(const tq_dqn *a);

/* Q-values of one input with the online network (batch-1 forward) and its greedy action
 * (lowest index among ties). q may be NULL. */
tq_status tq_dqn_greedy(int *action, float *q, /* (5) or NULL */
                        tq_dqn *a, const float *x /* (4, 84, 84) */);

/* The greedy action (and Q-values, may be NULL) on the agent's current stack (a->stack),
 * either numeric: f32 through a->x and tq_dqn_greedy, fx from the uint8 frames with
 * tq_dqn_fx_greedy (q then the fx values as float). tq_dqn_greedy and tq_dqn_act take a float
 * input and serve the f32 network only (TQ_ERR_STATE for numeric fx). */
tq_status tq_dqn_greedy_stack(int *action, float *q, /* (5) or NULL */
                              tq_dqn *a);

/* Epsilon-greedy: one tq_rng_f32 draw u; u < epsilon: a uniform random action (a second
 * draw), else greedy. *explored (may be NULL) = 1 for a random action. */
tq_status tq_dqn_act(int *action, int *explored, tq_dqn *a, const float *x, float epsilon);

/* Resets env (seed/use_seed as tq_env.reset), starts the stack (first frame repeated) and a
 * replay episode. TQ_ERR_ARG if the env does not have 5 discrete actions or its observation
 * cannot be preprocessed; the env's own errors are passed on. */
tq_status tq_dqn_episode_begin(tq_dqn *a, const tq_env *env, uint64_t seed, int use_seed);

/* One agent step as described above. TQ_ERR_STATE outside an
 * episode; TQ_ERR_RANGE if the gradient step met a non-finite loss or gradient (nothing was
 * updated; info says which step) or made a weight non-finite (tq_dqn_learn); the env's
 * errors are passed on. */
tq_status tq_dqn_episode_step(tq_dqn_step_info *info, tq_dqn *a, const tq_env *env);

/* One gradient step on a minibatch from the replay (eq. 8, then clip and Adam). Returns
 * TQ_ERR_STATE if the replay has no transition, TQ_ERR_RANGE with the weights untouched if
 * the loss or the gradient norm is not finite, and TQ_ERR_RANGE after the step if Adam left
 * an online weight non-finite (the agent is then unusable: stop and go back to the last
 * checkpoint). loss and grad_norm may be NULL. */
tq_status tq_dqn_learn(float *loss, float *grad_norm, tq_dqn *a);

/* Sets Adam's learning rate for the gradient steps that follow (a schedule: the host calls it
 * between episodes): cfg.adam.lr and, numeric fx, the Q32 rate of the integer Adam. Adam's
 * moments and step count are kept. TQ_ERR_ARG (the agent unchanged) for lr not > 0 or not
 * finite, or not representable in Q32 with numeric fx. A checkpoint keeps the rate in force
 * (cfg); loading one needs the same rate set first (tq_checkpoint_load compares configs). */
tq_status tq_dqn_set_lr(tq_dqn *a, float lr);

/* Sets the exploration probability the epsilon schedule ends at (cfg.eps_end) for the steps
 * that follow (a late-phase schedule: the host calls it between episodes). Once the decay is
 * over tq_dqn_epsilon is this value; inside the decay the line runs from eps_start to it.
 * TQ_ERR_ARG (the agent unchanged) for a value outside [0, 1]. A checkpoint keeps the value
 * in force (cfg); loading one needs the same value set first. */
tq_status tq_dqn_set_eps_end(tq_dqn *a, float eps_end);
/* Sets cfg.early_end_terminal (0 or 1) for the steps to come, e.g. from a given episode;
 * TQ_ERR_ARG (the agent unchanged) for another value or with numeric fx. A checkpoint keeps
 * the value in force; loading one needs the same value set first. */
tq_status tq_dqn_set_early_end_terminal(tq_dqn *a, int on);

/* Copies the online weights to the target network. */
void tq_dqn_sync_target(tq_dqn *a);

/* 1 if every online and target weight is finite. */
int tq_dqn_weights_finite(const tq_dqn *a);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_DQN_H */
