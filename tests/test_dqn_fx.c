/* tinyq tests — the DQN agent with numeric fx (dqn_fx.h, dqn.h) on the synthetic side env:
 *  - a learn step of the agent is bit for bit tq_net_learn_fx (net_fx.h) called by hand on
 *    the minibatch rebuilt independently from the replay (same RNG draws, observations from
 *    tq_net_fx_obs_from_u8, rewards rounded at 2^fx_reward_exp);
 *  - double DQN with online == target gives exactly the eq. 8 step (the argmax of the online
 *    network is then the target's), and differs once the networks differ;
 *  - the greedy action is the argmax of tq_net_infer_fx on the stack;
 *  - a checkpoint taken mid-run and loaded into a fresh agent continues bit-identically;
 *    an fx checkpoint is refused by an f32 agent and vice versa (by name), and one whose
 *    exponents or values are out of range is refused before anything is restored;
 *  - the fx config ranges (lr < 1, adam_eps, grad_clip, fx_reward_exp, numeric) are named. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/checkpoint.h"
#include "tinyq/dqn.h"
#include "util/side_env.h"

static tq_dqn_config fx_config(void)
{
    tq_dqn_config c = tq_dqn_default_config();
    c.numeric = TQ_NUMERIC_FX;
    c.adam.lr = 5e-4f;
    c.gamma = 0.5f;
    c.eps_decay_steps = 30;
    c.batch = 2;
    c.replay_capacity = 64;
    c.target_sync = 5;
    c.learning_starts = 8;
    c.grad_clip = 10.0f;
    c.fx_reward_exp = -6;
    return c;
}

/* agent steps without learning (learning_starts far away) to fill the replay */
static void fill(tq_dqn *a, const tq_env *env, int steps)
{
    tq_dqn_step_info info;
    assert_int_equal(tq_dqn_episode_begin(a, env, 11, 1), TQ_OK);
    for (int s = 0; s < steps; s++) {
        assert_int_equal(tq_dqn_episode_step(&info, a, env), TQ_OK);
        if (info.done)
            assert_int_equal(tq_dqn_episode_begin(a, env, 12 + (uint64_t)s, 1), TQ_OK);
    }
}

static int16_t round_reward(float r, int e)
{
    /* r * 2^-e, nearest, by hand: the side env's rewards are small multiples of 2^-k */
    float v = r;
    for (int k = 0; k < -e; k++)
        v *= 2.0f;
    return (int16_t)(v < 0 ? -(int)(-v + 0.5f) : (int)(v + 0.5f));
}

