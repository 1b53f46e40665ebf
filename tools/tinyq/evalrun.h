/* tinyq program — greedy evaluation of models: loading one into a minimal agent and running
 * one episode, shared by `tinyq eval` (one model, its outputs) and `tinyq select` (many models
 * on the same tracks). */
#ifndef TINYQ_EVALRUN_H
#define TINYQ_EVALRUN_H

#include <stdio.h>

#include "tinyq/dqn.h"
#include "tinyq/sim/racing.h"
#include "tinyq/sim/video.h"

/* A minimal agent for greedy play (batch 1, the smallest replay): only its batch-1 forward is
 * used. Returns 0, or 1 after a message "tinyq CMD: ..." on stderr. Free with
 * tq_eval_agent_free. */
typedef struct tq_eval_agent {
    tq_dqn dqn;
    void *mem;
    int numeric; /* the loaded model's: 0 float32, 1 fx (fx models run tq_net_infer_fx) */
    int repeat;  /* its action repeat (metadata; 1 without) */
} tq_eval_agent;
int tq_eval_agent_new(tq_eval_agent *a, const char *cmd);
/* Loads a model file's weights, numeric format and action repeat into the agent (re-made for
 * the model's numeric format when it differs). 0, or 1 after a message. */
int tq_eval_agent_load(tq_eval_agent *a, const char *cmd, const char *model);
void tq_eval_agent_free(tq_eval_agent *a);

/* The environment the episodes run in: CarRacing with max_steps frames before truncation,
 * observations by the software renderer or (osmesa) OSMesa. NULL after a message. */
tq_racing *tq_eval_env_new(const char *cmd, long max_steps, int osmesa);

/* What an episode may write beside its score (all optional: NULL / 0). */
typedef struct tq_eval_out {
    FILE *actions;            /* every frame's action, one a line */
    FILE *stacks;             /* every stack acted on, float32 (4, 84, 84) */
    const char *stacks_path;  /* for the message when writing it fails */
    float *xs;                /* (TQ_NET_IN_SIZE) buffer for stacks */
    tq_video *video;          /* the 600x400 view of every frame */
    uint8_t *view;            /* (TQ_VIEW_W * TQ_VIEW_H * 3) buffer for video */
} tq_eval_out;

/* Episode i on the track of seed: the agent's greedy policy with its action repeat until the
 * episode ends or env's frame limit truncates it; score (sum of rewards), tiles visited and
 * frames stepped. 0, or 1 after "tinyq CMD: episode I (seed S): WHAT: ..." on stderr. */
int tq_eval_episode(tq_eval_agent *a, tq_racing *env, const char *cmd, long i,
                    unsigned long long seed, const tq_eval_out *out, double *score,
                    size_t *tiles, long *steps);

#endif /* TINYQ_EVALRUN_H */
