/* tinyq program — `tinyq bench nn`: speed of the float32 network.
 * train_step_ms: batch TQ_MAX_BATCH: target forward on s', TD targets, online forward, MSE
 * loss, backward, gradient clipping, Adam (the DQN update). forward_ms: one observation
 * through the batch-1 path. GFLOP/s count multiply-adds as 2 FLOPs (the same formula as
 * tools/bench/peer_nn.py, the PyTorch peer). Median of --iters runs after warm-up. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/adam.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"

#define FWD_FLOPS (2.0 * (16 * 400 * 256 + 32 * 81 * 256 + 256 * 2592 + 5 * 256))
/* dW of every layer, dX of all but conv1 */
#define BWD_FLOPS (2.0 * (16 * 400 * 256 + 2 * 32 * 81 * 256 + 2 * 256 * 2592 + 2 * 5 * 256))

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct bench_state {
    float *params, *tparams, *grads, *m, *v, *ws, *infer_ws, *s, *s2;
    float q[TQ_MAX_BATCH * 5], qn[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH], dq[TQ_MAX_BATCH * 5];
    float r[TQ_MAX_BATCH];
    uint8_t a[TQ_MAX_BATCH], done[TQ_MAX_BATCH];
    uint32_t step;
    tq_adam_config cfg;
} bench_state;

/* phases of the train step, for --profile */
enum { PH_TARGET, PH_ONLINE, PH_LOSS, PH_BACKWARD, PH_CLIP, PH_ADAM, PH_COUNT };
static const char *const phase_names[PH_COUNT] = {"target_forward", "online_forward", "loss",
                                                  "backward", "clip", "adam"};

/* One DQN update; with ph != NULL the seconds of each phase go to ph[PH_*]. */
static tq_status train_step(bench_state *b, double *ph)
{
    const int n = TQ_MAX_BATCH;
    float loss;
    double t[PH_COUNT + 1];
    t[0] = ph ? tq_cli_now_s() : 0.0;
    tq_status st = tq_net_forward_f32(b->qn, b->ws, b->tparams, b->s2, n);
    t[1] = ph ? tq_cli_now_s() : 0.0;
    if (st == TQ_OK) {
        tq_td_target_f32(b->y, b->qn, b->r, b->done, 0.99f, n, 5);
        st = tq_net_forward_f32(b->q, b->ws, b->params, b->s, n);
    }
    t[2] = ph ? tq_cli_now_s() : 0.0;
    if (st == TQ_OK)
        st = tq_td_loss_f32(&loss, b->dq, b->q, b->a, b->y, n, 5, TQ_LOSS_MSE, 0.0f);
    t[3] = ph ? tq_cli_now_s() : 0.0;
    if (st == TQ_OK)
        st = tq_net_backward_f32(b->grads, b->ws, b->params, b->s, b->dq, n);
    t[4] = ph ? tq_cli_now_s() : 0.0;
    if (st == TQ_OK)
        tq_clip_grad_norm_f32(b->grads, TQ_NET_N_PARAMS, 10.0f);
    t[5] = ph ? tq_cli_now_s() : 0.0;
    if (st == TQ_OK)
        st = tq_adam_step_f32(b->params, b->m, b->v, &b->step, b->grads, TQ_NET_N_PARAMS,
                              &b->cfg);
    t[6] = ph ? tq_cli_now_s() : 0.0;
    if (ph)
        for (int i = 0; i < PH_COUNT; i++)
            ph[i] = t[i + 1] - t[i];
    return st;
}

static float *falloc(size_t n)
{
    return calloc(n ? n : 1, sizeof(float));
}

