/* tinyq — the DQN agent. Every network call goes through the functions of the first block
 * (net_forward, net_forward2, net_backward, net_infer), which pass the agent's execution
 * context (threads, fast kernels; NULL = reference) on. */
#include "tinyq/dqn.h"

#include <math.h>
#include <string.h>

#include "tinyq/config.h"
#include "tinyq/fixed.h"

/* ---- the network calls (one place) ------------------------------------------------------ */

static tq_status net_forward(tq_dqn *a, float *q, float *ws, const float *params,
                             const float *x, int n)
{
    return tq_net_forward_ex_f32(q, ws, params, x, n, a->exec);
}

/* the target network on s' and the online network on x, side by side on two threads */
static tq_status net_forward2(tq_dqn *a, const float *x, int n)
{
    return tq_net_forward2_ex_f32(a->q_next, a->ws_target, a->target, a->bs_next, a->q, a->ws,
                                  a->online, x, n, a->exec);
}

static tq_status net_backward(tq_dqn *a, const float *x, const float *dq, int n)
{
    return tq_net_backward_ex_f32(a->grads, a->ws, a->online, x, dq, n, a->exec);
}

static tq_status net_infer(tq_dqn *a, float *q, const float *x)
{
    return tq_net_infer_ex_f32(q, a->infer_ws, a->online, x, a->exec);
}

void tq_dqn_set_exec(tq_dqn *a, const tq_exec *ex)
{
    TQ_ASSERT(a);
    a->exec = ex;
    a->fx.exec = ex; /* the fx learner's kernels (same bits with fast and ref) */
}

/* ---- config ----------------------------------------------------------------------------- */

tq_dqn_config tq_dqn_default_config(void)
{
    tq_dqn_config c;
    memset(&c, 0, sizeof c);
    c.adam = tq_adam_default_config();
    c.gamma = 0.99f;
    c.eps_start = 1.0f;
    c.eps_end = 0.1f;
    c.eps_decay_steps = 100000;
    c.batch = 32;
    c.replay_capacity = 100000;
    c.target_sync = 1000;
    c.train_freq = 1;
    c.learning_starts = 0;
    c.loss = TQ_LOSS_MSE;
    c.huber_delta = 1.0f;
    c.grad_clip = 0.0f;
    c.double_dqn = 0;
    c.action_repeat = 1;
    c.n_step = 1;
    c.no_reward_steps = 0;
    c.early_end_terminal = 0;
    c.numeric = TQ_NUMERIC_F32;
    c.fx_reward_exp = -8;
    return c;
}

/* x * 2^frac rounded, or 0 when it is outside 1..max (not representable) */
static uint64_t fx_const(float x, int frac, uint64_t max)
{
    if (!(x >= 0.0f) || !isfinite(x) || (double)x * ldexp(1.0, frac) >= (double)max + 0.5)
        return 0;
    return tq_fx_const_from_f32(x, frac, max);
}

tq_status tq_dqn_fx_config_of(tq_dqn_fx_config *fx, const char **field, const tq_dqn_config *c)
{
    const char *bad = NULL;
    tq_dqn_fx_config o = tq_dqn_fx_default_config();
    if (fx == NULL || c == NULL) {
        bad = "config";
        goto out;
    }
    o.learn.gamma_q30 = (uint32_t)tq_fx_const_from_f32(c->gamma, 30, 1u << 30);
    o.learn.loss = c->loss;
    o.learn.huber_delta_q16 = (uint32_t)fx_const(c->huber_delta, 16, 0xffffffffu);
    o.learn.max_norm_q16 = (uint32_t)fx_const(c->grad_clip, 16, 0xffffffffu);
    o.learn.adam.lr_q32 = (uint32_t)fx_const(c->adam.lr, 32, 0xffffffffu);
    o.learn.adam.beta1_q32 = (uint32_t)fx_const(c->adam.beta1, 32, 0xffffffffu);
    o.learn.adam.beta2_q32 = (uint32_t)fx_const(c->adam.beta2, 32, 0xffffffffu);
    o.learn.adam.eps_q60 = fx_const(c->adam.eps, 60, (uint64_t)1 << 50);
    o.reward_exp = c->fx_reward_exp;
    o.double_dqn = c->double_dqn;
    o.batch = c->batch;
    if (o.learn.adam.lr_q32 == 0)
        bad = "lr";
    else if (o.learn.adam.beta1_q32 == 0 && c->adam.beta1 != 0.0f)
        bad = "adam_beta1";
    else if (o.learn.adam.beta2_q32 == 0 && c->adam.beta2 != 0.0f)
        bad = "adam_beta2";
    else if (o.learn.adam.eps_q60 == 0)
        bad = "adam_eps";
    else if (o.learn.huber_delta_q16 == 0)
        bad = "huber_delta";
    else if (o.learn.max_norm_q16 == 0 && c->grad_clip != 0.0f)
        bad = "grad_clip";
    else if (tq_dqn_fx_config_check(&o, &bad) == TQ_OK)
        *fx = o;
out:
    if (field)
        *field = bad;
    return bad ? TQ_ERR_ARG : TQ_OK;
}

