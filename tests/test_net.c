/* tinyq tests — the network plan: Xavier init, golden vectors from PyTorch
 * (tools/golden/gen_net_golden.py: Q-values, TD targets, MSE/Huber losses and dL/dQ, every
 * parameter gradient, three clipped Adam steps), the batch-1 path against the batch path,
 * argument errors and the pinned memory map.
 *
 * Tolerance against PyTorch: every compared tensor t must satisfy
 *   max_i |c_i - t_i| <= 1e-4 * max_i |t_i|  (error relative to the tensor's scale),
 * scalars (losses, norms) |c - t| <= 1e-4 |t|; parameter changes after the three end-to-end
 * Adam steps are compared against the size of one update, see test_golden_adam; Adam on
 * PyTorch's own gradients, per element to 2e-5, see test_golden_adam_exact. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/adam.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"
#include "../tools/tinyq/net_golden.h"
#include "util/skip.h"
#include "util/nn_check.h"
#include "util/tasks.h"

#define GOLDEN_DIR "tests/data/"
#define TOL 1e-4
#define SEED TQ_GOLDEN_SEED
#define STREAM TQ_GOLDEN_STREAM
#define SALT2 TQ_GOLDEN_SALT2
#define BATCH TQ_GOLDEN_BATCH
#define GAMMA 0.99f
#define MAX_NORM 1.0f
#define FC1_STRIDE 61

/* ---- golden file ------------------------------------------------------------------------- */

#define MAX_ENTRIES 128
typedef struct golden {
    float *data;
    size_t n_data;
    int n_arrays, n_values;
    char array_name[MAX_ENTRIES][48];
    size_t array_off[MAX_ENTRIES], array_count[MAX_ENTRIES];
    char value_name[MAX_ENTRIES][48];
    double value[MAX_ENTRIES];
    char meta[MAX_ENTRIES][2][48];
    int n_meta;
} golden;

static golden G;

static int golden_load(void)
{
    FILE *f = fopen(GOLDEN_DIR "net_golden.txt", "r");
    if (!f)
        return -1;
    char line[256];
    while (fgets(line, sizeof line, f)) {
        char a[48], b[48];
        size_t off, cnt;
        double v;
        if (sscanf(line, "array %47s %zu %zu", a, &off, &cnt) == 3 && G.n_arrays < MAX_ENTRIES) {
            strcpy(G.array_name[G.n_arrays], a);
            G.array_off[G.n_arrays] = off;
            G.array_count[G.n_arrays++] = cnt;
            if (off + cnt > G.n_data)
                G.n_data = off + cnt;
        } else if (sscanf(line, "value %47s %lf", a, &v) == 2 && G.n_values < MAX_ENTRIES) {
            strcpy(G.value_name[G.n_values], a);
            G.value[G.n_values++] = v;
        } else if (sscanf(line, "meta %47s %47s", a, b) == 2 && G.n_meta < MAX_ENTRIES) {
            strcpy(G.meta[G.n_meta][0], a);
            strcpy(G.meta[G.n_meta++][1], b);
        }
    }
    fclose(f);
    f = fopen(GOLDEN_DIR "net_golden.f32", "rb");
    if (!f)
        return -1;
    G.data = malloc(G.n_data * sizeof(float));
    size_t got = G.data ? fread(G.data, sizeof(float), G.n_data, f) : 0;
    int extra = fgetc(f);
    fclose(f);
    return got == G.n_data && extra == EOF ? 0 : -1; /* the host is little-endian */
}

static const float *garray(const char *name, size_t want_count)
{
    for (int i = 0; i < G.n_arrays; i++)
        if (strcmp(G.array_name[i], name) == 0) {
            assert_int_equal(G.array_count[i], want_count);
            return G.data + G.array_off[i];
        }
    fail_msg("golden array %s missing", name);
    return NULL;
}

static double gvalue(const char *name)
{
    for (int i = 0; i < G.n_values; i++)
        if (strcmp(G.value_name[i], name) == 0)
            return G.value[i];
    fail_msg("golden value %s missing", name);
    return 0;
}

static const char *gmeta(const char *key)
{
    for (int i = 0; i < G.n_meta; i++)
        if (strcmp(G.meta[i][0], key) == 0)
            return G.meta[i][1];
    return "";
}