int tq_bench_nn(int argc, char **argv)
{
    long iters = 30;
    int profile = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            printf("usage: tinyq bench nn [--iters N] [--profile]\n\n"
                   "Times the batch-%d DQN train step (target forward, online forward +\n"
                   "backward, clipping, Adam) and the batch-1 forward; prints train_step_ms,\n"
                   "train_gflops, forward_ms, forward_gflops (medians of N runs, default 30;\n"
                   "the forward runs 10N times). Compare: tools/bench/peer_nn.py.\n"
                   "--profile also prints profile_<phase>_ms lines: the median of each phase\n"
                   "of the train step (target_forward, online_forward, loss, backward, clip,\n"
                   "adam) over N more timed steps.\n",
                   TQ_MAX_BATCH);
            return 0;
        }
        if (strcmp(argv[i], "--profile") == 0) {
            profile = 1;
            continue;
        }
        if (strcmp(argv[i], "--iters") == 0) {
            if (i + 1 == argc) {
                fprintf(stderr, "tinyq bench nn: option '--iters' requires a value\n");
                return 2;
            }
            if (!tq_cli_parse_long("bench nn", "--iters", argv[++i], 1, 100000, &iters))
                return 2;
            continue;
        }
        fprintf(stderr, "tinyq bench nn: %s '%s' (tinyq bench nn --help)\n",
                argv[i][0] == '-' ? "unknown option" : "unexpected argument", argv[i]);
        return 2;
    }
    bench_state *b = calloc(1, sizeof *b);
    const size_t in = (size_t)TQ_MAX_BATCH * TQ_NET_IN_SIZE;
    double *t = calloc((size_t)iters * 10, sizeof *t);
    double *pt = calloc((size_t)iters * PH_COUNT, sizeof *pt);
    if (!b || !t || !pt)
        return tq_cli_fail("bench nn", "allocation", TQ_ERR_NOMEM);
    b->params = falloc(TQ_NET_N_PARAMS), b->tparams = falloc(TQ_NET_N_PARAMS);
    b->grads = falloc(TQ_NET_N_PARAMS), b->m = falloc(TQ_NET_N_PARAMS);
    b->v = falloc(TQ_NET_N_PARAMS), b->ws = falloc(tq_net_train_ws_size_f32());
    b->infer_ws = falloc(tq_net_infer_ws_size_f32()), b->s = falloc(in), b->s2 = falloc(in);
    if (!b->params || !b->tparams || !b->grads || !b->m || !b->v || !b->ws || !b->infer_ws ||
        !b->s || !b->s2)
        return tq_cli_fail("bench nn", "allocation", TQ_ERR_NOMEM);
    tq_rng rng;
    tq_rng_seed(&rng, 1, 0);
    tq_net_init_f32(b->params, &rng);
    memcpy(b->tparams, b->params, TQ_NET_N_PARAMS * sizeof(float));
    for (size_t i = 0; i < in; i++) {
        b->s[i] = (float)tq_rng_below(&rng, 256) / 255.0f;
        b->s2[i] = (float)tq_rng_below(&rng, 256) / 255.0f;
    }
    for (int i = 0; i < TQ_MAX_BATCH; i++) {
        b->a[i] = (uint8_t)tq_rng_below(&rng, 5);
        b->r[i] = tq_rng_f32(&rng);
        b->done[i] = 0;
    }
    b->cfg = tq_adam_default_config();

    tq_status st = TQ_OK;
    for (int w = 0; w < 3 && st == TQ_OK; w++)
        st = train_step(b, NULL);
    for (long i = 0; i < iters && st == TQ_OK; i++) {
        double t0 = tq_cli_now_s();
        st = train_step(b, NULL);
        t[i] = tq_cli_now_s() - t0;
    }
    if (st != TQ_OK)
        return tq_cli_fail("bench nn", "train step", st);
    qsort(t, (size_t)iters, sizeof *t, cmp_double);
    double ms = 1e3 * t[iters / 2];
    printf("train_step_ms %.3f\n", ms);
    printf("train_gflops %.2f\n", TQ_MAX_BATCH * (2 * FWD_FLOPS + BWD_FLOPS) / (ms * 1e6));
    if (profile) {
        double ph[PH_COUNT];
        for (long i = 0; i < iters && st == TQ_OK; i++) {
            st = train_step(b, ph);
            for (int p = 0; p < PH_COUNT; p++)
                pt[(size_t)p * iters + i] = ph[p];
        }
        if (st != TQ_OK)
            return tq_cli_fail("bench nn", "train step", st);
        for (int p = 0; p < PH_COUNT; p++) {
            double *col = pt + (size_t)p * iters;
            qsort(col, (size_t)iters, sizeof *col, cmp_double);
            printf("profile_%s_ms %.3f\n", phase_names[p], 1e3 * col[iters / 2]);
        }
    }

    long iters1 = iters * 10;
    for (int w = 0; w < 10 && st == TQ_OK; w++)
        st = tq_net_infer_f32(b->q, b->infer_ws, b->params, b->s);
    for (long i = 0; i < iters1 && st == TQ_OK; i++) {
        double t0 = tq_cli_now_s();
        st = tq_net_infer_f32(b->q, b->infer_ws, b->params, b->s + (size_t)(i % TQ_MAX_BATCH) *
                                                                     TQ_NET_IN_SIZE);
        t[i] = tq_cli_now_s() - t0;
    }
    if (st != TQ_OK)
        return tq_cli_fail("bench nn", "forward", st);
    qsort(t, (size_t)iters1, sizeof *t, cmp_double);
    double ms1 = 1e3 * t[iters1 / 2];
    printf("forward_ms %.4f\n", ms1);
    printf("forward_gflops %.2f\n", FWD_FLOPS / (ms1 * 1e6));
    free(b->params), free(b->tparams), free(b->grads), free(b->m), free(b->v), free(b->ws);
    free(b->infer_ws), free(b->s), free(b->s2), free(b), free(t), free(pt);
    return 0;
}
