/* tinyq program — greedy evaluation of models (evalrun.h). */
#include "evalrun.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "model_file.h"
#include "obsfile.h"
#include "tinyq/preprocess.h"
#include "tinyq/sim/render.h"

static int agent_init(tq_eval_agent *a, const char *cmd, int numeric)
{
    tq_dqn_config dc = tq_dqn_default_config();
    dc.replay_capacity = TQ_REPLAY_MIN_CAPACITY;
    dc.batch = 1;
    dc.numeric = numeric ? TQ_NUMERIC_FX : TQ_NUMERIC_F32;
    size_t bytes = tq_dqn_mem_size(&dc);
    a->mem = malloc(bytes);
    if (!a->mem || tq_dqn_init(&a->dqn, a->mem, bytes, &dc, 0) != TQ_OK) {
        free(a->mem);
        a->mem = NULL;
        return tq_cli_fail(cmd, "agent", TQ_ERR_NOMEM);
    }
    a->numeric = numeric;
    return 0;
}

int tq_eval_agent_new(tq_eval_agent *a, const char *cmd)
{
    memset(a, 0, sizeof *a);
    a->repeat = 1;
    return agent_init(a, cmd, 0);
}

int tq_eval_agent_load(tq_eval_agent *a, const char *cmd, const char *model)
{
    char err[4400];
    int repeat = 1, numeric = 0;
    float *f32 = malloc((size_t)TQ_NET_N_PARAMS * sizeof *f32);
    int16_t *fxq = malloc((size_t)TQ_NET_N_PARAMS * sizeof *fxq);
    tq_net_fx_scales fxs;
    int rc = 0;
    if (!f32 || !fxq) {
        rc = tq_cli_fail(cmd, "model", TQ_ERR_NOMEM);
    } else if (!model_load_ex(model, f32, fxq, &fxs, &numeric, &repeat, err, sizeof err)) {
        fprintf(stderr, "tinyq %s: %s\n", cmd, err);
        rc = 1;
    } else if (numeric != a->numeric) {
        free(a->mem);
        a->mem = NULL;
        rc = agent_init(a, cmd, numeric);
    }
    if (rc == 0) {
        if (numeric) {
            memcpy(a->dqn.fx.online, fxq, (size_t)TQ_NET_N_PARAMS * sizeof *fxq);
            a->dqn.fx.online_scales = fxs;
        } else {
            memcpy(a->dqn.online, f32, (size_t)TQ_NET_N_PARAMS * sizeof *f32);
        }
        a->repeat = repeat;
    }
    free(f32);
    free(fxq);
    return rc;
}

void tq_eval_agent_free(tq_eval_agent *a)
{
    free(a->mem);
    a->mem = NULL;
}

tq_racing *tq_eval_env_new(const char *cmd, long max_steps, int osmesa)
{
    tq_racing_config rc = tq_racing_default_config();
    rc.max_episode_steps = (int)max_steps;
    rc.obs_osmesa = osmesa;
    tq_racing *env = NULL;
    char err[512];
    tq_status st = tq_racing_create(&env, &rc, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq %s: creating the environment: %s%s%s\n", cmd, tq_status_str(st),
                err[0] ? ": " : "", err);
        return NULL;
    }
    return env;
}

int tq_eval_episode(tq_eval_agent *a, tq_racing *env, const char *cmd, long i,
                    unsigned long long seed, const tq_eval_out *out, double *score,
                    size_t *tiles, long *steps)
{
    tq_dqn *agent = &a->dqn;
    const char *what = "reset";
    tq_status st = tq_racing_reset(env, seed, 1);
    if (st != TQ_OK)
        goto env_fail;
    tq_preprocess_frame(agent->frame, tq_racing_obs(env), 96, 96, 3);
    tq_stack_reset(agent->stack, agent->frame);
    *score = 0;
    *steps = 0;
    for (int over = 0; !over;) {
        int action;
        if (out->stacks) {
            tq_stack_to_f32(out->xs, agent->stack);
            if (!tq_obs_write(out->stacks, out->xs)) {
                fprintf(stderr, "tinyq %s: writing %s: %s\n", cmd, out->stacks_path,
                        strerror(errno));
                return 1;
            }
        }
        if ((st = tq_dqn_greedy_stack(&action, NULL, agent)) != TQ_OK) {
            what = "forward";
            goto env_fail;
        }
        for (int k = 0; k < a->repeat && !over; k++) {
            tq_racing_outcome o;
            what = "step";
            if ((st = tq_racing_step_discrete(env, action, &o)) != TQ_OK)
                goto env_fail;
            *score += o.reward;
            (*steps)++;
            if (out->actions)
                fprintf(out->actions, "%d\n", action);
            over = o.terminated || o.truncated;
            if (out->video) {
                what = "video";
                st = tq_racing_render_view(env, out->view);
                if (st == TQ_OK)
                    st = tq_video_write(out->video, out->view);
                if (st != TQ_OK)
                    goto env_fail;
            }
        }
        tq_preprocess_frame(agent->frame, tq_racing_obs(env), 96, 96, 3);
        tq_stack_push(agent->stack, agent->frame);
    }
    *tiles = tq_racing_tiles_visited(env);
    return 0;
env_fail:
    fprintf(stderr, "tinyq %s: episode %ld (seed %llu): %s: %s%s%s\n", cmd, i, seed, what,
            tq_status_str(st), tq_racing_error(env)[0] ? ": " : "", tq_racing_error(env));
    return 1;
}
