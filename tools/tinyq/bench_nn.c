/* tinyq program — `tinyq bench nn`: speed of the float32 network.
 * train_step_ms: one DQN update at batch N (default TQ_MAX_BATCH): target forward on s', TD
 * targets, online forward, MSE loss, backward, gradient clipping, Adam. forward_ms: one
 * observation through the batch-1 path. GFLOP/s count multiply-adds as 2 FLOPs (the same
 * formula as tools/bench/peer_nn.py, the PyTorch peer). Median of --iters runs after warm-up.
 * --kernels and --threads choose the execution context (exec.h); the peak lines come from an
 * FMA-chain microbenchmark (peak.c) so the figures read as a share of what this CPU can do. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "peak.h"
#include "threads.h"
#include "tinyq/adam.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"
#include "tinyq/exec.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"

#define FWD_FLOPS (2.0 * (16 * 400 * 256 + 32 * 81 * 256 + 256 * 2592 + 5 * 256))
/* dW of every layer, dX of all but conv1 */
#define BWD_FLOPS (2.0 * (16 * 400 * 256 + 2 * 32 * 81 * 256 + 2 * 256 * 2592 + 2 * 5 * 256))

/* CPU time of the whole process (all its threads): with other work on the machine it leaves
 * out the time this process waited for a core */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *t, long n)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    return t[n / 2];
}

typedef struct bench_state {
    float *params, *tparams, *grads, *m, *v, *ws, *ws_t, *infer_ws, *s, *s2;
    float q[TQ_MAX_BATCH * 5], qn[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH], dq[TQ_MAX_BATCH * 5];
    float r[TQ_MAX_BATCH];
    uint8_t a[TQ_MAX_BATCH], done[TQ_MAX_BATCH];
    uint32_t step;
    float loss; /* of the last step: the same bits for every thread count */
    int n;
    tq_adam_config cfg;
    const tq_exec *ex;
} bench_state;

/* phases of the train step, for --profile; timed in process CPU time like train_step_cpu_ms
 * (wall time on a loaded machine counts the preemptions) */
enum { PH_TARGET, PH_ONLINE, PH_LOSS, PH_BACKWARD, PH_CLIP, PH_ADAM, PH_COUNT };
static const char *const phase_names[PH_COUNT] = {"target_forward", "online_forward", "loss",
                                                  "backward", "clip", "adam"};

/* One DQN update; with ph != NULL the seconds of each phase go to ph[PH_*] (the phases one
 * after the other, each on all threads). */
static tq_status train_step(bench_state *b, double *ph)
{
    const int n = b->n;
    float loss;
    double t[PH_COUNT + 1];
    tq_status st = TQ_OK;
    t[0] = ph ? cpu_s() : 0.0;
    if (!ph) { /* as tq_dqn_learn: side by side with two threads */
        st = tq_net_forward2_ex_f32(b->qn, b->ws_t, b->tparams, b->s2, b->q, b->ws, b->params,
                                    b->s, n, b->ex);
        if (st == TQ_OK)
            tq_td_target_f32(b->y, b->qn, b->r, b->done, 0.99f, n, 5);
    } else { /* each phase timed alone */
        st = tq_net_forward_ex_f32(b->qn, b->ws_t, b->tparams, b->s2, n, b->ex);
        t[1] = cpu_s();
        if (st == TQ_OK) {
            tq_td_target_f32(b->y, b->qn, b->r, b->done, 0.99f, n, 5);
            st = tq_net_forward_ex_f32(b->q, b->ws, b->params, b->s, n, b->ex);
        }
    }
    t[2] = ph ? cpu_s() : 0.0;
    if (st == TQ_OK) {
        st = tq_td_loss_f32(&loss, b->dq, b->q, b->a, b->y, n, 5, TQ_LOSS_MSE, 0.0f);
        b->loss = loss;
    }
    t[3] = ph ? cpu_s() : 0.0;
    if (st == TQ_OK)
        st = tq_net_backward_ex_f32(b->grads, b->ws, b->params, b->s, b->dq, n, b->ex);
    t[4] = ph ? cpu_s() : 0.0;
    if (st == TQ_OK)
        tq_clip_grad_norm_ex_f32(b->grads, TQ_NET_N_PARAMS, 10.0f, b->ex);
    t[5] = ph ? cpu_s() : 0.0;
    if (st == TQ_OK)
        st = tq_adam_step_ex_f32(b->params, b->m, b->v, &b->step, b->grads, TQ_NET_N_PARAMS,
                                 &b->cfg, b->ex);
    t[6] = ph ? cpu_s() : 0.0;
    if (ph)
        for (int i = 0; i < PH_COUNT; i++)
            ph[i] = t[i + 1] - t[i];
    return st;
}

