/* tinyq — the DQN agent's fixed-point learner (dqn_fx.h). Integer only: no float or double. */
#include "tinyq/dqn_fx.h"

#include <string.h>

#include "tinyq/config.h"
#include "tinyq/preprocess.h"

#define ALIGN 64u
#define A_ TQ_NET_N_ACTIONS

tq_dqn_fx_config tq_dqn_fx_default_config(void)
{
    tq_dqn_fx_config c;
    memset(&c, 0, sizeof c);
    c.learn = tq_net_fx_learn_default_config();
    c.learn.max_norm_q16 = 0;
    c.reward_exp = -8;
    c.double_dqn = 0;
    c.batch = 32;
    return c;
}

tq_status tq_dqn_fx_config_check(const tq_dqn_fx_config *c, const char **field)
{
    const char *bad = NULL;
    if (c == NULL)
        bad = "config";
    else if (c->learn.gamma_q30 > (1u << 30))
        bad = "gamma";
    else if (c->learn.loss != TQ_LOSS_MSE && c->learn.loss != TQ_LOSS_HUBER)
        bad = "loss";
    else if (c->learn.huber_delta_q16 < 1)
        bad = "huber_delta";
    else if (c->learn.adam.lr_q32 < 1)
        bad = "lr";
    else if (c->learn.adam.eps_q60 < 1 || c->learn.adam.eps_q60 > ((uint64_t)1 << 50))
        bad = "adam_eps";
    else if (c->learn.adam.rounding != TQ_FX_ROUND_NEAREST &&
             c->learn.adam.rounding != TQ_FX_ROUND_STOCHASTIC)
        bad = "rounding";
    else if (c->reward_exp < TQ_DQN_FX_REWARD_EXP_MIN || c->reward_exp > TQ_DQN_FX_REWARD_EXP_MAX)
        bad = "fx_reward_exp";
    else if (c->double_dqn != 0 && c->double_dqn != 1)
        bad = "double_dqn";
    else if (c->batch < 1 || c->batch > TQ_MAX_BATCH)
        bad = "batch_size";
    if (field)
        *field = bad;
    return bad ? TQ_ERR_ARG : TQ_OK;
}

typedef struct layout {
    size_t online, target, grads, m, r, ws, infer_ws, x, bs, bs_next, reward_b, action_b, done_b,
        total;
} layout;

static size_t take(size_t *at, size_t bytes)
{
    size_t off = (*at + ALIGN - 1) / ALIGN * ALIGN;
    *at = off + bytes;
    return off;
}

static void make_layout(layout *l, int batch)
{
    const size_t P = TQ_NET_N_PARAMS, B = (size_t)batch, X = (size_t)TQ_NET_IN_SIZE * 2;
    size_t at = 0;
    l->online = take(&at, P * 2);
    l->target = take(&at, P * 2);
    l->grads = take(&at, P * 2);
    l->m = take(&at, P * 4);
    l->r = take(&at, P * 4);
    l->ws = take(&at, tq_net_train_ws_size_fx());
    l->infer_ws = take(&at, tq_net_infer_ws_size_fx());
    l->x = take(&at, X);
    l->bs = take(&at, B * X);
    l->bs_next = take(&at, B * X);
    l->reward_b = take(&at, B * 2);
    l->action_b = take(&at, B);
    l->done_b = take(&at, B);
    l->total = at + ALIGN;
}

size_t tq_dqn_fx_mem_size(const tq_dqn_fx_config *cfg)
{
    if (tq_dqn_fx_config_check(cfg, NULL) != TQ_OK)
        return 0;
    layout l;
    make_layout(&l, cfg->batch);
    return l.total;
}