static int in01(float v) { return v >= 0.0f && v <= 1.0f; }

tq_status tq_dqn_config_check(const tq_dqn_config *c, const char **field)
{
    const char *bad = NULL;
    const uint32_t big = 0x80000000u;
    if (c == NULL)
        bad = "config";
    else if (!(c->adam.lr > 0.0f) || !isfinite(c->adam.lr))
        bad = "lr";
    else if (!(c->adam.beta1 >= 0.0f && c->adam.beta1 < 1.0f))
        bad = "adam_beta1";
    else if (!(c->adam.beta2 >= 0.0f && c->adam.beta2 < 1.0f))
        bad = "adam_beta2";
    else if (!(c->adam.eps > 0.0f) || !isfinite(c->adam.eps))
        bad = "adam_eps";
    else if (!in01(c->gamma))
        bad = "gamma";
    else if (!in01(c->eps_start))
        bad = "epsilon_start";
    else if (!in01(c->eps_end))
        bad = "epsilon_end";
    else if (c->eps_decay_steps > big)
        bad = "epsilon_decay_steps";
    else if (c->batch < 1 || c->batch > TQ_MAX_BATCH)
        bad = "batch_size";
    else if (c->replay_capacity < TQ_REPLAY_MIN_CAPACITY || c->replay_capacity > big)
        bad = "replay_capacity";
    else if (c->target_sync < 1 || c->target_sync > big)
        bad = "target_sync";
    else if (c->train_freq < 1 || c->train_freq > big)
        bad = "train_freq";
    else if (c->learning_starts > big)
        bad = "learning_starts";
    else if (c->loss != TQ_LOSS_MSE && c->loss != TQ_LOSS_HUBER)
        bad = "loss";
    else if (!(c->huber_delta > 0.0f) || !isfinite(c->huber_delta))
        bad = "huber_delta";
    else if (!(c->grad_clip >= 0.0f) || !isfinite(c->grad_clip))
        bad = "grad_clip";
    else if (c->double_dqn != 0 && c->double_dqn != 1)
        bad = "double_dqn";
    else if (c->action_repeat < 1 || c->action_repeat > 64)
        bad = "action_repeat";
    else if (c->n_step < 1 || c->n_step > TQ_REPLAY_MAX_NSTEP ||
             (c->n_step != 1 && c->numeric == TQ_NUMERIC_FX))
        bad = "n_step";
    else if (c->no_reward_steps > big)
        bad = "no_reward_steps";
    else if ((c->early_end_terminal != 0 && c->early_end_terminal != 1) ||
             (c->early_end_terminal && c->numeric == TQ_NUMERIC_FX))
        bad = "early_end_terminal";
    else if (c->numeric != TQ_NUMERIC_F32 && c->numeric != TQ_NUMERIC_FX)
        bad = "numeric";
    else if (c->fx_reward_exp < TQ_DQN_FX_REWARD_EXP_MIN ||
             c->fx_reward_exp > TQ_DQN_FX_REWARD_EXP_MAX)
        bad = "fx_reward_exp";
    else if (c->numeric == TQ_NUMERIC_FX) {
        tq_dqn_fx_config fx;
        (void)tq_dqn_fx_config_of(&fx, &bad, c);
    }
    if (field)
        *field = bad;
    return bad ? TQ_ERR_ARG : TQ_OK;
}