/* the layer kernels of the train step one by one, in the network's order (the shapes of
 * net.h; ReLU and the loss left out), for --profile */
enum { LY_C1F, LY_C2F, LY_F1F, LY_F2F, LY_F2B, LY_F1B, LY_C2B, LY_C1B, LY_COUNT };
static const char *const layer_names[LY_COUNT] = {
    "conv1_forward", "conv2_forward", "fc1_forward", "fc2_forward",
    "fc2_backward",  "fc1_backward",  "conv2_backward", "conv1_backward"};

typedef struct layer_bufs {
    float *h1, *h2, *h3, *d1, *d2, *d3, *scratch;
} layer_bufs;

static void layer_pass(bench_state *b, const layer_bufs *l, double *ly)
{
    static const tq_conv_shape c1 = {4, 84, 84, 16, 8, 4, 0}, c2 = {16, 20, 20, 32, 4, 2, 0};
    const int n = b->n;
    const float *p = b->params;
    float *g = b->grads;
    /* block offsets of conv1.weight .. fc2.bias (tq_net_tensors) */
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    double t0 = cpu_s(), t1;
#define LAP(i) (t1 = cpu_s(), ly[i] = t1 - t0, t0 = t1)
    tq_conv_forward_ex_f32(l->h1, l->scratch, b->s, p + t[0].offset, p + t[1].offset, n, &c1,
                           b->ex);
    LAP(LY_C1F);
    tq_conv_forward_ex_f32(l->h2, l->scratch, l->h1, p + t[2].offset, p + t[3].offset, n, &c2,
                           b->ex);
    LAP(LY_C2F);
    tq_dense_forward_ex_f32(l->h3, l->scratch, l->h2, p + t[4].offset, p + t[5].offset, n,
                            2592, 256, b->ex);
    LAP(LY_F1F);
    tq_dense_forward_ex_f32(b->q, l->scratch, l->h3, p + t[6].offset, p + t[7].offset, n, 256,
                            5, b->ex);
    LAP(LY_F2F);
    tq_dense_backward_ex_f32(l->d3, g + t[6].offset, g + t[7].offset, l->scratch, b->dq, l->h3,
                             p + t[6].offset, n, 256, 5, b->ex);
    LAP(LY_F2B);
    tq_dense_backward_ex_f32(l->d2, g + t[4].offset, g + t[5].offset, l->scratch, l->d3, l->h2,
                             p + t[4].offset, n, 2592, 256, b->ex);
    LAP(LY_F1B);
    tq_conv_backward_ex_f32(l->d1, g + t[2].offset, g + t[3].offset, l->scratch, l->d2, l->h1,
                            p + t[2].offset, n, &c2, b->ex);
    LAP(LY_C2B);
    tq_conv_backward_ex_f32(NULL, g + t[0].offset, g + t[1].offset, l->scratch, l->d1, b->s,
                            p + t[0].offset, n, &c1, b->ex);
    LAP(LY_C1B);
#undef LAP
}

static float *falloc(size_t n)
{
    return calloc(n ? n : 1, sizeof(float));
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: tinyq bench nn [--iters N] [--kernels ref|fast] [--threads T] [--batch B]\n"
            "                      [--profile]\n\n"
            "Times the DQN train step (target forward, online forward + backward, clipping,\n"
            "Adam) at batch B (default and most %d) and the batch-1 forward; prints\n"
            "train_loss (the last step's: the same bits for every --threads),\n"
            "train_step_ms, train_step_cpu_ms (process CPU time, all threads: less disturbed\n"
            "by other work on the machine), train_gflops, forward_ms, forward_cpu_ms,\n"
            "forward_gflops (medians of N runs, default 30; the forward runs 10N times),\n"
            "then peak_gflops_<mix> for each\n"
            "instruction mix this CPU runs (one core, independent FMA chains, in thread CPU\n"
            "time) and train_peak_share / forward_peak_share: the GFLOP/s per CPU second\n"
            "(train_cpu_gflops: all threads) over the peak of the mix the kernels use.\n"
            "With --threads 2 the two forwards run side by side, one thread each, as\n"
            "training runs them (tq_dqn_learn); the rest splits over both threads.\n"
            "Compare: tools/bench/vs_torch.py (PyTorch side by side).\n"
            "  --kernels K  ref: the portable reference kernels (serial); fast (default): FMA\n"
            "               kernels for this CPU (AVX-512 or AVX2; the environment's\n"
            "               TQ_ISA=avx2|generic picks a lower one), threads\n"
            "  --threads T  tasks for the fast kernels, 1..%d (default 1)\n"
            "  --profile    also profile_<phase>_ms (target_forward, online_forward, loss,\n"
            "               backward, clip, adam) and profile_<layer>_ms (each layer's forward\n"
            "               and backward kernel alone): process CPU time, medians over N\n"
            "               more runs, the phases one after the other on all threads\n",
            TQ_MAX_BATCH, TQ_MAX_THREADS);
}

