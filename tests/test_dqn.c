/* tinyq tests — the DQN agent on tiny synthetic environments driven through env.h:
 *  - a two-sided bandit whose optimal policy is known (left half lit: action 1, right half
 *    lit: action 2) is learned in a few hundred gradient steps;
 *  - action repeat stores the last frame of each block, the early end fires after K steps
 *    without reward, termination ends the episode, same seed -> same weights,
 *  - a non-finite reward stops learning with TQ_ERR_RANGE and the weights untouched, a weight
 *    made non-finite by the Adam step is caught at that step,
 *  - n-step targets (n_step 3, plain and double DQN) equal the replay's windows and the
 *    networks' values there,
 *  - the default config is the paper's, invalid configs are named. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/dqn.h"
#include "util/side_env.h"
#include "util/tasks.h"

static tq_dqn_config small_config(void)
{
    tq_dqn_config c = tq_dqn_default_config();
    c.adam.lr = 5e-4f;
    c.gamma = 0.5f;
    c.eps_start = 1.0f;
    c.eps_end = 0.05f;
    c.eps_decay_steps = 300;
    c.batch = 16;
    c.replay_capacity = 600;
    c.target_sync = 50;
    c.learning_starts = 64;
    return c;
}

/* runs agent steps until `steps` have been taken; returns the mean reward of the last 100 */
static double run_steps(tq_dqn *a, const tq_env *env, long steps, uint64_t seed)
{
    double recent = 0.0;
    long ep = 0;
    for (long s = 0; s < steps;) {
        assert_int_equal(tq_dqn_episode_begin(a, env, seed + (uint64_t)ep++, 1), TQ_OK);
        tq_dqn_step_info info;
        do {
            assert_int_equal(tq_dqn_episode_step(&info, a, env), TQ_OK);
            if (s >= steps - 100)
                recent += info.reward;
            s++;
        } while (!info.done && s < steps);
    }
    return recent / 100.0;
}

static void test_learns_bandit(void **state)
{
    (void)state;
    tq_dqn_config c = small_config();
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 7);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 20);
    run_steps(&a, &env, 700, 1000);
    assert_true(a.grad_steps == 700 - 63);
    /* greedy policy on fresh observations: the right side every time */
    int correct = 0;
    tq_rng_seed(&e.rng, 4242, 3);
    for (int i = 0; i < 200; i++) {
        tqt_side_draw(&e);
        tq_preprocess_frame(a.frame, e.obs, 96, 96, 3);
        tq_stack_reset(a.stack, a.frame);
        tq_stack_to_f32(a.x, a.stack);
        int act;
        float q[5];
        assert_int_equal(tq_dqn_greedy(&act, q, &a, a.x), TQ_OK);
        correct += act == (e.side == 0 ? 1 : 2);
    }
    assert_true(correct >= 196);
    free(mem);
}

static void test_repeat_early_end_termination(void **state)
{
    (void)state;
    tq_dqn_config c = small_config();
    c.action_repeat = 3;
    c.no_reward_steps = 4;
    c.learning_starts = 1000000; /* no learning here */
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 1);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 1000);
    e.zero_reward = 1;
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 5, 1), TQ_OK);
    tq_dqn_step_info info;
    for (int k = 1; k <= 4; k++) {
        assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_OK);
        assert_int_equal(info.frames, 3);
        assert_int_equal(info.early_end, k == 4);
        assert_int_equal(info.done, k == 4);
        /* the stored frame is the block's last: frame counter 3k */
        const uint8_t *f[4];
        assert_int_equal(tq_replay_stack(f, &a.replay, a.replay.total - 1), TQ_OK);
        assert_int_equal(f[3][(10 - 0) * 84 + 50 - 6], 3 * k);
    }
    assert_int_equal(a.env_steps, 12);
    assert_int_equal(a.agent_steps, 4);
    /* early end is a truncation: the last transition bootstraps (done 0) */
    assert_int_equal(a.replay.done[(a.replay.total - 2) % c.replay_capacity], 0);
    assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_ERR_STATE); /* ended */
    /* termination in the middle of a repeat block: fewer frames, done stored */
    e.zero_reward = 0;
    e.terminate_at = 5;
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 6, 1), TQ_OK);
    assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_OK);
    assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_OK);
    assert_int_equal(info.frames, 2);
    assert_int_equal(info.terminated, 1);
    assert_int_equal(info.done, 1);
    assert_int_equal(a.replay.done[(a.replay.total - 2) % c.replay_capacity], 1);
    /* early_end_terminal: the same early end stored as a termination (done 1), the steps
     * before it still not */
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 1), TQ_OK);
    e.zero_reward = 1;
    e.terminate_at = 0;
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 7, 1), TQ_OK);
    for (int k = 1; k <= 4; k++) {
        assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_OK);
        assert_int_equal(info.early_end, k == 4);
        assert_int_equal(info.terminated, 0);
        assert_int_equal(a.replay.done[(a.replay.total - 2) % c.replay_capacity], k == 4);
    }
    assert_int_equal(info.done, 1);
    free(mem);
}