static void expect_close(const char *what, const float *got, const float *want, size_t n)
{
    double e = tqt_max_err_vs_scale(got, want, n);
    if (!(e <= TOL))
        print_error("%s: max error %.3g of the tensor's scale (tolerance %g)\n", what, e, TOL);
    assert_true(e <= TOL);
}

static void expect_scalar(const char *what, double got, double want)
{
    if (!(fabs(got - want) <= TOL * fabs(want)))
        print_error("%s: %.9g, want %.9g\n", what, got, want);
    assert_true(fabs(got - want) <= TOL * fabs(want));
}

/* ---- the generator's inputs, rebuilt ------------------------------------------------------ */

#define golden_params tq_golden_params
#define golden_input tq_golden_input

typedef struct fixture {
    float *params, *params0, *tparams, *grads, *m, *v, *ws, *s, *s2;
    float q[BATCH * 5], q_next[BATCH * 5], y[BATCH], dq[BATCH * 5], r[BATCH];
    uint8_t a[BATCH], done[BATCH];
} fixture;

static float *alloc_f(size_t n)
{
    float *p = calloc(n, sizeof *p);
    assert_non_null(p);
    return p;
}

static fixture *fixture_new(void)
{
    fixture *f = calloc(1, sizeof *f);
    assert_non_null(f);
    f->params = alloc_f(TQ_NET_N_PARAMS), f->params0 = alloc_f(TQ_NET_N_PARAMS);
    f->tparams = alloc_f(TQ_NET_N_PARAMS), f->grads = alloc_f(TQ_NET_N_PARAMS);
    f->m = alloc_f(TQ_NET_N_PARAMS), f->v = alloc_f(TQ_NET_N_PARAMS);
    f->ws = alloc_f(tq_net_train_ws_size_f32());
    f->s = alloc_f((size_t)BATCH * TQ_NET_IN_SIZE), f->s2 = alloc_f((size_t)BATCH * TQ_NET_IN_SIZE);
    golden_params(f->params);
    memcpy(f->params0, f->params, TQ_NET_N_PARAMS * sizeof(float));
    memcpy(f->tparams, f->params, TQ_NET_N_PARAMS * sizeof(float));
    golden_input(f->s, 0);
    golden_input(f->s2, SALT2);
    for (int i = 0; i < BATCH; i++) {
        f->a[i] = (uint8_t)((3 * i + 1) % 5);
        f->r[i] = (float)(i % 7 - 3) * 0.25f;
        f->done[i] = i % 8 == 7;
    }
    return f;
}

static void fixture_free(fixture *f)
{
    free(f->params), free(f->params0), free(f->tparams), free(f->grads), free(f->m);
    free(f->v), free(f->ws), free(f->s), free(f->s2), free(f);
}

/* compare a gradient-shaped block (params, grads or deltas) tensor by tensor */
static void expect_block(const char *prefix, const float *block)
{
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    static float tmp[256 * 2592 / FC1_STRIDE + 1];
    for (size_t i = 0; i < nt; i++) {
        char name[96];
        snprintf(name, sizeof name, "%s%s", prefix, t[i].name);
        const float *got = block + t[i].offset;
        size_t count = t[i].count;
        if (strcmp(t[i].name, "fc1.weight") == 0) {
            count = (t[i].count + FC1_STRIDE - 1) / FC1_STRIDE;
            for (size_t j = 0; j < count; j++)
                tmp[j] = got[j * FC1_STRIDE];
            got = tmp;
        }
        expect_close(name, got, garray(name, count), count);
    }
}

/* ---- tests ---------------------------------------------------------------------------------- */