/* ---- memory ----------------------------------------------------------------------------- */

#define ALIGN 64u

typedef struct layout {
    size_t online, target, grads, m, v, ws, ws_target, infer_ws, x, bs, bs_next, q, q_next, dq,
        reward_b, target_b, action_b, done_b, steps_b, fx, fx_bytes, frame, stack, replay, total;
} layout;

static size_t take(size_t *at, size_t bytes)
{
    size_t off = (*at + ALIGN - 1) / ALIGN * ALIGN;
    *at = off + bytes;
    return off;
}

/* the float32 network's blocks have size 0 with numeric fx, which has fx_mem instead */
static void make_layout(layout *l, const tq_dqn_config *c)
{
    const size_t f = c->numeric == TQ_NUMERIC_F32; /* 1: float blocks present */
    const size_t P = f * TQ_NET_N_PARAMS * 4, B = f * (size_t)c->batch;
    const size_t X = (size_t)TQ_NET_IN_SIZE * 4;
    tq_dqn_fx_config fx;
    size_t fx_bytes = 0;
    if (!f && tq_dqn_fx_config_of(&fx, NULL, c) == TQ_OK)
        fx_bytes = tq_dqn_fx_mem_size(&fx);
    size_t at = 0;
    l->online = take(&at, P);
    l->target = take(&at, P);
    l->grads = take(&at, P);
    l->m = take(&at, P);
    l->v = take(&at, P);
    l->ws = take(&at, f * tq_net_train_ws_size_f32() * 4);
    l->ws_target = take(&at, f * tq_net_train_ws_size_f32() * 4);
    l->infer_ws = take(&at, f * tq_net_infer_ws_size_f32() * 4);
    l->x = take(&at, f * X);
    l->bs = take(&at, B * X);
    l->bs_next = take(&at, B * X);
    l->q = take(&at, B * TQ_NET_N_ACTIONS * 4);
    l->q_next = take(&at, B * TQ_NET_N_ACTIONS * 4);
    l->dq = take(&at, B * TQ_NET_N_ACTIONS * 4);
    l->reward_b = take(&at, B * 4);
    l->target_b = take(&at, B * 4);
    l->action_b = take(&at, B);
    l->done_b = take(&at, B);
    l->steps_b = take(&at, B);
    l->fx = take(&at, fx_bytes);
    l->fx_bytes = fx_bytes;
    l->frame = take(&at, TQ_PP_FRAME);
    l->stack = take(&at, sizeof(tq_frame_stack));
    l->replay = take(&at, tq_replay_mem_size(c->replay_capacity));
    l->total = at + ALIGN; /* room to align the caller's block */
}

size_t tq_dqn_mem_size(const tq_dqn_config *cfg)
{
    if (tq_dqn_config_check(cfg, NULL) != TQ_OK)
        return 0;
    layout l;
    make_layout(&l, cfg);
    return l.total;
}