static void test_deterministic(void **state)
{
    (void)state;
    tq_dqn_config c = small_config();
    c.double_dqn = 1;
    c.loss = TQ_LOSS_HUBER;
    c.grad_clip = 1.0f;
    c.train_freq = 2;
    tq_dqn a, b;
    void *ma = tqt_dqn_new(&a, &c, 99), *mb = tqt_dqn_new(&b, &c, 99);
    tqt_side_env ea, eb;
    tq_env enva, envb;
    tqt_side_env_make(&enva, &ea, 15);
    tqt_side_env_make(&envb, &eb, 15);
    run_steps(&a, &enva, 120, 3);
    run_steps(&b, &envb, 120, 3);
    assert_int_equal(a.grad_steps, (120 - 64) / 2 + 1);
    assert_memory_equal(a.online, b.online, (size_t)TQ_NET_N_PARAMS * 4);
    assert_memory_equal(a.adam_v, b.adam_v, (size_t)TQ_NET_N_PARAMS * 4);
    /* another seed gives other weights */
    tq_dqn d;
    void *md = tqt_dqn_new(&d, &c, 100);
    assert_true(memcmp(d.online, a.online, 4096) != 0);
    free(ma);
    free(mb);
    free(md);
}

static void test_nonfinite_stops(void **state)
{
    (void)state;
    tq_dqn_config c = small_config();
    c.learning_starts = 0;
    c.batch = 4;
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 3);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 100);
    e.bad_reward = NAN;
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 1, 1), TQ_OK);
    tq_dqn_step_info info;
    float *before = malloc((size_t)TQ_NET_N_PARAMS * 4);
    memcpy(before, a.online, (size_t)TQ_NET_N_PARAMS * 4);
    tq_status st = TQ_OK;
    for (int k = 0; k < 4 && st == TQ_OK; k++)
        st = tq_dqn_episode_step(&info, &a, &env);
    assert_int_equal(st, TQ_ERR_RANGE);
    assert_int_equal(a.agent_steps, 4);
    assert_memory_equal(before, a.online, (size_t)TQ_NET_N_PARAMS * 4);
    assert_int_equal(a.grad_steps, 0);
    assert_true(tq_dqn_weights_finite(&a));
    a.online[123] = INFINITY;
    assert_false(tq_dqn_weights_finite(&a));
    free(before);
    free(mem);
}

/* a weight that turns non-finite inside the Adam step (here a corrupt first moment: loss and
 * gradient stay finite) is caught at that gradient step, not at the episode's end: serial,
 * and on 3 tasks with the weight in the first task's share or in the last's */
static void test_nonfinite_weight_at_step(void **state)
{
    (void)state;
    const size_t where[3] = {TQ_NET_N_PARAMS - 1, 0, TQ_NET_N_PARAMS - 1};
    for (int k = 0; k < 3; k++) {
        tq_dqn_config c = small_config();
        c.learning_starts = 0;
        c.batch = 4;
        c.train_freq = 1;
        tq_dqn a;
        void *mem = tqt_dqn_new(&a, &c, 3);
        int calls = 0;
        tq_exec ex;
        assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 3, tqt_reverse_for, &calls), TQ_OK);
        if (k > 0)
            tq_dqn_set_exec(&a, &ex);
        tqt_side_env e;
        tq_env env;
        tqt_side_env_make(&env, &e, 100);
        assert_int_equal(tq_dqn_episode_begin(&a, &env, 1, 1), TQ_OK);
        tq_dqn_step_info info;
        long learned = 0;
        for (int s = 0; s < 6; s++) {
            assert_int_equal(tq_dqn_episode_step(&info, &a, &env), TQ_OK);
            learned += info.learned;
        }
        assert_true(learned > 0);
        assert_true(k == 0 ? calls == 0 : calls > 0);
        uint64_t grads = a.grad_steps;
        /* fc2's last bias and conv1's first weight: updated at every step */
        a.adam_m[where[k]] = NAN;
        tq_status st = tq_dqn_episode_step(&info, &a, &env);
        assert_int_equal(st, TQ_ERR_RANGE);
        assert_int_equal(a.grad_steps, grads + 1);
        assert_true(isfinite(info.loss) && isfinite(info.grad_norm));
        assert_false(tq_dqn_weights_finite(&a));
        free(mem);
    }
}