/* parses "--opt VALUE" at argv[*i]; 0 and a message when the value is missing or bad */
static int long_opt(int argc, char **argv, int *i, long lo, long hi, long *out)
{
    if (*i + 1 == argc) {
        fprintf(stderr, "tinyq bench nn: option '%s' requires a value\n", argv[*i]);
        return 0;
    }
    const char *opt = argv[*i];
    return tq_cli_parse_long("bench nn", opt, argv[++*i], lo, hi, out);
}

int tq_bench_nn(int argc, char **argv)
{
    long iters = 30, threads = 1, batch = TQ_MAX_BATCH;
    int profile = 0, kernels = TQ_KERNELS_FAST;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        }
        if (strcmp(argv[i], "--profile") == 0) {
            profile = 1;
            continue;
        }
        if (strcmp(argv[i], "--iters") == 0) {
            if (!long_opt(argc, argv, &i, 1, 100000, &iters))
                return 2;
            continue;
        }
        if (strcmp(argv[i], "--threads") == 0) {
            if (!long_opt(argc, argv, &i, 1, TQ_MAX_THREADS, &threads))
                return 2;
            continue;
        }
        if (strcmp(argv[i], "--batch") == 0) {
            if (!long_opt(argc, argv, &i, 1, TQ_MAX_BATCH, &batch))
                return 2;
            continue;
        }
        if (strcmp(argv[i], "--kernels") == 0) {
            if (i + 1 == argc) {
                fprintf(stderr, "tinyq bench nn: option '--kernels' requires a value\n");
                return 2;
            }
            if (!tq_cli_parse_kernels("bench nn", argv[++i], &kernels))
                return 2;
            continue;
        }
        fprintf(stderr, "tinyq bench nn: %s '%s'\n",
                argv[i][0] == '-' ? "unknown option" : "unexpected argument", argv[i]);
        usage(stderr);
        return 2;
    }
    tq_pool *pool;
    tq_exec ex;
    if (!tq_exec_make(&ex, &pool, "bench nn", kernels, threads))
        return 2;

    bench_state *b = calloc(1, sizeof *b);
    const size_t in = (size_t)TQ_MAX_BATCH * TQ_NET_IN_SIZE;
    double *t = calloc((size_t)iters * 20, sizeof *t);
    double *pt = calloc((size_t)iters * (PH_COUNT + LY_COUNT), sizeof *pt);
    if (!b || !t || !pt)
        return tq_cli_fail("bench nn", "allocation", TQ_ERR_NOMEM);
    b->params = falloc(TQ_NET_N_PARAMS), b->tparams = falloc(TQ_NET_N_PARAMS);
    b->grads = falloc(TQ_NET_N_PARAMS), b->m = falloc(TQ_NET_N_PARAMS);
    b->v = falloc(TQ_NET_N_PARAMS), b->ws = falloc(tq_net_train_ws_size_f32());
    b->ws_t = falloc(tq_net_train_ws_size_f32());
    b->infer_ws = falloc(tq_net_infer_ws_size_f32()), b->s = falloc(in), b->s2 = falloc(in);
    if (!b->params || !b->tparams || !b->grads || !b->m || !b->v || !b->ws || !b->ws_t ||
        !b->infer_ws || !b->s || !b->s2)
        return tq_cli_fail("bench nn", "allocation", TQ_ERR_NOMEM);
    b->n = (int)batch;
    b->ex = &ex;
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
    printf("kernels %s\n", kernels == TQ_KERNELS_FAST ? "fast" : "ref");
    printf("isa %s\n", tq_exec_isa_name(ex.isa));
    printf("threads %ld\n", threads);
    printf("batch %ld\n", batch);

    tq_status st = TQ_OK;
    for (int w = 0; w < 3 && st == TQ_OK; w++)
        st = train_step(b, NULL);
    for (long i = 0; i < iters && st == TQ_OK; i++) {
        double t0 = tq_cli_now_s(), c0 = cpu_s();
        st = train_step(b, NULL);
        t[i] = tq_cli_now_s() - t0;
        t[iters + i] = cpu_s() - c0;
    }
    if (st != TQ_OK)
        return tq_cli_fail("bench nn", "train step", st);
    const double ms = 1e3 * median(t, iters), cpu_ms = 1e3 * median(t + iters, iters);
    const double train_gflops = batch * (2 * FWD_FLOPS + BWD_FLOPS) / (ms * 1e6);
    const double train_cpu_gflops = batch * (2 * FWD_FLOPS + BWD_FLOPS) / (cpu_ms * 1e6);
    printf("train_loss %.9g\n", (double)b->loss);
    printf("train_step_ms %.3f\n", ms);
    printf("train_step_cpu_ms %.3f\n", cpu_ms);
    printf("train_gflops %.2f\n", train_gflops);
    printf("train_cpu_gflops %.2f\n", train_cpu_gflops);
    if (profile) {
        double ph[PH_COUNT], ly[LY_COUNT];
        layer_bufs l;
        const size_t nb = (size_t)TQ_MAX_BATCH;
        float *lb = falloc(nb * (2 * (TQ_NET_H1_SIZE + TQ_NET_H2_SIZE + TQ_NET_H3_SIZE)) +
                           tq_net_train_ws_size_f32());
        if (!lb)
            return tq_cli_fail("bench nn", "allocation", TQ_ERR_NOMEM);
        l.h1 = lb, l.h2 = l.h1 + nb * TQ_NET_H1_SIZE, l.h3 = l.h2 + nb * TQ_NET_H2_SIZE;
        l.d1 = l.h3 + nb * TQ_NET_H3_SIZE, l.d2 = l.d1 + nb * TQ_NET_H1_SIZE;
        l.d3 = l.d2 + nb * TQ_NET_H2_SIZE, l.scratch = l.d3 + nb * TQ_NET_H3_SIZE;
        for (long i = 0; i < iters && st == TQ_OK; i++) {
            st = train_step(b, ph);
            layer_pass(b, &l, ly);
            for (int p = 0; p < PH_COUNT; p++)
                pt[(size_t)p * iters + i] = ph[p];
            for (int p = 0; p < LY_COUNT; p++)
                pt[(size_t)(PH_COUNT + p) * iters + i] = ly[p];
        }
        if (st != TQ_OK)
            return tq_cli_fail("bench nn", "train step", st);
        for (int p = 0; p < PH_COUNT; p++)
            printf("profile_%s_ms %.3f\n", phase_names[p],
                   1e3 * median(pt + (size_t)p * iters, iters));
        for (int p = 0; p < LY_COUNT; p++)
            printf("profile_%s_ms %.3f\n", layer_names[p],
                   1e3 * median(pt + (size_t)(PH_COUNT + p) * iters, iters));
        free(lb);
    }

    long iters1 = iters * 10;
    for (int w = 0; w < 10 && st == TQ_OK; w++)
        st = tq_net_infer_ex_f32(b->q, b->infer_ws, b->params, b->s, &ex);
    for (long i = 0; i < iters1 && st == TQ_OK; i++) {
        double t0 = tq_cli_now_s(), c0 = cpu_s();
        st = tq_net_infer_ex_f32(b->q, b->infer_ws, b->params,
                                 b->s + (size_t)(i % TQ_MAX_BATCH) * TQ_NET_IN_SIZE, &ex);
        t[i] = tq_cli_now_s() - t0;
        t[iters1 + i] = cpu_s() - c0;
    }
    if (st != TQ_OK)
        return tq_cli_fail("bench nn", "forward", st);
    const double ms1 = 1e3 * median(t, iters1), cpu_ms1 = 1e3 * median(t + iters1, iters1);
    const double fwd_gflops = FWD_FLOPS / (ms1 * 1e6);
    printf("forward_ms %.4f\n", ms1);
    printf("forward_cpu_ms %.4f\n", cpu_ms1);
    printf("forward_gflops %.2f\n", fwd_gflops);

    double peak[TQ_PEAK_COUNT];
    for (int p = 0; p < TQ_PEAK_COUNT; p++) {
        peak[p] = tq_peak_gflops(p);
        if (peak[p] > 0.0)
            printf("peak_gflops_%s %.1f\n", tq_peak_name(p), peak[p]);
    }
    /* the mix the kernels in use issue: fast = AVX-512 / AVX2 FMA; ref = 4-float multiply
     * then add (GCC generic vectors, no contraction) */
    const int mix = ex.isa == TQ_ISA_AVX512 ? TQ_PEAK_AVX512_FMA
                    : ex.isa == TQ_ISA_AVX2 ? TQ_PEAK_AVX2_FMA
                                            : TQ_PEAK_SSE_MULADD;
    if (peak[mix] > 0.0) {
        printf("peak_mix %s\n", tq_peak_name(mix));
        /* per core busy: the FLOPs over the CPU time of all threads (the peak is one
         * thread's CPU-time figure too), so other work on the machine leaves it alone */
        printf("train_peak_share %.3f\n", train_cpu_gflops / peak[mix]);
        printf("forward_peak_share %.3f\n", FWD_FLOPS / (cpu_ms1 * 1e6) / peak[mix]);
    }
    free(b->params), free(b->tparams), free(b->grads), free(b->m), free(b->v), free(b->ws);
    free(b->ws_t), free(b->infer_ws), free(b->s), free(b->s2), free(b), free(t), free(pt);
    tq_pool_destroy(pool);
    return 0;
}