tq_status tq_dqn_init(tq_dqn *a, void *mem, size_t mem_bytes, const tq_dqn_config *cfg,
                      uint64_t seed)
{
    if (a == NULL || mem == NULL || tq_dqn_config_check(cfg, NULL) != TQ_OK)
        return TQ_ERR_ARG;
    layout l;
    make_layout(&l, cfg);
    if (mem_bytes < l.total)
        return TQ_ERR_SIZE;
    uint8_t *base = (uint8_t *)mem + (ALIGN - (uintptr_t)mem % ALIGN) % ALIGN;
    memset(a, 0, sizeof *a);
    a->cfg = *cfg;
    a->frame = base + l.frame;
    a->stack = (tq_frame_stack *)(void *)(base + l.stack);
    tq_status st = tq_replay_init(&a->replay, base + l.replay,
                                  tq_replay_mem_size(cfg->replay_capacity),
                                  cfg->replay_capacity);
    if (st != TQ_OK)
        return st;
    tq_rng init_rng;
    tq_rng_seed(&init_rng, seed, 0);
    if (cfg->numeric == TQ_NUMERIC_FX) {
        tq_dqn_fx_config fx;
        if ((st = tq_dqn_fx_config_of(&fx, NULL, cfg)) != TQ_OK ||
            (st = tq_dqn_fx_init(&a->fx, base + l.fx, l.fx_bytes, &fx, &init_rng)) != TQ_OK)
            return st;
        tq_rng_seed(&a->rng, seed, 1);
        return TQ_OK;
    }
    a->online = (float *)(void *)(base + l.online);
    a->target = (float *)(void *)(base + l.target);
    a->grads = (float *)(void *)(base + l.grads);
    a->adam_m = (float *)(void *)(base + l.m);
    a->adam_v = (float *)(void *)(base + l.v);
    a->ws = (float *)(void *)(base + l.ws);
    a->ws_target = (float *)(void *)(base + l.ws_target);
    a->infer_ws = (float *)(void *)(base + l.infer_ws);
    a->x = (float *)(void *)(base + l.x);
    a->bs = (float *)(void *)(base + l.bs);
    a->bs_next = (float *)(void *)(base + l.bs_next);
    a->q = (float *)(void *)(base + l.q);
    a->q_next = (float *)(void *)(base + l.q_next);
    a->dq = (float *)(void *)(base + l.dq);
    a->reward_b = (float *)(void *)(base + l.reward_b);
    a->target_b = (float *)(void *)(base + l.target_b);
    a->action_b = base + l.action_b;
    a->done_b = base + l.done_b;
    a->steps_b = base + l.steps_b;
    tq_net_init_f32(a->online, &init_rng);
    memcpy(a->target, a->online, (size_t)TQ_NET_N_PARAMS * 4);
    memset(a->adam_m, 0, (size_t)TQ_NET_N_PARAMS * 4);
    memset(a->adam_v, 0, (size_t)TQ_NET_N_PARAMS * 4);
    memset(a->grads, 0, (size_t)TQ_NET_N_PARAMS * 4);
    tq_rng_seed(&a->rng, seed, 1);
    return TQ_OK;
}

/* ---- acting ----------------------------------------------------------------------------- */

float tq_dqn_epsilon(const tq_dqn *a)
{
    const tq_dqn_config *c = &a->cfg;
    if (c->eps_decay_steps == 0 || a->agent_steps >= c->eps_decay_steps)
        return c->eps_end;
    float f = (float)a->agent_steps / (float)c->eps_decay_steps;
    return c->eps_start + (c->eps_end - c->eps_start) * f;
}

static int argmax(const float *q, int n)
{
    int best = 0;
    for (int k = 1; k < n; k++)
        if (q[k] > q[best])
            best = k;
    return best;
}

tq_status tq_dqn_greedy(int *action, float *q, tq_dqn *a, const float *x)
{
    if (action == NULL || a == NULL || x == NULL)
        return TQ_ERR_ARG;
    if (a->cfg.numeric != TQ_NUMERIC_F32)
        return TQ_ERR_STATE; /* the fx network acts from frames: tq_dqn_greedy_stack */
    float qq[TQ_NET_N_ACTIONS];
    tq_status st = net_infer(a, qq, x);
    if (st != TQ_OK)
        return st;
    *action = argmax(qq, TQ_NET_N_ACTIONS);
    if (q)
        memcpy(q, qq, sizeof qq);
    return TQ_OK;
}

tq_status tq_dqn_greedy_stack(int *action, float *q, tq_dqn *a)
{
    if (action == NULL || a == NULL)
        return TQ_ERR_ARG;
    if (a->cfg.numeric == TQ_NUMERIC_F32) {
        tq_stack_to_f32(a->x, a->stack);
        return tq_dqn_greedy(action, q, a, a->x);
    }
    const uint8_t *f[TQ_PP_STACK];
    for (int k = 0; k < TQ_PP_STACK; k++)
        f[k] = a->stack->frames[k];
    int16_t qq[TQ_NET_N_ACTIONS];
    int e = 0;
    tq_status st = tq_dqn_fx_greedy(action, qq, &e, &a->fx, f);
    if (st == TQ_OK && q)
        for (int k = 0; k < TQ_NET_N_ACTIONS; k++)
            q[k] = ldexpf((float)qq[k], e);
    return st;
}

