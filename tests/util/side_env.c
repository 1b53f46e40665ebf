/* tinyq tests — the synthetic two-sided environment (side_env.h). */
#include "side_env.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>


void tqt_side_draw(tqt_side_env *e)
{
    e->side = (int)tq_rng_below(&e->rng, 2);
    memset(e->obs, 30, sizeof e->obs);
    for (int y = 0; y < 84; y++)
        for (int x = 6; x < 90; x++)
            if ((x < 48) == (e->side == 0))
                memset(e->obs + (y * 96 + x) * 3, 220, 3);
    /* frame counter in a corner pixel, to see which frame of a repeat block was kept */
    memset(e->obs + (10 * 96 + 50) * 3, (int)(e->frames & 0xff), 3);
}

static tq_status env_reset(void *self, uint64_t seed, int use_seed, uint8_t *obs)
{
    tqt_side_env *e = self;
    if (use_seed)
        tq_rng_seed(&e->rng, seed, 9);
    e->t = 0;
    tqt_side_draw(e);
    if (obs)
        memcpy(obs, e->obs, sizeof e->obs);
    return TQ_OK;
}

static tq_status env_step(void *self, int action, uint8_t *obs, tq_env_step *out)
{
    tqt_side_env *e = self;
    if (action < 0 || action > 4)
        return TQ_ERR_ARG;
    int best = e->side == 0 ? 1 : 2;
    out->reward = e->zero_reward ? 0.0 : action == best ? 1.0 : 0.0;
    if (e->bad_reward != 0.0)
        out->reward = e->bad_reward;
    e->t++;
    e->frames++;
    out->terminated = e->terminate_at > 0 && e->t == e->terminate_at;
    out->truncated = !out->terminated && e->t >= e->len;
    tqt_side_draw(e);
    if (obs)
        memcpy(obs, e->obs, sizeof e->obs);
    return TQ_OK;
}

static const uint8_t *env_obs(const void *self) { return ((const tqt_side_env *)self)->obs; }

void tqt_side_env_make(tq_env *env, tqt_side_env *e, int len)
{
    memset(e, 0, sizeof *e);
    e->len = len;
    memset(env, 0, sizeof *env);
    env->self = e;
    env->obs_h = 96;
    env->obs_w = 96;
    env->obs_c = 3;
    env->n_actions = 5;
    env->reset = env_reset;
    env->step_discrete = env_step;
    env->observation = env_obs;
}


void *tqt_dqn_new(tq_dqn *a, const tq_dqn_config *c, uint64_t seed)
{
    size_t bytes = tq_dqn_mem_size(c);
    void *mem = bytes ? malloc(bytes) : NULL;
    if (mem && tq_dqn_init(a, mem, bytes, c, seed) != TQ_OK) {
        free(mem);
        mem = NULL;
    }
    if (mem == NULL)
        fail_msg("no agent (%zu bytes of memory, or tq_dqn_init refused the config)", bytes);
    return mem;
}

void tqt_dqn_episodes(tq_dqn *a, const tq_env *env, uint64_t seed0, int n)
{
    for (int e = 0; e < n; e++) {
        assert_int_equal(tq_dqn_episode_begin(a, env, seed0 + (uint64_t)e, 1), TQ_OK);
        tq_dqn_step_info info;
        do
            assert_int_equal(tq_dqn_episode_step(&info, a, env), TQ_OK);
        while (!info.done);
    }
}