static void test_init_xavier(void **state)
{
    (void)state;
    float *p = alloc_f(TQ_NET_N_PARAMS), *p2 = alloc_f(TQ_NET_N_PARAMS);
    tq_rng r;
    tq_rng_seed(&r, 99, 1);
    tq_net_init_f32(p, &r);
    tq_rng_seed(&r, 99, 1);
    tq_net_init_f32(p2, &r);
    assert_memory_equal(p, p2, TQ_NET_N_PARAMS * sizeof(float));
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        const float *w = p + t[i].offset;
        double maxabs = 0, sum = 0, sumsq = 0;
        for (size_t j = 0; j < t[i].count; j++) {
            maxabs = fmax(maxabs, fabs(w[j]));
            sum += w[j], sumsq += (double)w[j] * w[j];
        }
        if (t[i].ndim == 1) {
            assert_true(maxabs == 0.0);
            continue;
        }
        int rf = t[i].ndim == 4 ? t[i].shape[2] * t[i].shape[3] : 1;
        double bound = sqrt(6.0 / (t[i].shape[1] * rf + t[i].shape[0] * rf));
        double nn = (double)t[i].count;
        assert_true(maxabs <= bound * (1 + 1e-6));
        assert_true(maxabs > bound * 0.99); /* the whole range is used */
        /* U(-a, a): mean 0, variance a^2 / 3 (loose: 1280 samples for fc2) */
        assert_true(fabs(sum / nn) < 0.1 * bound);
        assert_true(fabs(sumsq / nn / (bound * bound / 3) - 1) < 0.1);
    }
    free(p), free(p2);
}

static void test_golden_stamp(void **state)
{
    (void)state;
    /* the generator's constants are the ones this test rebuilds */
    assert_string_equal(gmeta("generator"), "tools/golden/gen_net_golden.py");
    assert_int_equal(atoi(gmeta("seed")), SEED);
    assert_int_equal(atoi(gmeta("stream")), STREAM);
    assert_true(strtoul(gmeta("salt2"), NULL, 10) == SALT2);
    assert_int_equal(atoi(gmeta("batch")), BATCH);
    assert_true((float)atof(gmeta("gamma")) == GAMMA);
    assert_true((float)atof(gmeta("max_norm")) == MAX_NORM);
    assert_true((float)atof(gmeta("lr")) == tq_adam_default_config().lr);
    assert_int_equal(atoi(gmeta("fc1_stride")), FC1_STRIDE);
    assert_int_equal(atoi(gmeta("version")), 2); /* has the exact Adam vectors */
    assert_true(strlen(gmeta("torch")) > 0);
}

static void test_golden_forward_backward(void **state)
{
    (void)state;
    fixture *f = fixture_new();
    /* target network on s', TD targets */
    assert_int_equal(tq_net_forward_f32(f->q_next, f->ws, f->tparams, f->s2, BATCH), TQ_OK);
    expect_close("q_next", f->q_next, garray("q_next", BATCH * 5), BATCH * 5);
    tq_td_target_f32(f->y, f->q_next, f->r, f->done, GAMMA, BATCH, 5);
    expect_close("target", f->y, garray("target", BATCH), BATCH);
    /* online network on s */
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, BATCH), TQ_OK);
    expect_close("q", f->q, garray("q", BATCH * 5), BATCH * 5);
    float loss;
    assert_int_equal(tq_td_loss_f32(&loss, f->dq, f->q, f->a, f->y, BATCH, 5, TQ_LOSS_HUBER, 1),
                     TQ_OK);
    expect_scalar("loss_huber", loss, gvalue("loss_huber"));
    expect_close("dq_huber", f->dq, garray("dq_huber", BATCH * 5), BATCH * 5);
    assert_int_equal(tq_td_loss_f32(&loss, f->dq, f->q, f->a, f->y, BATCH, 5, TQ_LOSS_MSE, 0),
                     TQ_OK);
    expect_scalar("loss_mse", loss, gvalue("loss_mse"));
    expect_close("dq_mse", f->dq, garray("dq_mse", BATCH * 5), BATCH * 5);
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, f->dq, BATCH), TQ_OK);
    expect_block("grad.", f->grads);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        char name[64];
        snprintf(name, sizeof name, "gradnorm.%s", t[i].name);
        expect_scalar(name, tq_grad_norm_f32(f->grads + t[i].offset, t[i].count), gvalue(name));
    }
    fixture_free(f);
}