/* epsilon-greedy on the agent's stack (tq_dqn_act's draws) */
static tq_status act_stack(int *action, int *explored, tq_dqn *a, float epsilon)
{
    float u = tq_rng_f32(&a->rng);
    if (u < epsilon) {
        *action = (int)tq_rng_below(&a->rng, TQ_NET_N_ACTIONS);
        *explored = 1;
        return TQ_OK;
    }
    *explored = 0;
    return tq_dqn_greedy_stack(action, NULL, a);
}

tq_status tq_dqn_act(int *action, int *explored, tq_dqn *a, const float *x, float epsilon)
{
    if (action == NULL || a == NULL || x == NULL)
        return TQ_ERR_ARG;
    float u = tq_rng_f32(&a->rng);
    if (u < epsilon) {
        *action = (int)tq_rng_below(&a->rng, TQ_NET_N_ACTIONS);
        if (explored)
            *explored = 1;
        return TQ_OK;
    }
    if (explored)
        *explored = 0;
    return tq_dqn_greedy(action, NULL, a, x);
}

/* ---- learning --------------------------------------------------------------------------- */

/* 1 if no x[i] is an infinity or a NaN (exponent bits all ones): one OR over all of them,
 * which GCC vectorises (an early-exit isfinite loop ran a float at a time, 0.3 ms a learn
 * step over the 677,429 weights) */
static int all_finite(const float *x, size_t n)
{
    uint32_t bad = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t b;
        memcpy(&b, x + i, sizeof b);
        bad |= (b & 0x7f800000u) == 0x7f800000u;
    }
    return !bad;
}

typedef struct finite_job {
    const float *x;
    size_t n;
    int ntasks, ok[TQ_MAX_THREADS];
} finite_job;

static void finite_task(void *arg, int t)
{
    finite_job *j = arg;
    const size_t i0 = j->n * (size_t)t / (size_t)j->ntasks;
    j->ok[t] = all_finite(j->x + i0, j->n * (size_t)(t + 1) / (size_t)j->ntasks - i0);
}

/* all_finite on the exec's tasks (the weights after the learn step's Adam) */
static int all_finite_ex(const float *x, size_t n, const tq_exec *ex)
{
    if (tq_exec_tasks(ex) < 2)
        return all_finite(x, n);
    finite_job j = {x, n, tq_exec_tasks(ex), {0}};
    ex->parallel_for(ex->pool, finite_task, &j, j.ntasks);
    int ok = 1;
    for (int t = 0; t < j.ntasks; t++)
        ok &= j.ok[t];
    return ok;
}

/* reward r as int16 at 2^e, rounded to nearest (half away from zero), saturated and counted */
static int16_t reward_fx(tq_dqn *a, float r, int e)
{
    double v = ldexp((double)r, -e);
    v = v < 0 ? -floor(-v + 0.5) : floor(v + 0.5);
    if (v > TQ_FX16_MAX || v < TQ_FX16_MIN) {
        a->fx_reward_clamped++;
        return v > 0 ? TQ_FX16_MAX : TQ_FX16_MIN;
    }
    return (int16_t)v;
}

/* the fx learn step: the minibatch drawn as tq_replay_sample_f32 draws it */
static tq_status learn_fx(float *loss, float *grad_norm, tq_dqn *a)
{
    const tq_replay *rb = &a->replay;
    const int n = a->cfg.batch;
    uint64_t idx[TQ_MAX_BATCH];
    tq_status st = tq_replay_sample_idx(idx, &a->replay, &a->rng, n);
    if (st != TQ_OK)
        return st;
    for (int b = 0; b < n; b++) {
        const uint8_t *s[TQ_PP_STACK], *s2[TQ_PP_STACK];
        size_t k = (size_t)(idx[b] % rb->capacity);
        if ((st = tq_replay_stack(s, rb, idx[b])) != TQ_OK ||
            (st = tq_replay_stack(s2, rb, idx[b] + 1)) != TQ_OK ||
            (st = tq_dqn_fx_put_sample(&a->fx, b, s, s2, rb->action[k],
                                       reward_fx(a, rb->reward[k], a->cfg.fx_reward_exp),
                                       rb->done[k])) != TQ_OK)
            return st;
    }
    tq_net_fx_learn_stats stats;
    if ((st = tq_dqn_fx_learn(&stats, &a->fx, &a->rng)) != TQ_OK)
        return st;
    if (loss)
        *loss = (float)ldexp((double)stats.loss, stats.e_loss);
    if (grad_norm)
        *grad_norm = (float)ldexp((double)stats.grad_norm, stats.e_grad_norm);
    a->adam_step = a->fx.opt.adam.step;
    a->grad_steps++;
    return TQ_OK;
}

