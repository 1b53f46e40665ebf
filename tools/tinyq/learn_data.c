/* tinyq program — recorded transitions and an fx model for the training firmware and its
 * host twin (learn_data.h). */
#include "learn_data.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/fixed.h"
#include "tinyq/quant.h"
#include "tinyq/sim/outfile.h"

/* One rollout CSV row: step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated.
 * Returns NULL or what is wrong. */
static const char *parse_row(char *line, long *want_step, uint8_t *action, float *reward,
                             uint8_t *done)
{
    char *field[11];
    int nf = 0;
    for (char *p = line; nf < 11;) {
        field[nf++] = p;
        p = strchr(p, ',');
        if (!p)
            break;
        *p++ = '\0';
    }
    if (nf != 11 || strchr(field[10], ','))
        return "expected 11 comma-separated fields";
    char *end;
    errno = 0;
    long step = strtol(field[0], &end, 10);
    if (*field[0] == '\0' || *end || errno || step < 1 || (*want_step && step != *want_step))
        return "the step column is not the next step number";
    *want_step = step + 1;
    long a = strtol(field[1], &end, 10);
    if (*field[1] == '\0' || *end || a < 0 || a >= TQ_NET_N_ACTIONS)
        return "the action is not a discrete action 0..4";
    double r = strtod(field[7], &end);
    if (*field[7] == '\0' || *end || !isfinite(r) || fabs(r) > 1e6)
        return "the reward is not a finite number";
    if (strcmp(field[9], "0") != 0 && strcmp(field[9], "1") != 0)
        return "terminated is not 0 or 1";
    if (strcmp(field[10], "0") != 0 && strcmp(field[10], "1") != 0)
        return "truncated is not 0 or 1";
    *action = (uint8_t)a;
    *reward = (float)r;
    *done = field[9][0] == '1';
    return NULL;
}

/* reads exactly n rows into action/reward/done */
static int read_trajectory(const char *cmd, const char *path, int n, uint8_t *action,
                           float *reward, uint8_t *done, const char *stacks_path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "tinyq %s: cannot open %s: %s\n", cmd, path, strerror(errno));
        return 1;
    }
    char *line = NULL;
    size_t cap = 0;
    long rows = 0, lno = 0, next_step = 0;
    int rc = 0;
    ssize_t len;
    while (!rc && (len = getline(&line, &cap, f)) != -1) {
        lno++;
        if (len > 0 && line[len - 1] == '\n')
            line[--len] = '\0';
        if (lno == 1) {
            if (strcmp(line, TQL_TRAJECTORY_HEADER) != 0) {
                fprintf(stderr, "tinyq %s: %s:1: not a tinyq rollout trajectory (expected the "
                                "header %s)\n", cmd, path, TQL_TRAJECTORY_HEADER);
                rc = 1;
            }
            continue;
        }
        if (rows < n) {
            const char *why = parse_row(line, &next_step, action + rows, reward + rows,
                                        done + rows);
            if (why) {
                fprintf(stderr, "tinyq %s: %s:%ld: %s\n", cmd, path, lno, why);
                rc = 1;
            }
        }
        rows++;
    }
    if (!rc && ferror(f)) {
        fprintf(stderr, "tinyq %s: reading %s failed\n", cmd, path);
        rc = 1;
    }
    if (!rc && lno == 0) {
        fprintf(stderr, "tinyq %s: %s is empty (expected a tinyq rollout trajectory)\n", cmd,
                path);
        rc = 1;
    }
    if (!rc && rows != n) {
        fprintf(stderr, "tinyq %s: %s holds %d observation stacks, so %d transitions, but %s "
                        "has %ld steps: tinyq rollout --stacks writes one stack per step and the "
                        "reset stack (steps + 1 stacks)\n",
                cmd, stacks_path, n + 1, n, path, rows);
        rc = 1;
    }
    free(line);
    fclose(f);
    return rc;
}