static void test_golden_adam(void **state)
{
    (void)state;
    fixture *f = fixture_new();
    tq_adam_config cfg = tq_adam_default_config();
    uint32_t step = 0;
    assert_int_equal(tq_net_forward_f32(f->q_next, f->ws, f->tparams, f->s2, BATCH), TQ_OK);
    tq_td_target_f32(f->y, f->q_next, f->r, f->done, GAMMA, BATCH, 5);
    for (int k = 1; k <= 3; k++) {
        float loss;
        char name[32];
        assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, BATCH), TQ_OK);
        assert_int_equal(
            tq_td_loss_f32(&loss, f->dq, f->q, f->a, f->y, BATCH, 5, TQ_LOSS_MSE, 0), TQ_OK);
        snprintf(name, sizeof name, "adam%d.loss", k);
        expect_scalar(name, loss, gvalue(name));
        assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, f->dq, BATCH),
                         TQ_OK);
        float norm = tq_clip_grad_norm_f32(f->grads, TQ_NET_N_PARAMS, MAX_NORM);
        snprintf(name, sizeof name, "adam%d.gradnorm", k);
        expect_scalar(name, norm, gvalue(name));
        assert_int_equal(tq_adam_step_f32(f->params, f->m, f->v, &step, f->grads,
                                          TQ_NET_N_PARAMS, &cfg), TQ_OK);
    }
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, BATCH), TQ_OK);
    expect_close("adam3.q", f->q, garray("adam3.q", BATCH * 5), BATCH * 5);
    /* End to end: parameter changes (Adam alone, per element: test_golden_adam_exact). Each
     * Adam update is about lr in size whatever the gradient's size (it is scale-free), so an
     * element whose gradient is tiny compared with its tensor's scale inherits the relative
     * rounding error of that gradient in full. Hence:
     *   at least 99.5% of the changes within 1e-4 * (3 lr), 3 lr being the largest change,
     *   every change within 0.1 * (3 lr)  (the odd element with a near-zero gradient).
     * Observed: 24678 of 24755 within 1e-4, max 0.043 (torch 2.15, this generator). */
    float *delta = f->grads;
    for (size_t i = 0; i < TQ_NET_N_PARAMS; i++)
        delta[i] = f->params[i] - f->params0[i];
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    double worst = 0;
    size_t within = 0, compared = 0;
    for (size_t i = 0; i < nt; i++) {
        char name[64];
        snprintf(name, sizeof name, "adam3.delta.%s", t[i].name);
        int stride = strcmp(t[i].name, "fc1.weight") == 0 ? FC1_STRIDE : 1;
        size_t count = (t[i].count + stride - 1) / stride;
        const float *want = garray(name, count);
        for (size_t j = 0; j < count; j++) {
            double e = fabs((double)delta[t[i].offset + j * stride] - want[j]) /
                       (3.0 * cfg.lr);
            worst = fmax(worst, e);
            within += e <= TOL;
            compared++;
        }
    }
    print_message("adam3 deltas: %zu of %zu within %g of 3 lr, max %.3g\n", within, compared,
                  TOL, worst);
    assert_true(within >= compared - compared / 200);
    assert_true(worst <= 0.1);
    fixture_free(f);
}

/* Adam alone, per element. PyTorch's Adam consumed, at each of the three steps of the end-to-end
 * test, the clipped gradients the generator stored for a subset of elements (all of the small
 * tensors, every 4th/8th/244th element of conv1/conv2/fc1.weight and the 32 of each with the
 * smallest nonzero gradient at any step); it also stored each step's update before it was
 * rounded into the parameter. Feeding those gradients to tq_adam_step_f32 (on small arrays of
 * just those elements: Adam is element-wise, and the step counter runs 1, 2, 3 as in the
 * network) must give, for every element and step,
 *   the update u (kernel run on parameters zeroed before each step, so it returns u itself):
 *       |u - u_torch| <= ADAM_TOL * max(scale, ADAM_UPD_FLOOR),
 *       scale = lr / bc1 * (beta1 |m_prev| + (1 - beta1) |g|) / (sqrt(v / bc2) + eps),
 *   i.e. relative to the update's own size, taken as the sizes of the two terms of
 *   m = beta1 m_prev + (1 - beta1) g (the scale is |u| whenever they have the same sign; where
 *   they cancel, rounding of order ulp(terms) is all that is left and |u| would overstate it);
 *   the parameter p (kernel run on PyTorch's initial values, chained over the three steps):
 *       |p - p_torch| <= ADAM_TOL * max(|p_torch|, ADAM_P_FLOOR),
 *   relative to its own magnitude because it is rounded to float there (one ulp of a 0.25
 *   bias is 3e-4 of an update); the floor lr covers parameters that start at zero.
 * With exact inputs the one systematic difference is that tinyq forms 1 - beta and the bias
 * corrections in float from 0.9f / 0.999f, PyTorch in double from 0.9 / 0.999 (1 - 0.999f is
 * 1.3e-5 below 0.001 relatively; in v and in bc2 it mostly cancels). ADAM_UPD_FLOOR only
 * guards 0 / 0 (g and m_prev both zero).
 * Observed (torch 2.15, generator version 2): 19359 element-steps, update at most 3.7e-6 of
 * its scale (5.5e-4 of |u| itself, at a cancelling m), parameter at most 3.9e-6. */