/* rows b0..b1-1 of the minibatch drawn as idx: s, s', action, return, done and window
 * (n_step 1: tq_replay_fill_f32's rows, every window 1) */
static void fill_rows(tq_dqn *a, const uint64_t *idx, int b0, int b1)
{
    tq_replay_fill_nstep_f32(a->bs, a->bs_next, a->action_b, a->reward_b, a->done_b, a->steps_b,
                             idx, b0, b1, &a->replay, a->cfg.n_step, a->cfg.gamma);
}

/* The f32 learn step on two threads (exec.h, threads == 2): the work between the draws and
 * the backward runs as two tasks of the host's parallel-for instead of one after the other,
 * each with the fast kernels on one thread: first the two halves of the minibatch converted
 * to float, then (tq_net_forward2_ex_f32) the target network's forward on s' (its own
 * workspace) beside the online network's forward on s (plain DQN) or on s' (double DQN; its
 * forward on s then follows with the kernels split, and overwrites the activations of s' as
 * the serial order does). The tasks write disjoint memory and compute exactly what the serial
 * code computes, so the bits are those of one thread (the kernels give the same bits for any
 * thread count). The backward and Adam then split over the threads inside. */
typedef struct learn_job {
    tq_dqn *a;
    const uint64_t *idx;
} learn_job;

/* half t of the minibatch */
static void sample_task(void *arg, int t)
{
    const learn_job *j = arg;
    tq_dqn *a = j->a;
    const int n = a->cfg.batch;
    fill_rows(a, j->idx, n * t / 2, n * (t + 1) / 2);
}

static int learn_two_tasks(const tq_dqn *a)
{
    return tq_exec_tasks(a->exec) == 2;
}

/* the TD targets from q_next = target(s'): eq. 8, or with double DQN the target network's
 * value of the online network's choice on s' (q = online(s')); row i bootstraps gamma^m, m =
 * steps_b[i] its n-step window (the powers in float as the replay's return sums them; m = 1:
 * gamma itself) */
static void td_targets(tq_dqn *a)
{
    const tq_dqn_config *c = &a->cfg;
    const int A = TQ_NET_N_ACTIONS;
    if (!c->double_dqn && c->n_step == 1) {
        tq_td_target_f32(a->target_b, a->q_next, a->reward_b, a->done_b, c->gamma, c->batch, A);
        return;
    }
    float gpow[TQ_REPLAY_MAX_NSTEP + 1];
    gpow[0] = 1.0f;
    for (int m = 1; m <= c->n_step; m++)
        gpow[m] = gpow[m - 1] * c->gamma;
    for (int i = 0; i < c->batch; i++) {
        const float *qn = a->q_next + (size_t)i * A;
        int best = c->double_dqn ? argmax(a->q + (size_t)i * A, A) : argmax(qn, A);
        a->target_b[i] = a->reward_b[i] + (a->done_b[i] ? 0.0f : gpow[a->steps_b[i]] * qn[best]);
    }
}

/* the minibatch (the draws on this thread in tq_replay_sample_f32's order, the rows filled
 * here or, with two threads, as learn_job's halves), the target network's forward on s'
 * beside the online network's on s (plain DQN) or on s' (double DQN's choice; its forward on
 * s follows and overwrites those activations), and the TD targets */