static void test_config(void **state)
{
    (void)state;
    tq_dqn_config c = tq_dqn_default_config();
    assert_true(c.adam.lr == 1e-4f && c.gamma == 0.99f && c.eps_start == 1.0f &&
                c.eps_end == 0.1f);
    assert_int_equal(c.eps_decay_steps, 100000);
    assert_int_equal(c.batch, 32);
    assert_int_equal(c.replay_capacity, 100000);
    assert_int_equal(c.target_sync, 1000);
    assert_int_equal(c.train_freq, 1);
    assert_int_equal(c.loss, TQ_LOSS_MSE);
    assert_int_equal(c.action_repeat, 1);
    assert_int_equal(c.no_reward_steps, 0);
    assert_int_equal(c.double_dqn, 0);
    const char *field = NULL;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_OK);
    assert_null(field);
    assert_true(tq_dqn_mem_size(&c) > tq_replay_mem_size(100000) + 5u * 4 * TQ_NET_N_PARAMS);
    tq_dqn_config b = c;
    b.batch = TQ_MAX_BATCH + 1;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "batch_size");
    assert_int_equal(tq_dqn_mem_size(&b), 0);
    b = c;
    b.gamma = 1.5f;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "gamma");
    b = c;
    b.adam.lr = NAN;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "lr");
    b = c;
    b.action_repeat = 0;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "action_repeat");
    assert_int_equal(c.early_end_terminal, 0);
    b = c;
    b.early_end_terminal = 2;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "early_end_terminal");
    b.early_end_terminal = 1;
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_OK);
    b.numeric = TQ_NUMERIC_FX; /* its checkpoint format has no place for the flag */
    assert_int_equal(tq_dqn_config_check(&b, &field), TQ_ERR_ARG);
    assert_string_equal(field, "early_end_terminal");
    /* epsilon schedule */
    tq_dqn a;
    memset(&a, 0, sizeof a);
    a.cfg = c;
    assert_true(tq_dqn_epsilon(&a) == 1.0f);
    a.agent_steps = 50000;
    assert_float_equal(tq_dqn_epsilon(&a), 0.55, 1e-6);
    a.agent_steps = 100000;
    assert_true(tq_dqn_epsilon(&a) == 0.1f);
    /* too little memory */
    tq_dqn_config s = small_config();
    static uint8_t tiny[64];
    assert_int_equal(tq_dqn_init(&a, tiny, sizeof tiny, &s, 1), TQ_ERR_SIZE);
    /* an env with the wrong action count */
    size_t bytes = tq_dqn_mem_size(&s);
    void *mem = malloc(bytes);
    assert_int_equal(tq_dqn_init(&a, mem, bytes, &s, 1), TQ_OK);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 10);
    env.n_actions = 4;
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 1, 1), TQ_ERR_ARG);
    /* the learning rate of a schedule: set, or refused with the agent unchanged */
    assert_int_equal(tq_dqn_set_lr(&a, 2.5e-5f), TQ_OK);
    assert_true(a.cfg.adam.lr == 2.5e-5f);
    assert_int_equal(tq_dqn_set_lr(&a, 0.0f), TQ_ERR_ARG);
    assert_int_equal(tq_dqn_set_lr(&a, NAN), TQ_ERR_ARG);
    assert_int_equal(tq_dqn_set_lr(&a, -1e-4f), TQ_ERR_ARG);
    assert_true(a.cfg.adam.lr == 2.5e-5f);
    assert_int_equal(tq_dqn_set_lr(NULL, 1e-4f), TQ_ERR_ARG);
    /* terminal early ends: 0 or 1, else refused with the agent unchanged */
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 1), TQ_OK);
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 2), TQ_ERR_ARG);
    assert_int_equal(a.cfg.early_end_terminal, 1);
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 0), TQ_OK);
    assert_int_equal(a.cfg.early_end_terminal, 0);
    /* the late epsilon phase: the end value moves, the decay's line aims at it; a value
     * outside [0, 1] is refused with the agent unchanged */
    a.agent_steps = s.eps_decay_steps / 2;
    float mid = tq_dqn_epsilon(&a);
    assert_int_equal(tq_dqn_set_eps_end(&a, 0.0f), TQ_OK);
    assert_true(a.cfg.eps_end == 0.0f);
    assert_float_equal(tq_dqn_epsilon(&a), (double)s.eps_start * 0.5, 1e-6);
    assert_true(tq_dqn_epsilon(&a) != mid);
    a.agent_steps = s.eps_decay_steps;
    assert_true(tq_dqn_epsilon(&a) == 0.0f);
    assert_int_equal(tq_dqn_set_eps_end(&a, 0.01f), TQ_OK);
    assert_true(tq_dqn_epsilon(&a) == 0.01f);
    assert_int_equal(tq_dqn_set_eps_end(&a, 1.5f), TQ_ERR_ARG);
    assert_int_equal(tq_dqn_set_eps_end(&a, -0.01f), TQ_ERR_ARG);
    assert_int_equal(tq_dqn_set_eps_end(&a, NAN), TQ_ERR_ARG);
    assert_true(a.cfg.eps_end == 0.01f);
    assert_int_equal(tq_dqn_set_eps_end(NULL, 0.1f), TQ_ERR_ARG);
    free(mem);
}