static void test_learn_step_is_net_learn_fx(void **state)
{
    (void)state;
    tq_dqn_config c = fx_config();
    c.learning_starts = 1000000;
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 3);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 12);
    fill(&a, &env, 30);
    /* the reference: the same minibatch drawn with a copy of the agent's RNG */
    const int n = c.batch;
    tq_rng rng = a.rng;
    uint64_t idx[8];
    assert_int_equal(tq_replay_sample_idx(idx, &a.replay, &rng, n), TQ_OK);
    const size_t X = TQ_NET_IN_SIZE;
    int16_t *s = malloc((size_t)n * X * 2), *s2 = malloc((size_t)n * X * 2);
    uint8_t act[8], done[8];
    int16_t rew[8];
    for (int b = 0; b < n; b++) {
        const uint8_t *f[4], *f2[4];
        assert_int_equal(tq_replay_stack(f, &a.replay, idx[b]), TQ_OK);
        assert_int_equal(tq_replay_stack(f2, &a.replay, idx[b] + 1), TQ_OK);
        for (int k = 0; k < 4; k++) {
            tq_net_fx_obs_from_u8(s + (size_t)b * X + (size_t)k * TQ_PP_FRAME, f[k], TQ_PP_FRAME);
            tq_net_fx_obs_from_u8(s2 + (size_t)b * X + (size_t)k * TQ_PP_FRAME, f2[k],
                                  TQ_PP_FRAME);
        }
        size_t k = idx[b] % c.replay_capacity;
        act[b] = a.replay.action[k];
        done[b] = a.replay.done[k];
        rew[b] = round_reward(a.replay.reward[k], c.fx_reward_exp);
    }
    int16_t *p = malloc(TQ_NET_N_PARAMS * 2), *g = malloc(TQ_NET_N_PARAMS * 2);
    int32_t *m = malloc(TQ_NET_N_PARAMS * 4), *r = malloc(TQ_NET_N_PARAMS * 4);
    void *ws = malloc(tq_net_train_ws_size_fx());
    memcpy(p, a.fx.online, TQ_NET_N_PARAMS * 2);
    tq_net_fx_scales ps = a.fx.online_scales, gs;
    tq_net_fx_opt opt;
    tq_net_fx_opt_init(&opt, m, r);
    /* a schedule's rate reaches the integer Adam (Q32: round(2.5e-5 * 2^32)); one that Q32
     * cannot hold is refused, the agent unchanged */
    assert_int_equal(tq_dqn_set_lr(&a, 2.5e-5f), TQ_OK);
    assert_int_equal(a.fx.cfg.learn.adam.lr_q32, 107374u);
    assert_int_equal(tq_dqn_set_lr(&a, 1.5f), TQ_ERR_ARG);
    assert_int_equal(a.fx.cfg.learn.adam.lr_q32, 107374u);
    assert_true(a.cfg.adam.lr == 2.5e-5f);
    tq_net_fx_learn_config lc = a.fx.cfg.learn;
    tq_net_fx_learn_stats st_ref;
    memset(&st_ref, 0, sizeof st_ref);
    assert_int_equal(tq_net_learn_fx(&st_ref, p, &ps, &opt, g, &gs, ws, &rng, a.fx.target,
                                     &a.fx.target_scales, s, TQ_NET_FX_OBS_EXP, act, rew,
                                     c.fx_reward_exp, done, s2, n, &lc),
                     TQ_OK);
    float loss = -1, norm = -1;
    assert_int_equal(tq_dqn_learn(&loss, &norm, &a), TQ_OK);
    assert_memory_equal(p, a.fx.online, TQ_NET_N_PARAMS * 2);
    assert_memory_equal(&ps, &a.fx.online_scales, sizeof ps);
    assert_memory_equal(m, a.fx.opt.m, TQ_NET_N_PARAMS * 4);
    assert_memory_equal(r, a.fx.opt.r, TQ_NET_N_PARAMS * 4);
    assert_memory_equal(&rng, &a.rng, sizeof rng);
    assert_true(loss > 0.0f && norm > 0.0f);
    assert_int_equal(a.grad_steps, 1);
    assert_int_equal(a.adam_step, 1);
    free(s), free(s2), free(p), free(g), free(m), free(r), free(ws);
    free(mem);
}

static void test_double_dqn(void **state)
{
    (void)state;
    tq_dqn_config c = fx_config();
    c.learning_starts = 1000000;
    tq_dqn a, b;
    void *ma = tqt_dqn_new(&a, &c, 5);
    c.double_dqn = 1;
    void *mb = tqt_dqn_new(&b, &c, 5);
    tqt_side_env e1, e2;
    tq_env env1, env2;
    tqt_side_env_make(&env1, &e1, 12);
    tqt_side_env_make(&env2, &e2, 12);
    fill(&a, &env1, 20);
    fill(&b, &env2, 20);
    /* online == target (fresh agents): both targets are the same max */
    assert_int_equal(tq_dqn_learn(NULL, NULL, &a), TQ_OK);
    assert_int_equal(tq_dqn_learn(NULL, NULL, &b), TQ_OK);
    assert_memory_equal(a.fx.online, b.fx.online, TQ_NET_N_PARAMS * 2);
    /* now online != target: the double-DQN step differs (the greedy choice of the online
     * network is not always the target's) after a few steps */
    int differ = 0;
    for (int k = 0; k < 4 && !differ; k++) {
        assert_int_equal(tq_dqn_learn(NULL, NULL, &a), TQ_OK);
        assert_int_equal(tq_dqn_learn(NULL, NULL, &b), TQ_OK);
        differ = memcmp(a.fx.online, b.fx.online, TQ_NET_N_PARAMS * 2) != 0;
    }
    assert_true(differ);
    free(ma);
    free(mb);
}