void tql_free(tql_data *d)
{
    free(d->frames);
    free(d->index);
    free(d->action);
    free(d->done);
    free(d->reward);
    free(d->params);
    memset(d, 0, sizeof *d);
}

int tql_prepare(const char *cmd, tql_data *d, const float *params_f32, const float *stacks,
                size_t n_stacks, const char *stacks_path, const char *traj_path)
{
    memset(d, 0, sizeof *d);
    if (n_stacks < 2 || n_stacks > 1001) {
        fprintf(stderr, "tinyq %s: %s holds %zu observation stacks: recorded transitions need "
                        "2..1001 (a transition goes from one stack to the next)\n",
                cmd, stacks_path, n_stacks);
        return 1;
    }
    int n = (int)n_stacks - 1;
    d->n = n;
    d->frames = malloc(4 * n_stacks * sizeof *d->frames);
    d->index = malloc(n_stacks * sizeof *d->index);
    d->action = calloc((size_t)n, 1);
    d->done = calloc((size_t)n, 1);
    d->reward = calloc((size_t)n, sizeof *d->reward);
    d->params = malloc(sizeof(int16_t) * TQ_NET_N_PARAMS);
    float *rf = calloc((size_t)n, sizeof *rf);
    int rc = 0;
    if (!d->frames || !d->index || !d->action || !d->done || !d->reward || !d->params || !rf) {
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        rc = 1;
    }
    if (!rc) {
        if (traj_path)
            rc = read_trajectory(cmd, traj_path, n, d->action, rf, d->done, stacks_path);
        else {
            d->synthetic = 1;
            for (int t = 0; t < n; t++)
                d->action[t] = (uint8_t)(t % TQ_NET_N_ACTIONS);
        }
    }
    if (!rc && tq_fx16_from_f32(d->reward, &d->e_reward, rf, (size_t)n, 15) != TQ_OK) {
        fprintf(stderr, "tinyq %s: the rewards of %s do not fit fx16\n", cmd, traj_path);
        rc = 1;
    }
    for (size_t i = 0; !rc && i < n_stacks; i++)
        for (int k = 0; k < 4; k++) {
            d->index[i][k] = (uint16_t)(4 * i + (size_t)k);
            if (tq_quant_input_s8(d->frames[4 * i + (size_t)k],
                                  stacks + i * TQ_NET_IN_SIZE + (size_t)k * TQ_MCU_FRAME,
                                  TQ_MCU_FRAME) != TQ_OK) {
                fprintf(stderr, "tinyq %s: %s: stack %zu is not gray levels in [0, 1]\n", cmd,
                        stacks_path, i);
                rc = 1;
                break;
            }
        }
    if (!rc) {
        tq_status st = tq_net_fx_from_f32(d->params, &d->scales, params_f32);
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq %s: the model does not convert to fixed point: %s\n", cmd,
                    tq_status_str(st));
            rc = 1;
        }
    }
    free(rf);
    if (rc)
        tql_free(d);
    return rc;
}

tq_mcu_learn_data tql_view(const tql_data *d)
{
    tq_mcu_learn_data v = {
        .frames = (const int8_t(*)[TQ_MCU_FRAME])d->frames,
        .index = (const uint16_t(*)[4])d->index,
        .action = d->action,
        .reward = d->reward,
        .done = d->done,
        .e_reward = d->e_reward,
        .n_transitions = d->n,
        .init_params = d->params,
        .init_scales = d->scales.e,
    };
    return v;
}

static void c_array_u8(FILE *f, const char *name, const uint8_t *x, int n)
{
    fprintf(f, "static const uint8_t %s[TQ_TR_N] = {", name);
    for (int i = 0; i < n; i++)
        fprintf(f, "%s%u,", i % 32 == 0 ? "\n    " : "", x[i]);
    fprintf(f, "\n};\n");
}