static tq_status learn_forwards(tq_dqn *a)
{
    const tq_dqn_config *c = &a->cfg;
    const int n = c->batch;
    uint64_t idx[TQ_MAX_BATCH];
    tq_status st = tq_replay_sample_idx(idx, &a->replay, &a->rng, n);
    if (st != TQ_OK)
        return st;
    if (learn_two_tasks(a)) {
        learn_job j = {a, idx};
        a->exec->parallel_for(a->exec->pool, sample_task, &j, 2);
    } else {
        fill_rows(a, idx, 0, n);
    }
    if ((st = net_forward2(a, c->double_dqn ? a->bs_next : a->bs, n)) != TQ_OK)
        return st;
    td_targets(a);
    return c->double_dqn ? net_forward(a, a->q, a->ws, a->online, a->bs, n) : TQ_OK;
}

tq_status tq_dqn_learn(float *loss, float *grad_norm, tq_dqn *a)
{
    if (a == NULL)
        return TQ_ERR_ARG;
    if (a->cfg.numeric == TQ_NUMERIC_FX)
        return learn_fx(loss, grad_norm, a);
    const tq_dqn_config *c = &a->cfg;
    const int n = c->batch, A = TQ_NET_N_ACTIONS;
    tq_status st = learn_forwards(a);
    if (st != TQ_OK)
        return st;
    float l = 0.0f;
    st = tq_td_loss_f32(&l, a->dq, a->q, a->action_b, a->target_b, n, A, c->loss,
                        c->huber_delta);
    if (st != TQ_OK)
        return st;
    if ((st = net_backward(a, a->bs, a->dq, n)) != TQ_OK)
        return st;
    float norm = c->grad_clip > 0.0f
                     ? tq_clip_grad_norm_ex_f32(a->grads, TQ_NET_N_PARAMS, c->grad_clip, a->exec)
                     : tq_grad_norm_ex_f32(a->grads, TQ_NET_N_PARAMS, a->exec);
    if (loss)
        *loss = l;
    if (grad_norm)
        *grad_norm = norm;
    if (!isfinite(l) || !isfinite(norm))
        return TQ_ERR_RANGE;
    /* split over the exec's tasks, elementwise: the same bits as serial */
    st = tq_adam_step_ex_f32(a->online, a->adam_m, a->adam_v, &a->adam_step, a->grads,
                             TQ_NET_N_PARAMS, &c->adam, a->exec);
    if (st != TQ_OK)
        return st;
    a->grad_steps++;
    /* numeric health at the step it happens: a finite gradient can still carry a weight out
     * of range (an overflowing update, a corrupt moment); the target is a copy of these */
    return all_finite_ex(a->online, TQ_NET_N_PARAMS, a->exec) ? TQ_OK : TQ_ERR_RANGE;
}

/* the agent's config becomes c if c is valid; else TQ_ERR_ARG and the agent unchanged */
static tq_status set_config(tq_dqn *a, const tq_dqn_config *c)
{
    if (tq_dqn_config_check(c, NULL) != TQ_OK)
        return TQ_ERR_ARG;
    a->cfg = *c;
    return TQ_OK;
}

tq_status tq_dqn_set_lr(tq_dqn *a, float lr)
{
    if (a == NULL)
        return TQ_ERR_ARG;
    tq_dqn_config c = a->cfg;
    c.adam.lr = lr;
    if (set_config(a, &c) != TQ_OK) /* the check covers the rate's Q32 form with numeric fx */
        return TQ_ERR_ARG;
    if (c.numeric == TQ_NUMERIC_FX) { /* the fixed-point Adam reads its own copy */
        tq_dqn_fx_config fx;
        (void)tq_dqn_fx_config_of(&fx, NULL, &c);
        a->fx.cfg.learn.adam.lr_q32 = fx.learn.adam.lr_q32;
    }
    return TQ_OK;
}

tq_status tq_dqn_set_eps_end(tq_dqn *a, float eps_end)
{
    if (a == NULL)
        return TQ_ERR_ARG;
    tq_dqn_config c = a->cfg;
    c.eps_end = eps_end;
    return set_config(a, &c);
}

tq_status tq_dqn_set_early_end_terminal(tq_dqn *a, int on)
{
    if (a == NULL)
        return TQ_ERR_ARG;
    tq_dqn_config c = a->cfg;
    c.early_end_terminal = on;
    return set_config(a, &c);
}