static void test_greedy_is_infer_fx(void **state)
{
    (void)state;
    tq_dqn_config c = fx_config();
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 9);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 12);
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 1, 1), TQ_OK);
    int16_t *x = malloc(TQ_NET_IN_SIZE * 2);
    void *iws = malloc(tq_net_infer_ws_size_fx());
    for (int k = 0; k < 4; k++)
        tq_net_fx_obs_from_u8(x + (size_t)k * TQ_PP_FRAME, a.stack->frames[k], TQ_PP_FRAME);
    int16_t q[5];
    int e_q;
    assert_int_equal(tq_net_infer_fx(q, &e_q, iws, a.fx.online, &a.fx.online_scales, x,
                                     TQ_NET_FX_OBS_EXP),
                     TQ_OK);
    int best = 0;
    for (int k = 1; k < 5; k++)
        if (q[k] > q[best])
            best = k;
    int act = -1;
    float qf[5];
    assert_int_equal(tq_dqn_greedy_stack(&act, qf, &a), TQ_OK);
    assert_int_equal(act, best);
    for (int k = 0; k < 5; k++) {
        float want = (float)q[k];
        for (int i = 0; i < -e_q; i++)
            want *= 0.5f;
        assert_true(qf[k] == want);
    }
    /* the float-input calls serve f32 agents only */
    float *xf = calloc(TQ_NET_IN_SIZE, sizeof *xf);
    assert_int_equal(tq_dqn_greedy(&act, NULL, &a, xf), TQ_ERR_STATE);
    free(xf), free(x), free(iws);
    free(mem);
}