#define ADAM_TOL 2e-5
#define ADAM_UPD_FLOOR 1e-30
#define ADAM_P_FLOOR 1e-4

static void test_golden_adam_exact(void **state)
{
    (void)state;
    tq_adam_config cfg = tq_adam_default_config();
    float *p0 = alloc_f(TQ_NET_N_PARAMS);
    golden_params(p0);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    double worst_u = 0, worst_p = 0, worst_u_self = 0;
    size_t compared = 0, shown = 0;
    for (size_t i = 0; i < nt; i++) {
        char name[64];
        size_t n = 0;
        snprintf(name, sizeof name, "adam.idx.%s", t[i].name);
        for (int e = 0; e < G.n_arrays; e++)
            if (strcmp(G.array_name[e], name) == 0)
                n = G.array_count[e];
        assert_true(n > 0);
        const float *idx = garray(name, n);
        snprintf(name, sizeof name, "adam.p0.%s", t[i].name);
        const float *want_p0 = garray(name, n);
        float *p = alloc_f(n), *pt = alloc_f(n), *u = alloc_f(n);
        float *mp = alloc_f(n), *vp = alloc_f(n); /* state of the parameter run */
        float *mu = alloc_f(n), *vu = alloc_f(n); /* state of the update run (the same) */
        float *m = alloc_f(n);
        double *scale = calloc(n, sizeof *scale);
        assert_non_null(scale);
        for (size_t j = 0; j < n; j++) {
            size_t k = (size_t)idx[j];
            assert_true((float)k == idx[j] && k < t[i].count);
            p[j] = p0[t[i].offset + k];
            pt[j] = want_p0[j];
        }
        /* the generator's initial values are the ones tinyq rebuilds, bit for bit */
        assert_memory_equal(p, pt, n * sizeof(float));
        uint32_t step = 0, step_u = 0;
        for (int s = 1; s <= 3; s++) {
            snprintf(name, sizeof name, "adam%d.grad.%s", s, t[i].name);
            const float *g = garray(name, n);
            snprintf(name, sizeof name, "adam%d.upd.%s", s, t[i].name);
            const float *want_u = garray(name, n);
            memset(u, 0, n * sizeof(float));
            memcpy(m, mu, n * sizeof(float)); /* m before the step, for the scale */
            assert_int_equal(tq_adam_step_f32(u, mu, vu, &step_u, g, n, &cfg), TQ_OK);
            const double bc1 = 1 - pow(cfg.beta1, s), bc2 = 1 - pow(cfg.beta2, s);
            for (size_t j = 0; j < n; j++)
                scale[j] = cfg.lr / bc1 *
                           (cfg.beta1 * fabs((double)m[j]) + (1 - cfg.beta1) * fabs((double)g[j])) /
                           (sqrt(vu[j] / bc2) + cfg.eps);
            assert_int_equal(tq_adam_step_f32(p, mp, vp, &step, g, n, &cfg), TQ_OK);
            for (size_t j = 0; j < n; j++) {
                pt[j] += want_u[j]; /* PyTorch's parameter after the step (generator-checked) */
                double eu = fabs((double)u[j] - want_u[j]) / fmax(scale[j], ADAM_UPD_FLOOR);
                worst_u_self = fmax(worst_u_self, fabs((double)u[j] - want_u[j]) /
                                                      fmax(fabs((double)want_u[j]), 1e-30));
                double ep = fabs((double)p[j] - pt[j]) / fmax(fabs((double)pt[j]), ADAM_P_FLOOR);
                if ((!(eu <= ADAM_TOL) || !(ep <= ADAM_TOL)) && ++shown <= 10)
                    print_error("%s[%zu] step %d: update %.9g want %.9g, param %.9g want %.9g "
                                "(grad %.9g)\n", t[i].name, (size_t)idx[j], s, u[j], want_u[j],
                                p[j], pt[j], g[j]);
                worst_u = fmax(worst_u, eu), worst_p = fmax(worst_p, ep);
                compared++;
            }
        }
        free(p), free(pt), free(u), free(m), free(mp), free(vp), free(mu), free(vu), free(scale);
    }
    print_message("adam exact: %zu element-steps, max error update %.3g of its scale (%.3g of "
                  "|u|), param %.3g (tolerance %g)\n",
                  compared, worst_u, worst_u_self, worst_p, ADAM_TOL);
    assert_true(worst_u <= ADAM_TOL);
    assert_true(worst_p <= ADAM_TOL);
    free(p0);
}