/* n-step targets of a learn step against the replay and networks: the step's minibatch
 * redrawn from a copy of the agent's RNG, each row's window walked in the replay (m steps,
 * stopping at its episode's last frame), reward sum_j gamma^j r, and the target
 * reward + gamma^m (target network's max at the stack m frames on, or with double DQN its value
 * of the online network's choice there) unless done; n_step 1 is not the n_step 3 agent */
static void check_nstep_learn(int double_dqn, int terminate_at)
{
    tq_dqn_config c = small_config();
    c.n_step = 3;
    c.double_dqn = double_dqn;
    c.batch = 8;
    c.target_sync = 1000; /* the target stays the initial network: its choices differ */
    tq_dqn a;
    void *mem = tqt_dqn_new(&a, &c, 21);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 5); /* 5-step episodes: windows cut short often */
    e.terminate_at = terminate_at;  /* 0: truncated, bootstrapping from the last frame */
    run_steps(&a, &env, 100, 1);
    const tq_replay *rb = &a.replay;
    static float online0[TQ_NET_N_PARAMS];
    memcpy(online0, a.online, sizeof online0);
    tq_rng r = a.rng;
    uint64_t idx[8];
    assert_int_equal(tq_replay_sample_idx(idx, &a.replay, &r, c.batch), TQ_OK);
    float loss = 0.0f, norm = 0.0f;
    assert_int_equal(tq_dqn_learn(&loss, &norm, &a), TQ_OK);
    float *ws = malloc(tq_net_infer_ws_size_f32() * 4), *x = malloc(TQ_NET_IN_SIZE * 4);
    int shorter = 0, dones = 0, boots = 0, differ = 0;
    for (int b = 0; b < c.batch; b++) {
        int m = 0;
        double ret = 0.0, g = 1.0;
        do {
            size_t k = (size_t)((idx[b] + (uint64_t)m) % c.replay_capacity);
            ret += g * (double)rb->reward[k];
            g *= c.gamma;
            m++;
        } while (m < c.n_step &&
                 rb->action[(idx[b] + (uint64_t)m) % c.replay_capacity] != TQ_REPLAY_NO_ACTION);
        int done = rb->done[(idx[b] + (uint64_t)m - 1) % c.replay_capacity];
        assert_int_equal(a.steps_b[b], m);
        assert_int_equal(a.done_b[b], done);
        assert_float_equal(a.reward_b[b], ret, 1e-5);
        const uint8_t *f[4];
        assert_int_equal(tq_replay_stack(f, rb, idx[b] + (uint64_t)m), TQ_OK);
        tq_frames_to_f32(x, f);
        float qt[5], qo[5];
        assert_int_equal(tq_net_infer_f32(qt, ws, a.target, x), TQ_OK);
        assert_int_equal(tq_net_infer_f32(qo, ws, online0, x), TQ_OK);
        int best = 0, best_t = 0;
        for (int k = 1; k < 5; k++) {
            if (double_dqn ? qo[k] > qo[best] : qt[k] > qt[best])
                best = k;
            if (qt[k] > qt[best_t])
                best_t = k;
        }
        differ += !done && best != best_t;
        double want = ret + (done ? 0.0 : g * (double)qt[best]);
        assert_float_equal(a.target_b[b], want, 1e-4 * (1.0 + fabs(want)));
        shorter += m < c.n_step;
        dones += done;
        boots += !done && m > 1;
    }
    assert_true(shorter > 0 && shorter < c.batch);
    assert_true(terminate_at ? dones > 0 : dones == 0 && boots > 0);
    assert_true(double_dqn ? differ > 0 : differ == 0);
    free(ws);
    free(x);
    free(mem);
}

static void test_nstep_targets(void **state)
{
    (void)state;
    check_nstep_learn(0, 0);
    check_nstep_learn(1, 0);
    check_nstep_learn(0, 4);
    tq_dqn_config c = small_config();
    const char *field = NULL;
    assert_int_equal(c.n_step, 1);
    c.n_step = 0;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "n_step");
    c.n_step = TQ_REPLAY_MAX_NSTEP + 1;
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "n_step");
    c.n_step = 2;
    c.numeric = TQ_NUMERIC_FX; /* the fx learner has one-step targets only */
    assert_int_equal(tq_dqn_config_check(&c, &field), TQ_ERR_ARG);
    assert_string_equal(field, "n_step");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config),
        cmocka_unit_test(test_repeat_early_end_termination),
        cmocka_unit_test(test_nonfinite_stops),
        cmocka_unit_test(test_nonfinite_weight_at_step),
        cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_nstep_targets),
        cmocka_unit_test(test_learns_bandit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