tq_status tq_dqn_fx_init(tq_dqn_fx *f, void *mem, size_t mem_bytes, const tq_dqn_fx_config *cfg,
                         tq_rng *init_rng)
{
    if (f == NULL || mem == NULL || init_rng == NULL || tq_dqn_fx_config_check(cfg, NULL) != TQ_OK)
        return TQ_ERR_ARG;
    layout l;
    make_layout(&l, cfg->batch);
    if (mem_bytes < l.total)
        return TQ_ERR_SIZE;
    uint8_t *base = (uint8_t *)mem + (ALIGN - (uintptr_t)mem % ALIGN) % ALIGN;
    memset(f, 0, sizeof *f);
    f->cfg = *cfg;
    f->online = (int16_t *)(void *)(base + l.online);
    f->target = (int16_t *)(void *)(base + l.target);
    f->grads = (int16_t *)(void *)(base + l.grads);
    f->ws = base + l.ws;
    f->infer_ws = base + l.infer_ws;
    f->x = (int16_t *)(void *)(base + l.x);
    f->bs = (int16_t *)(void *)(base + l.bs);
    f->bs_next = (int16_t *)(void *)(base + l.bs_next);
    f->reward_b = (int16_t *)(void *)(base + l.reward_b);
    f->action_b = base + l.action_b;
    f->done_b = base + l.done_b;
    tq_net_init_fx(f->online, &f->online_scales, init_rng);
    memset(f->grads, 0, (size_t)TQ_NET_N_PARAMS * 2);
    tq_net_fx_opt_init(&f->opt, (int32_t *)(void *)(base + l.m), (int32_t *)(void *)(base + l.r));
    memset(f->reward_b, 0, (size_t)cfg->batch * 2);
    memset(f->action_b, 0, (size_t)cfg->batch);
    memset(f->done_b, 0, (size_t)cfg->batch);
    tq_dqn_fx_sync_target(f);
    return TQ_OK;
}

static void stack_in(int16_t *x, const uint8_t *const *frames)
{
    for (int k = 0; k < TQ_PP_STACK; k++)
        tq_net_fx_obs_from_u8(x + (size_t)k * TQ_PP_FRAME, frames[k], TQ_PP_FRAME);
}

/* lowest index among ties, as the float32 agent */
static int argmax16(const int16_t *q)
{
    int best = 0;
    for (int k = 1; k < A_; k++)
        if (q[k] > q[best])
            best = k;
    return best;
}

tq_status tq_dqn_fx_greedy(int *action, int16_t *q, int *e_q, tq_dqn_fx *f,
                           const uint8_t *const *frames)
{
    if (action == NULL || f == NULL || frames == NULL)
        return TQ_ERR_ARG;
    for (int k = 0; k < TQ_PP_STACK; k++)
        if (frames[k] == NULL)
            return TQ_ERR_ARG;
    stack_in(f->x, frames);
    int16_t qq[A_];
    int e = 0;
    tq_status st = tq_net_infer_ex_fx(qq, &e, f->infer_ws, f->online, &f->online_scales, f->x,
                                      TQ_NET_FX_OBS_EXP, f->exec);
    if (st != TQ_OK)
        return st;
    *action = argmax16(qq);
    if (q)
        memcpy(q, qq, sizeof qq);
    if (e_q)
        *e_q = e;
    return TQ_OK;
}

tq_status tq_dqn_fx_put_sample(tq_dqn_fx *f, int b, const uint8_t *const *s,
                               const uint8_t *const *s_next, int action, int16_t reward, int done)
{
    if (f == NULL || s == NULL || s_next == NULL || b < 0 || b >= f->cfg.batch || action < 0 ||
        action >= A_ || reward < TQ_FX16_MIN || (done != 0 && done != 1))
        return TQ_ERR_ARG;
    for (int k = 0; k < TQ_PP_STACK; k++)
        if (s[k] == NULL || s_next[k] == NULL)
            return TQ_ERR_ARG;
    const size_t X = TQ_NET_IN_SIZE;
    stack_in(f->bs + (size_t)b * X, s);
    stack_in(f->bs_next + (size_t)b * X, s_next);
    f->action_b[b] = (uint8_t)action;
    f->reward_b[b] = reward;
    f->done_b[b] = (uint8_t)done;
    return TQ_OK;
}