static void test_infer_matches_batch(void **state)
{
    (void)state;
    fixture *f = fixture_new();
    float *infer_ws = alloc_f(tq_net_infer_ws_size_f32());
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, 7), TQ_OK);
    for (int i = 0; i < 7; i++) {
        float q1[5];
        assert_int_equal(tq_net_infer_f32(q1, infer_ws, f->params, f->s + (size_t)i * TQ_NET_IN_SIZE),
                         TQ_OK);
        assert_true(tqt_max_err_vs_scale(q1, f->q + i * 5, 5) < 1e-5);
    }
    /* a batch of 1 through the batch path gives the same too */
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s + 3 * TQ_NET_IN_SIZE, 1),
                     TQ_OK);
    float q1[5];
    assert_int_equal(tq_net_infer_f32(q1, infer_ws, f->params, f->s + 3 * TQ_NET_IN_SIZE), TQ_OK);
    assert_true(tqt_max_err_vs_scale(q1, f->q, 5) < 1e-5);
    free(infer_ws);
    fixture_free(f);
}

/* The backward refuses activations that are not its forward's: a target-network forward in
 * the same workspace, another input or batch size, or a second backward (issue 13). */
static void test_backward_needs_its_forward(void **state)
{
    (void)state;
    fixture *f = fixture_new();
    float dq[2 * 5] = {0.5f, -1.0f, 0.25f, 0.0f, 2.0f, 1.0f, 0.0f, -0.5f, 0.0f, 0.125f};
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, dq, 2), TQ_ERR_STATE);
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, 2), TQ_OK);
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->tparams, f->s2, 2), TQ_OK); /* target */
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, dq, 2), TQ_ERR_STATE);
    assert_int_equal(tq_net_forward_f32(f->q, f->ws, f->params, f->s, 2), TQ_OK);
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s2, dq, 2), TQ_ERR_STATE);
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, dq, 1), TQ_ERR_STATE);
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, dq, 2), TQ_OK);
    assert_int_equal(tq_net_backward_f32(f->grads, f->ws, f->params, f->s, dq, 2), TQ_ERR_STATE);
    fixture_free(f);
}

/* tq_net_forward2_ex_f32: the bits of the two forwards one after the other, serial and on
 * two tasks (reverse order, fast kernels), the online workspace ready for its backward; one
 * workspace for both refused */
static void test_forward2_same_bits(void **state)
{
    (void)state;
    fixture *f = fixture_new();
    const size_t wsn = tq_net_train_ws_size_f32();
    float *ws_t = alloc_f(wsn), *ws2 = alloc_f(wsn), *ws2_t = alloc_f(wsn);
    float qa[BATCH * 5], qb[BATCH * 5];
    int calls = 0;
    tq_exec two;
    assert_int_equal(tq_exec_init(&two, TQ_KERNELS_FAST, 2, tqt_reverse_for, &calls), TQ_OK);
    const tq_exec *execs[2] = {NULL, &two};
    for (int k = 0; k < 2; k++) {
        const tq_exec *ex = execs[k];
        assert_int_equal(tq_net_forward_ex_f32(f->q_next, ws_t, f->tparams, f->s2, 3, ex), TQ_OK);
        assert_int_equal(tq_net_forward_ex_f32(f->q, f->ws, f->params, f->s, 3, ex), TQ_OK);
        calls = 0;
        assert_int_equal(tq_net_forward2_ex_f32(qa, ws2_t, f->tparams, f->s2, qb, ws2, f->params,
                                                f->s, 3, ex),
                         TQ_OK);
        assert_int_equal(calls, k); /* one parallel-for with two threads, none serial */
        assert_memory_equal(qa, f->q_next, 3 * 5 * sizeof(float));
        assert_memory_equal(qb, f->q, 3 * 5 * sizeof(float));
        assert_int_equal(tq_net_backward_ex_f32(f->grads, ws2, f->params, f->s, f->dq, 3, ex),
                         TQ_OK);
    }
    assert_int_equal(tq_net_forward2_ex_f32(qa, ws2, f->tparams, f->s2, qb, ws2, f->params, f->s,
                                            3, &two),
                     TQ_ERR_ARG);
    free(ws_t), free(ws2), free(ws2_t);
    fixture_free(f);
}

