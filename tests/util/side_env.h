/* tinyq tests — a tiny synthetic environment with a known optimal policy, driven through
 * env.h: a 96x96 RGB frame whose left or right playfield half is lit (drawn at random from the
 * env's own PCG32 at every step); action 1 earns 1 when the left half is lit, action 2 when the
 * right half is, anything else 0. Episodes are truncated after len steps (or terminated at
 * terminate_at). A corner pixel (row 10, column 50) holds the frame counter. */
#ifndef TINYQ_TESTS_SIDE_ENV_H
#define TINYQ_TESTS_SIDE_ENV_H

#include <stdint.h>

#include "tinyq/dqn.h"
#include "tinyq/env.h"
#include "tinyq/rng.h"

typedef struct tqt_side_env_s {
    tq_rng rng;
    uint8_t obs[96 * 96 * 3];
    int side;        /* 0: left lit (best action 1), 1: right lit (best action 2) */
    int t, len;      /* step in episode, episode length (truncated after len steps) */
    long frames;     /* frames stepped in all */
    int terminate_at;/* > 0: terminated on this step */
    double bad_reward; /* reward given instead of 1 when nonzero (NaN test) */
    int zero_reward; /* 1: every reward 0 (early-end test) */
} tqt_side_env;

/* Sets env up over e (zeroed) with episodes of len steps. */
void tqt_side_env_make(tq_env *env, tqt_side_env *e, int len);
/* Draws a new side and its frame into e->obs. */
void tqt_side_draw(tqt_side_env *e);

/* An agent in a new malloc()ed block (returned; free it); fails the running CMocka test if
 * allocation or tq_dqn_init fails. */
void *tqt_dqn_new(tq_dqn *a, const tq_dqn_config *c, uint64_t seed);
/* n whole episodes of agent steps (with learning, as the config says) on env, episode e on
 * seed seed0 + e; fails the running test at a step that does not return TQ_OK. */
void tqt_dqn_episodes(tq_dqn *a, const tq_env *env, uint64_t seed0, int n);

#endif /* TINYQ_TESTS_SIDE_ENV_H */