tq_status tq_dqn_fx_learn(tq_net_fx_learn_stats *stats, tq_dqn_fx *f, tq_rng *rng)
{
    if (f == NULL || rng == NULL)
        return TQ_ERR_ARG;
    const tq_dqn_fx_config *c = &f->cfg;
    const int n = c->batch;
    int16_t qn[TQ_MAX_BATCH * A_], qo[TQ_MAX_BATCH * A_], y[TQ_MAX_BATCH];
    int e_qn = 0, e_qo = 0, e_y = 0;
    tq_status st;
    if (c->double_dqn) {
        /* the online network's choice on s' (its activations are overwritten below) */
        st = tq_net_forward_ex_fx(qo, &e_qo, f->ws, f->online, &f->online_scales, f->bs_next,
                                  TQ_NET_FX_OBS_EXP, n, f->exec);
        if (st != TQ_OK)
            return st;
    }
    st = tq_net_forward_ex_fx(qn, &e_qn, f->ws, f->target, &f->target_scales, f->bs_next,
                              TQ_NET_FX_OBS_EXP, n, f->exec);
    if (st != TQ_OK)
        return st;
    if (c->double_dqn) {
        /* every action's entry = the target's value at the online argmax, so the max that
         * tq_td_target_fx takes is that value */
        for (int i = 0; i < n; i++) {
            int16_t v = qn[(size_t)i * A_ + argmax16(qo + (size_t)i * A_)];
            for (int k = 0; k < A_; k++)
                qn[(size_t)i * A_ + k] = v;
        }
    }
    st = tq_td_target_fx(y, &e_y, qn, e_qn, f->reward_b, c->reward_exp, f->done_b,
                         c->learn.gamma_q30, n, A_);
    if (st != TQ_OK)
        return st;
    return tq_net_learn_target_ex_fx(stats, f->online, &f->online_scales, &f->opt, f->grads,
                                     &f->grad_scales, f->ws, rng, f->bs, TQ_NET_FX_OBS_EXP,
                                     f->action_b, y, e_y, n, &c->learn, f->exec);
}

void tq_dqn_fx_sync_target(tq_dqn_fx *f)
{
    TQ_ASSERT(f != NULL);
    memcpy(f->target, f->online, (size_t)TQ_NET_N_PARAMS * 2);
    f->target_scales = f->online_scales;
}

static int exps_ok(const tq_net_fx_scales *s)
{
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        if (s->e[t] < TQ_FX_EXP_MIN || s->e[t] > TQ_FX_EXP_MAX)
            return 0;
    return 1;
}

tq_status tq_dqn_fx_check(const tq_dqn_fx *f, const char **what)
{
    const char *w = NULL;
    if (f == NULL)
        w = "no agent";
    else if (!exps_ok(&f->online_scales))
        w = "online parameter exponent out of range";
    else if (!exps_ok(&f->target_scales))
        w = "target parameter exponent out of range";
    else if (!exps_ok(&f->opt.m_scales))
        w = "Adam m exponent out of range";
    else if (!exps_ok(&f->opt.r_scales))
        w = "Adam r exponent out of range";
    else if (f->opt.adam.beta1_pow_q32 > ((uint64_t)1 << 32) ||
             f->opt.adam.beta2_pow_q32 > ((uint64_t)1 << 32))
        w = "Adam bias-correction power out of range";
    else {
        for (size_t i = 0; i < TQ_NET_N_PARAMS && !w; i++) {
            if (f->online[i] < TQ_FX16_MIN || f->target[i] < TQ_FX16_MIN)
                w = "parameter -32768 (outside fx16)";
            else if (f->opt.m[i] < TQ_FX32_MIN || f->opt.r[i] < 0)
                w = "Adam moment out of range";
        }
    }
    if (what)
        *what = w;
    return w ? TQ_ERR_RANGE : TQ_OK;
}