static void test_argument_errors(void **state)
{
    (void)state;
    float q[5], dummy[8] = {0};
    assert_int_equal(tq_net_forward_f32(q, dummy, dummy, dummy, 0), TQ_ERR_ARG);
    assert_int_equal(tq_net_forward_f32(q, dummy, dummy, dummy, TQ_MAX_BATCH + 1), TQ_ERR_ARG);
    assert_int_equal(tq_net_forward_f32(NULL, dummy, dummy, dummy, 1), TQ_ERR_ARG);
    assert_int_equal(tq_net_backward_f32(dummy, dummy, dummy, dummy, dummy, 0), TQ_ERR_ARG);
    assert_int_equal(tq_net_backward_f32(dummy, dummy, dummy, dummy, NULL, 1), TQ_ERR_ARG);
    assert_int_equal(tq_net_infer_f32(q, NULL, dummy, dummy), TQ_ERR_ARG);
}

/* The memory map of the reference network at TQ_MAX_BATCH = 32. A change here is a change in
 * the footprint: update the numbers (and the README) deliberately. */
/* The tensor table and the block agree: each count is its shape's product and the tensors
 * tile the block in order, without gap or overlap. */
static void test_tensor_table_tiles_block(void **state)
{
    (void)state;
    size_t nt, next = 0;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    assert_int_equal(nt, TQ_NET_N_TENSORS);
    for (size_t i = 0; i < nt; i++) {
        size_t prod = 1;
        for (int d = 0; d < t[i].ndim; d++)
            prod *= (size_t)t[i].shape[d];
        assert_int_equal(t[i].count, prod);
        assert_int_equal(t[i].offset, next);
        next += t[i].count;
    }
    assert_int_equal(next, TQ_NET_N_PARAMS);
}

static void test_memory_map_pinned(void **state)
{
    (void)state;
    tq_net_mem_map m;
    tq_net_mem_map_get(&m);
    assert_int_equal(m.max_batch, 32);
    assert_int_equal(m.params, 2709716);
    assert_int_equal(m.grads, 2709716);
    assert_int_equal(m.adam, 5419432);
    assert_int_equal(m.activations, 1183744);
    assert_int_equal(m.scratch, 2100768); /* incl. the 32-byte stamp; per-task conv slots */
    assert_int_equal(m.infer_activations, 36992);
    assert_int_equal(m.infer_scratch, 45056);
    assert_int_equal(tq_net_train_ws_size_f32() * 4, m.activations + m.scratch);
    assert_int_equal(tq_net_infer_ws_size_f32() * 4, m.infer_activations + m.infer_scratch);
}


/* ---- fast kernels ----------------------------------------------------------------------- */

typedef struct fast_run {
    float q_next[BATCH * 5], q[BATCH * 5], q1[5];
    float *grads;
} fast_run;

/* the golden step (target forward, online forward, MSE loss, backward) and one batch-1
 * forward with ex, each result against PyTorch's golden vectors */
