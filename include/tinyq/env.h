/* tinyq — the environment interface the agent sees: a self pointer plus function pointers,
 * so the portable core (src/rl) can drive any environment without depending on it. The
 * host's CarRacing (sim/racing.h, tq_racing_env) is one implementation; a recorded or
 * synthetic environment can be another. Pure interface: no code, no allocation. */
#ifndef TINYQ_ENV_H
#define TINYQ_ENV_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Outcome of one agent step (Gymnasium's reward, terminated, truncated). */
typedef struct tq_env_step {
    double reward;   /* reward of this step */
    int terminated;  /* 1: the episode ended inside the MDP (lap done, off the playfield) */
    int truncated;   /* 1: the episode was cut by the step limit */
} tq_env_step;

typedef struct tq_env {
    void *self;        /* the implementation's object, passed back to every call */
    size_t obs_h, obs_w, obs_c; /* observation shape (H, W, C), uint8, row 0 at the top */
    int n_actions;     /* number of discrete actions, 0 if the env takes continuous ones */
    size_t action_dim; /* number of doubles of a continuous action, 0 if discrete */

    /* Starts an episode. use_seed = 1: reseed with `seed` (same seed -> same episode);
     * 0: continue the current random stream. obs (obs_h*obs_w*obs_c bytes) gets the first
     * observation; may be NULL. */
    tq_status (*reset)(void *self, uint64_t seed, int use_seed, uint8_t *obs);
    /* One step with a discrete action in 0..n_actions-1 (TQ_ERR_ARG otherwise) or, for a
     * continuous env, action_dim finite doubles (TQ_ERR_RANGE if non-finite). The call not
     * matching the env's action kind returns TQ_ERR_UNSUPPORTED. obs may be NULL. */
    tq_status (*step_discrete)(void *self, int action, uint8_t *obs, tq_env_step *out);
    tq_status (*step_continuous)(void *self, const double *action, uint8_t *obs,
                                 tq_env_step *out);
    /* The current observation (valid until the next reset/step), or NULL if the env was
     * built without observations (e.g. physics-only). */
    const uint8_t *(*observation)(const void *self);
} tq_env;

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_ENV_H */