static void test_checkpoint_round_trip_and_refusals(void **state)
{
    (void)state;
    tq_dqn_config c = fx_config();
    tq_dqn a, b;
    void *ma = tqt_dqn_new(&a, &c, 21);
    tqt_side_env e1, e2;
    tq_env env1, env2;
    tqt_side_env_make(&env1, &e1, 6);
    tqt_side_env_make(&env2, &e2, 6);
    tqt_dqn_episodes(&a, &env1, 100, 3);
    assert_true(a.grad_steps > 0);
    size_t cap = tq_checkpoint_size_numeric(TQ_NUMERIC_FX, 3, a.replay.total);
    uint8_t *buf = malloc(cap);
    size_t len = 0;
    assert_int_equal(tq_checkpoint_save(buf, &len, &a, (const uint8_t *)"abc", 3, 0,
                                        a.replay.total, NULL, cap),
                     TQ_OK);
    assert_int_equal(len, cap);
    tq_checkpoint_info info;
    const char *what = NULL;
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, len, NULL), TQ_OK);
    assert_int_equal(info.numeric, TQ_NUMERIC_FX);
    assert_int_equal(info.cfg.fx_reward_exp, -6);
    void *mb = tqt_dqn_new(&b, &c, 999); /* other init: everything comes from the checkpoint */
    assert_int_equal(tq_checkpoint_load(&b, &what, buf, len, NULL), TQ_OK);
    e2 = e1;
    env2.self = &e2;
    tqt_dqn_episodes(&a, &env1, 200, 2);
    tqt_dqn_episodes(&b, &env2, 200, 2);
    assert_true(a.grad_steps == b.grad_steps);
    assert_memory_equal(a.fx.online, b.fx.online, TQ_NET_N_PARAMS * 2);
    assert_memory_equal(a.fx.target, b.fx.target, TQ_NET_N_PARAMS * 2);
    assert_memory_equal(a.fx.opt.r, b.fx.opt.r, TQ_NET_N_PARAMS * 4);
    assert_memory_equal(&a.rng, &b.rng, sizeof a.rng);

    /* an f32 agent refuses it by name, and an fx agent refuses an f32 checkpoint */
    tq_dqn_config cf = c;
    cf.numeric = TQ_NUMERIC_F32;
    tq_dqn f;
    void *mf = tqt_dqn_new(&f, &cf, 1);
    assert_int_equal(tq_checkpoint_load(&f, &what, buf, len, NULL), TQ_ERR_ARG);
    assert_string_equal(what, "the checkpoint holds a fixed-point (numeric fx) agent, this "
                              "agent is f32");
    size_t fcap = tq_checkpoint_size(0, 0);
    uint8_t *fbuf = malloc(fcap);
    size_t flen;
    assert_int_equal(tq_checkpoint_save(fbuf, &flen, &f, NULL, 0, 0, 0, NULL, fcap), TQ_OK);
    assert_int_equal(tq_checkpoint_load(&b, &what, fbuf, flen, NULL), TQ_ERR_ARG);
    assert_string_equal(what, "the checkpoint holds a float32 (numeric f32) agent, this agent "
                              "is fx");

    /* out-of-range exponent / value, CRC made right again: refused, agent untouched */
    /* layout: header 24, config 76, state 72, fx_reward_exp 4, then the 4 x 8 exponents */
    const size_t at_exp = 24 + 76 + 72 + 4;
    const size_t at_vals = at_exp + 4 * 4 * TQ_NET_N_TENSORS + 4 + 8 + 8 + 8;
    int16_t before = b.fx.online[0];
    struct {
        size_t at;
        uint8_t v[4];
        size_t nv;
        const char *want;
    } cases[] = {
        {at_exp + 4 * 2, {0xe8, 0x03, 0, 0}, 4,
         "fx checkpoint: online parameter exponent out of range (-126..127)"},
        {at_exp + 4 * (8 + 1), {0x00, 0xff, 0xff, 0xff}, 4,
         "fx checkpoint: target parameter exponent out of range (-126..127)"},
        {at_exp + 4 * (24 + 7), {0x80, 0, 0, 0}, 4,
         "fx checkpoint: Adam r exponent out of range (-126..127)"},
        {at_vals + 2 * 5, {0x00, 0x80}, 2, "fx checkpoint: parameter -32768 (outside fx16)"},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        uint8_t *bad = malloc(len);
        memcpy(bad, buf, len);
        memcpy(bad + cases[k].at, cases[k].v, cases[k].nv);
        uint32_t crc = tq_crc32(0, bad, len - 4);
        for (int i = 0; i < 4; i++)
            bad[len - 4 + (size_t)i] = (uint8_t)(crc >> (8 * i));
        what = NULL;
        assert_int_equal(tq_checkpoint_peek(&info, &what, bad, len, NULL), TQ_ERR_FORMAT);
        assert_string_equal(what, cases[k].want);
        assert_int_equal(tq_checkpoint_load(&b, &what, bad, len, NULL), TQ_ERR_FORMAT);
        assert_int_equal(b.fx.online[0], before);
        free(bad);
    }
    free(buf), free(fbuf);
    free(ma), free(mb), free(mf);
}

static void test_fx_config_ranges(void **state)
{
    (void)state;
    const char *field = NULL;
    tq_dqn_config c = fx_config();
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_OK);
    c.adam.lr = 1.5f;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "lr");
    c = fx_config();
    c.adam.eps = 0.01f; /* above 2^-10 */
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "adam_eps");
    c = fx_config();
    c.grad_clip = 70000.0f;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "grad_clip");
    c = fx_config();
    c.fx_reward_exp = 1;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "fx_reward_exp");
    c = fx_config();
    c.numeric = (tq_numeric)2;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "numeric");
    /* the same values are fine in f32, whose constants are floats */
    c = fx_config();
    c.numeric = TQ_NUMERIC_F32;
    c.adam.lr = 1.5f;
    c.grad_clip = 70000.0f;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_learn_step_is_net_learn_fx),
        cmocka_unit_test(test_double_dqn),
        cmocka_unit_test(test_greedy_is_infer_fx),
        cmocka_unit_test(test_checkpoint_round_trip_and_refusals),
        cmocka_unit_test(test_fx_config_ranges),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