static void golden_step_ex(fixture *f, fast_run *r, const tq_exec *ex, float *infer_ws)
{
    assert_int_equal(tq_net_forward_ex_f32(r->q_next, f->ws, f->tparams, f->s2, BATCH, ex), TQ_OK);
    expect_close("q_next", r->q_next, garray("q_next", BATCH * 5), BATCH * 5);
    tq_td_target_f32(f->y, r->q_next, f->r, f->done, GAMMA, BATCH, 5);
    assert_int_equal(tq_net_forward_ex_f32(r->q, f->ws, f->params, f->s, BATCH, ex), TQ_OK);
    expect_close("q", r->q, garray("q", BATCH * 5), BATCH * 5);
    float loss;
    assert_int_equal(tq_td_loss_f32(&loss, f->dq, r->q, f->a, f->y, BATCH, 5, TQ_LOSS_MSE, 0),
                     TQ_OK);
    expect_scalar("loss_mse", loss, gvalue("loss_mse"));
    assert_int_equal(tq_net_backward_ex_f32(r->grads, f->ws, f->params, f->s, f->dq, BATCH, ex),
                     TQ_OK);
    expect_block("grad.", r->grads);
    assert_int_equal(tq_net_infer_ex_f32(r->q1, infer_ws, f->params, f->s + 2 * TQ_NET_IN_SIZE,
                                         ex),
                     TQ_OK);
    assert_true(tqt_max_err_vs_scale(r->q1, r->q + 2 * 5, 5) < 1e-5);
}

static int runs_equal(const fast_run *a, const fast_run *b)
{
    return memcmp(a->q_next, b->q_next, sizeof a->q_next) == 0 &&
           memcmp(a->q, b->q, sizeof a->q) == 0 && memcmp(a->q1, b->q1, sizeof a->q1) == 0 &&
           memcmp(a->grads, b->grads, TQ_NET_N_PARAMS * sizeof(float)) == 0;
}

/* Every fast path this CPU runs (AVX2 and AVX-512, each forced explicitly), serial and split
 * into 3 tasks: Q-values, loss and every gradient within the golden tolerance of PyTorch (the
 * reference kernels' own test), and bit-identical across thread counts and between the two
 * instruction sets (the fixed summation order of exec.h). */
static void test_fast_kernels_golden_and_deterministic(void **state)
{
    (void)state;
    const int best = tq_exec_detect_isa();
    if (best < TQ_ISA_AVX2) {
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    }
    fixture *f = fixture_new();
    float *infer_ws = alloc_f(tq_net_infer_ws_size_f32());
    fast_run *runs = calloc(4, sizeof *runs);
    assert_non_null(runs);
    int nruns = 0, calls = 0;
    for (int isa = TQ_ISA_AVX2; isa <= best; isa++)
        for (int threads = 1; threads <= 3; threads += 2) {
            tq_exec ex;
            assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for, &calls),
                             TQ_OK);
            ex.isa = isa;
            fast_run *r = &runs[nruns++];
            r->grads = alloc_f(TQ_NET_N_PARAMS);
            golden_step_ex(f, r, &ex, infer_ws);
            if (!runs_equal(r, &runs[0]))
                print_error("%s with %d threads differs from avx2 serial\n",
                            tq_exec_isa_name(isa), threads);
            assert_true(runs_equal(r, &runs[0]));
        }
    assert_true(calls > 0); /* the 3-task runs went through the parallel-for */
    /* and the fast kernels are not the reference ones: the bits differ somewhere */
    fast_run ref;
    ref.grads = alloc_f(TQ_NET_N_PARAMS);
    golden_step_ex(f, &ref, NULL, infer_ws);
    assert_false(runs_equal(&ref, &runs[0]));
    free(ref.grads);
    for (int i = 0; i < nruns; i++)
        free(runs[i].grads);
    free(runs), free(infer_ws);
    fixture_free(f);
}

static int setup(void **state)
{
    (void)state;
    return golden_load();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_xavier),
        cmocka_unit_test(test_golden_stamp),
        cmocka_unit_test(test_golden_forward_backward),
        cmocka_unit_test(test_golden_adam),
        cmocka_unit_test(test_golden_adam_exact),
        cmocka_unit_test(test_infer_matches_batch),
        cmocka_unit_test(test_fast_kernels_golden_and_deterministic),
        cmocka_unit_test(test_backward_needs_its_forward),
        cmocka_unit_test(test_forward2_same_bits),
        cmocka_unit_test(test_argument_errors),
        cmocka_unit_test(test_tensor_table_tiles_block),
        cmocka_unit_test(test_memory_map_pinned),
    };
    return cmocka_run_group_tests_name("net", tests, setup, NULL);
}