void tq_dqn_sync_target(tq_dqn *a)
{
    TQ_ASSERT(a != NULL);
    if (a->cfg.numeric == TQ_NUMERIC_FX) {
        tq_dqn_fx_sync_target(&a->fx);
        a->target_syncs++;
        return;
    }
    memcpy(a->target, a->online, (size_t)TQ_NET_N_PARAMS * 4);
    a->target_syncs++;
}

int tq_dqn_weights_finite(const tq_dqn *a)
{
    if (a->cfg.numeric == TQ_NUMERIC_FX)
        return 1; /* integers */
    return all_finite(a->online, TQ_NET_N_PARAMS) && all_finite(a->target, TQ_NET_N_PARAMS);
}

/* ---- the environment loop --------------------------------------------------------------- */

static tq_status observe(tq_dqn *a, const tq_env *env)
{
    const uint8_t *obs = env->observation ? env->observation(env->self) : NULL;
    if (obs == NULL)
        return TQ_ERR_STATE;
    return tq_preprocess_frame(a->frame, obs, env->obs_h, env->obs_w, env->obs_c);
}

tq_status tq_dqn_episode_begin(tq_dqn *a, const tq_env *env, uint64_t seed, int use_seed)
{
    if (a == NULL || env == NULL || env->reset == NULL || env->step_discrete == NULL ||
        env->n_actions != TQ_NET_N_ACTIONS || env->obs_c != 3 ||
        env->obs_h < TQ_PP_ROW0 + TQ_PP_H || env->obs_w < TQ_PP_COL0 + TQ_PP_W)
        return TQ_ERR_ARG;
    tq_status st = env->reset(env->self, seed, use_seed, NULL);
    if (st != TQ_OK)
        return st;
    if ((st = observe(a, env)) != TQ_OK)
        return st;
    tq_stack_reset(a->stack, a->frame);
    if ((st = tq_replay_begin_episode(&a->replay, a->frame)) != TQ_OK)
        return st;
    a->steps_no_reward = 0;
    a->in_episode = 1;
    return TQ_OK;
}

tq_status tq_dqn_episode_step(tq_dqn_step_info *info, tq_dqn *a, const tq_env *env)
{
    if (info == NULL || a == NULL || env == NULL)
        return TQ_ERR_ARG;
    memset(info, 0, sizeof *info);
    if (!a->in_episode)
        return TQ_ERR_STATE;
    const tq_dqn_config *c = &a->cfg;
    tq_status st = act_stack(&info->action, &info->explored, a, tq_dqn_epsilon(a));
    if (st != TQ_OK)
        return st;
    for (int k = 0; k < c->action_repeat; k++) {
        tq_env_step r;
        if ((st = env->step_discrete(env->self, info->action, NULL, &r)) != TQ_OK)
            return st;
        info->frames++;
        a->env_steps++;
        info->reward += r.reward;
        info->terminated = r.terminated != 0;
        info->truncated = r.truncated != 0;
        if (r.terminated || r.truncated)
            break;
    }
    a->agent_steps++;
    if ((st = observe(a, env)) != TQ_OK)
        return st;
    tq_stack_push(a->stack, a->frame);
    a->steps_no_reward = info->reward > 0.0 ? 0 : a->steps_no_reward + 1;
    if (c->no_reward_steps > 0 && a->steps_no_reward >= c->no_reward_steps &&
        !info->terminated && !info->truncated)
        info->early_end = 1;
    /* the replay's done flag: a termination, or an early end when it counts as one */
    const int done_flag = info->terminated || (info->early_end && c->early_end_terminal);
    st = tq_replay_add(&a->replay, info->action, (float)info->reward, done_flag, a->frame);
    if (st != TQ_OK)
        return st;
    info->done = info->terminated || info->truncated || info->early_end;
    if (info->done)
        a->in_episode = 0;
    if (a->agent_steps >= c->learning_starts && a->agent_steps >= (uint64_t)c->batch &&
        a->agent_steps % c->train_freq == 0) {
        st = tq_dqn_learn(&info->loss, &info->grad_norm, a);
        if (st != TQ_OK)
            return st;
        info->learned = 1;
    }
    if (a->agent_steps % c->target_sync == 0)
        tq_dqn_sync_target(a);
    return TQ_OK;
}