int tql_write_header(const char *cmd, const char *path, const tql_data *d,
                     const tq_mcu_learn_setup *su, const char *source)
{
    tq_outfile o;
    int e = tq_outfile_open(&o, path);
    if (e) {
        fprintf(stderr, "tinyq %s: cannot write %s: %s\n", cmd, path, strerror(e));
        return 1;
    }
    FILE *f = o.f;
    fprintf(f, "/* Recorded transitions and the initial fx model for the training firmware\n"
               " * (tools/mcu/train.c), written by tinyq learn --header from %s.\n"
               " * Transition t: stack t -> stack t+1 of train_obs.h. Const data (flash). */\n"
               "#include <stdint.h>\n\n#include \"tinyq/net.h\"\n\n"
               "#define TQ_TR_N %d\n#define TQ_TR_STEPS %d\n#define TQ_TR_BATCH %d\n"
               "#define TQ_TR_SYNC %d\n#define TQ_TR_SEED %" PRIu64 "ull\n"
               "#define TQ_TR_E_REWARD %d\n#define TQ_TR_SYNTHETIC %d\n\n",
            source, d->n, su->steps, su->batch, su->sync, su->seed, d->e_reward, d->synthetic);
    c_array_u8(f, "tq_tr_action", d->action, d->n);
    c_array_u8(f, "tq_tr_done", d->done, d->n);
    fprintf(f, "static const int16_t tq_tr_reward[TQ_TR_N] = {");
    for (int i = 0; i < d->n; i++)
        fprintf(f, "%s%d,", i % 16 == 0 ? "\n    " : "", d->reward[i]);
    fprintf(f, "\n};\nstatic const int tq_tr_init_scales[TQ_NET_N_TENSORS] = {");
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        fprintf(f, "%d,", d->scales.e[t]);
    fprintf(f, "};\nstatic const int16_t tq_tr_init_params[TQ_NET_N_PARAMS] = {");
    for (int i = 0; i < TQ_NET_N_PARAMS; i++)
        fprintf(f, "%s%d,", i % 16 == 0 ? "\n    " : "", d->params[i]);
    fprintf(f, "\n};\n");
    int ok = !ferror(f);
    e = tq_outfile_close(&o, path, ok, 0, NULL);
    if (e || !ok) {
        fprintf(stderr, "tinyq %s: writing %s failed%s%s\n", cmd, path, e ? ": " : "",
                e ? strerror(e) : "");
        return 1;
    }
    return 0;
}

static void put_stdout(const char *line, void *ctx)
{
    (void)ctx;
    fputs(line, stdout);
}

int tql_run_host(const char *cmd, const tql_data *d, const tq_mcu_learn_setup *su)
{
    tq_mcu_learn_mem mem = {0};
    size_t np = TQ_NET_N_PARAMS, nx = (size_t)TQ_MAX_BATCH * TQ_NET_IN_SIZE;
    mem.params = malloc(np * sizeof(int16_t));
    mem.target = malloc(np * sizeof(int16_t));
    mem.grads = malloc(np * sizeof(int16_t));
    mem.m = malloc(np * sizeof(int32_t));
    mem.r = malloc(np * sizeof(int32_t));
    mem.ws = malloc(tq_net_train_ws_size_fx());
    mem.s = malloc(nx * sizeof(int16_t));
    mem.s_next = malloc(nx * sizeof(int16_t));
    int rc;
    if (!mem.params || !mem.target || !mem.grads || !mem.m || !mem.r || !mem.ws || !mem.s ||
        !mem.s_next) {
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        rc = 1;
    } else {
        tq_mcu_learn_data v = tql_view(d);
        rc = tq_mcu_learn_run(&v, su, &mem, put_stdout, NULL);
        if (rc)
            fprintf(stderr, "tinyq %s: a learn step failed: %s\n", cmd,
                    tq_status_str((tq_status)rc));
        if (fflush(stdout) != 0 || ferror(stdout)) {
            fprintf(stderr, "tinyq %s: writing the output failed\n", cmd);
            rc = 1;
        }
    }
    free(mem.params);
    free(mem.target);
    free(mem.grads);
    free(mem.m);
    free(mem.r);
    free(mem.ws);
    free(mem.s);
    free(mem.s_next);
    return rc;
}
