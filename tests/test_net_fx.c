/* tinyq tests — the fx network (net_fx.h) against the float32 network on the golden inputs
 * (tools/tinyq/net_golden.h: the parameters and observation batches of tests/data/net_golden.*,
 * for which test_net.c checks the f32 network against PyTorch).
 *
 * Each fx result is compared with the f32 network run on the SAME values: the fx parameters
 * and inputs converted to float exactly. The difference then is the fx arithmetic alone
 * (requantizing each activation and gradient tensor to 15 bits, rounding d, dq); the
 * quantization of the f32 parameters themselves (14 bits) is measured by `tinyq bench fx`.
 * Tolerances are per tensor, relative to the f32 tensor's max |value| (as test_net.c), and
 * derived at each test. Also: integer init, the input conversion, batch-1 = batch, the stamp,
 * argument errors, the pinned workspace sizes, and a few learn steps reducing the loss like
 * f32's. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/act.h"
#include "tinyq/adam.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"
#include "tinyq/net_fx.h"
#include "../tools/tinyq/net_golden.h"
#include "util/nn_check.h"

#define B TQ_GOLDEN_BATCH
#define NP TQ_NET_N_PARAMS
#define OFF_TEST 5000 /* an element of conv2.weight */

static void *xcalloc(size_t n, size_t s)
{
    void *p = calloc(n ? n : 1, s);
    assert_non_null(p);
    return p;
}

typedef struct fx_fixture {
    float *pf;  /* golden parameters, f32 */
    float *pd;  /* the fx parameters as floats */
    int16_t *p; /* fx parameters */
    tq_net_fx_scales sc;
    float *s, *s2, *sd, *s2d; /* golden inputs and their fx values as floats */
    int16_t *x, *x2;
    int e_x, e_x2;
    void *ws;
    float *wsf;
} fx_fixture;

static fx_fixture *fixture_new(void)
{
    fx_fixture *f = xcalloc(1, sizeof *f);
    f->pf = xcalloc(NP, 4), f->pd = xcalloc(NP, 4), f->p = xcalloc(NP, 2);
    tq_golden_params(f->pf);
    assert_int_equal(tq_net_fx_from_f32(f->p, &f->sc, f->pf), TQ_OK);
    tq_net_fx_to_f32(f->pd, f->p, &f->sc);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) { /* 14 bits per tensor, within 1/2 unit */
        int32_t mx = tq_fx_maxabs16(f->p + t[i].offset, t[i].count);
        assert_true(mx >= 8192 && mx < 16384);
        for (size_t j = t[i].offset; j < t[i].offset + t[i].count; j++)
            assert_true(fabs((double)f->pd[j] - f->pf[j]) <= ldexp(0.5, f->sc.e[i]));
    }
    /* a non-finite parameter is refused */
    float keep = f->pf[OFF_TEST];
    f->pf[OFF_TEST] = NAN;
    tq_net_fx_scales junk;
    int16_t *tmp = xcalloc(NP, 2);
    assert_int_equal(tq_net_fx_from_f32(tmp, &junk, f->pf), TQ_ERR_RANGE);
    f->pf[OFF_TEST] = keep;
    free(tmp);
    const size_t nx = (size_t)B * TQ_NET_IN_SIZE;
    f->s = xcalloc(nx, 4), f->s2 = xcalloc(nx, 4), f->sd = xcalloc(nx, 4), f->s2d = xcalloc(nx, 4);
    f->x = xcalloc(nx, 2), f->x2 = xcalloc(nx, 2);
    tq_golden_input(f->s, 0);
    tq_golden_input(f->s2, TQ_GOLDEN_SALT2);
    assert_int_equal(tq_fx16_from_f32(f->x, &f->e_x, f->s, nx, 15), TQ_OK);
    assert_int_equal(tq_fx16_from_f32(f->x2, &f->e_x2, f->s2, nx, 15), TQ_OK);
    tq_fx16_to_f32(f->sd, f->x, nx, f->e_x);
    tq_fx16_to_f32(f->s2d, f->x2, nx, f->e_x2);
    f->ws = xcalloc(tq_net_train_ws_size_fx(), 1);
    f->wsf = xcalloc(tq_net_train_ws_size_f32(), 4);
    return f;
}

static void fixture_free(fx_fixture *f)
{
    free(f->pf), free(f->pd), free(f->p), free(f->s), free(f->s2), free(f->sd), free(f->s2d);
    free(f->x), free(f->x2), free(f->ws), free(f->wsf), free(f);
}

static double err16(const int16_t *q, int e, const float *want, size_t n)
{
    float *g = xcalloc(n, 4);
    tq_fx16_to_f32(g, q, n, e);
    double err = tqt_max_err_vs_scale(g, want, n);
    free(g);
    return err;
}

static void expect16(const char *what, const int16_t *q, int e, const float *want, size_t n,
                     double tol)
{
    double err = err16(q, e, want, n);
    print_message("%-14s error %.3g of scale (tolerance %g)\n", what, err, tol);
    assert_true(err <= tol);
}

/* the f32 network layer by layer on the same kernels tq_net_forward_f32 uses */
static void f32_layers(float *h1, float *h2, float *h3, float *q, const float *p,
                       const float *x, int n)
{
    static const tq_conv_shape c1 = {4, 84, 84, 16, 8, 4, 0}, c2 = {16, 20, 20, 32, 4, 2, 0};
    size_t ns = tq_conv_scratch_size_f32(&c1);
    size_t s2 = tq_conv_scratch_size_f32(&c2), s3 = tq_dense_scratch_size_f32(n, 2592, 256);
    ns = ns > s2 ? ns : s2;
    ns = ns > s3 ? ns : s3;
    float *scr = xcalloc(ns + tq_dense_scratch_size_f32(n, 256, 5), 4);
    const size_t nt = 8;
    size_t off[8];
    const tq_net_tensor *t = tq_net_tensors(NULL);
    for (size_t i = 0; i < nt; i++)
        off[i] = t[i].offset;
    tq_conv_forward_f32(h1, scr, x, p + off[0], p + off[1], n, &c1);
    tq_relu_forward_f32(h1, h1, (size_t)n * TQ_NET_H1_SIZE);
    tq_conv_forward_f32(h2, scr, h1, p + off[2], p + off[3], n, &c2);
    tq_relu_forward_f32(h2, h2, (size_t)n * TQ_NET_H2_SIZE);
    tq_dense_forward_f32(h3, scr, h2, p + off[4], p + off[5], n, 2592, 256);
    tq_relu_forward_f32(h3, h3, (size_t)n * 256);
    tq_dense_forward_f32(q, scr, h3, p + off[6], p + off[7], n, 256, 5);
    free(scr);
}

static void test_obs_from_u8(void **state)
{
    (void)state;
    uint8_t g[256];
    float f[256];
    int16_t a[256], b[256];
    for (int i = 0; i < 256; i++)
        g[i] = (uint8_t)i, f[i] = (float)i / 255.0f;
    tq_net_fx_obs_from_u8(a, g, 256);
    int e;
    assert_int_equal(tq_fx16_from_f32(b, &e, f, 256, 15), TQ_OK);
    assert_int_equal(e, TQ_NET_FX_OBS_EXP);
    assert_memory_equal(a, b, sizeof a); /* integer conversion = float conversion */
    for (int i = 0; i < 256; i++)
        assert_true(fabs(ldexp(a[i], TQ_NET_FX_OBS_EXP) - i / 255.0) <= ldexp(1.0, -15));
}

static void test_init_fx(void **state)
{
    (void)state;
    int16_t *p = xcalloc(NP, 2), *p2 = xcalloc(NP, 2);
    tq_net_fx_scales s, s2;
    tq_rng r;
    tq_rng_seed(&r, 99, 1);
    tq_net_init_fx(p, &s, &r);
    tq_rng_seed(&r, 99, 1);
    tq_net_init_fx(p2, &s2, &r);
    assert_memory_equal(p, p2, NP * 2);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        const int16_t *w = p + t[i].offset;
        int32_t mx = tq_fx_maxabs16(w, t[i].count);
        if (t[i].ndim == 1) {
            assert_int_equal(mx, 0);
            continue;
        }
        int rf = t[i].ndim == 4 ? t[i].shape[2] * t[i].shape[3] : 1;
        double bound = sqrt(6.0 / (t[i].shape[1] * rf + t[i].shape[0] * rf));
        double maxv = ldexp(mx, s.e[i]);
        /* L = floor(a 2^28) >> sh: within 2^-13 below a; the whole range used */
        assert_true(maxv <= bound && maxv >= bound * (1 - 2e-4) * 0.99);
        assert_true(mx >= 8192 && mx < 16384);
        double sum = 0, sumsq = 0;
        for (size_t j = 0; j < t[i].count; j++) {
            double v = ldexp(w[j], s.e[i]);
            sum += v, sumsq += v * v;
        }
        assert_true(fabs(sum / t[i].count) < 0.1 * bound);
        assert_true(fabs(sumsq / t[i].count / (bound * bound / 3) - 1) < 0.1);
    }
    free(p), free(p2);
}

/* Forward. conv1 is exact on its inputs, so h1 differs from f32 only by its one rounding to
 * 15 bits: at most 1/2 unit, or 1 unit for a positive value kept at 1 so the ReLU mask stays
 * exact (net_fx.c), and the max is >= 2^14 units: 2^-14 = 6.1e-5 of scale (+f32's own
 * ~1e-6). Every later layer adds its own rounding to the upstream error carried through W,
 * which on these inputs adds up to ~1e-4 (measured: printed). Tolerances: h1 6.2e-5; h2, h3
 * and q 3e-4 (5 units' worth, about 2x the measured). */
static void test_forward_vs_f32(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    float *h1 = xcalloc((size_t)B * TQ_NET_H1_SIZE, 4), *h2 = xcalloc((size_t)B * 2592, 4);
    float *h3 = xcalloc((size_t)B * 256, 4), qf[B * 5];
    int16_t q[B * 5];
    int e_q;
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, B), TQ_OK);
    f32_layers(h1, h2, h3, qf, f->pd, f->sd, B);
    tq_net_fx_acts a;
    assert_int_equal(tq_net_fx_activations(&a, f->ws), TQ_OK);
    assert_int_equal(a.n, B);
    expect16("h1", a.h1, a.e_h1, h1, (size_t)B * TQ_NET_H1_SIZE, 6.2e-5);
    expect16("h2", a.h2, a.e_h2, h2, (size_t)B * 2592, 3e-4);
    expect16("h3", a.h3, a.e_h3, h3, (size_t)B * 256, 3e-4);
    expect16("q", q, e_q, qf, B * 5, 3e-4);
    /* the f32 network itself gives the same q as the layer-by-layer helper */
    float q2[B * 5];
    assert_int_equal(tq_net_forward_f32(q2, f->wsf, f->pd, f->sd, B), TQ_OK);
    assert_true(tqt_max_err_vs_scale(q2, qf, B * 5) < 1e-6);
    free(h1), free(h2), free(h3);
    fixture_free(f);
}

/* Backward, from the same dq (the fx dq of the MSE loss, as floats, fed to f32). Each
 * gradient is built from activations and upstream gradients that each carry ~2^-15 of
 * rounding, and is rounded once itself. Measured below 1e-4 of scale for every tensor but the
 * biases of conv1 (sums of many terms of both signs, so small against the terms and more
 * sensitive to relative errors of dz). Tolerance 5e-4 of scale per tensor, which still
 * catches any indexing or exponent mistake (those are O(1)). */
static void test_backward_vs_f32(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    int16_t qn[B * 5], q[B * 5], y[B], r[B], dq[B * 5];
    int e_qn, e_q, e_y, e_dq, e_l;
    uint8_t act[B], done[B];
    float rf[B];
    for (int i = 0; i < B; i++) {
        act[i] = (uint8_t)((3 * i + 1) % 5);
        rf[i] = (float)(i % 7 - 3) * 0.25f;
        done[i] = i % 8 == 7;
    }
    int e_r;
    assert_int_equal(tq_fx16_from_f32(r, &e_r, rf, B, 15), TQ_OK);
    assert_int_equal(tq_net_forward_fx(qn, &e_qn, f->ws, f->p, &f->sc, f->x2, f->e_x2, B), TQ_OK);
    assert_int_equal(tq_td_target_fx(y, &e_y, qn, e_qn, r, e_r, done, 1063004406u, B, 5), TQ_OK);
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, B), TQ_OK);
    int32_t loss;
    assert_int_equal(tq_td_loss_fx(&loss, &e_l, dq, &e_dq, q, e_q, act, y, e_y, B, 5,
                                   TQ_LOSS_MSE, 0), TQ_OK);
    int16_t *g = xcalloc(NP, 2);
    tq_net_fx_scales gs;
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, e_dq, B), TQ_OK);
    /* f32 on the same values */
    float dqf[B * 5], qf[B * 5], *gf = xcalloc(NP, 4);
    tq_fx16_to_f32(dqf, dq, B * 5, e_dq);
    assert_int_equal(tq_net_forward_f32(qf, f->wsf, f->pd, f->sd, B), TQ_OK);
    assert_int_equal(tq_net_backward_f32(gf, f->wsf, f->pd, f->sd, dqf, B), TQ_OK);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    int bad = 0;
    for (size_t i = 0; i < nt; i++) {
        double err = err16(g + t[i].offset, gs.e[i], gf + t[i].offset, t[i].count);
        print_message("grad %-14s error %.3g of scale (tolerance %g)\n", t[i].name, err, 5e-4);
        bad += !(err <= 5e-4);
    }
    assert_int_equal(bad, 0);
    /* the backward used the activations up */
    tq_net_fx_acts a;
    assert_int_equal(tq_net_fx_activations(&a, f->ws), TQ_ERR_STATE);
    free(g), free(gf);
    fixture_free(f);
}

static void test_infer_matches_batch1(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    void *iws = xcalloc(tq_net_infer_ws_size_fx(), 1);
    for (int i = 0; i < 3; i++) {
        int16_t q1[5], qb[5];
        int e1, eb;
        const int16_t *xi = f->x + (size_t)(5 * i) * TQ_NET_IN_SIZE;
        assert_int_equal(tq_net_infer_fx(q1, &e1, iws, f->p, &f->sc, xi, f->e_x), TQ_OK);
        assert_int_equal(tq_net_forward_fx(qb, &eb, f->ws, f->p, &f->sc, xi, f->e_x, 1), TQ_OK);
        assert_int_equal(e1, eb);
        assert_memory_equal(q1, qb, sizeof q1);
    }
    /* the infer workspace cannot feed a backward */
    int16_t g[8] = {0}, dq[5] = {1, 0, 0, 0, 0};
    tq_net_fx_scales gs;
    assert_int_equal(tq_net_backward_fx(g, &gs, iws, f->p, &f->sc, f->x, dq, 0, 1), TQ_ERR_STATE);
    free(iws);
    fixture_free(f);
}

static void test_stamp_and_arguments(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    int16_t q[2 * 5], dq[2 * 5] = {100, 0, 0, 0, 0, 0, -50, 0, 0, 0};
    int e_q;
    int16_t *g = xcalloc(NP, 2);
    tq_net_fx_scales gs;
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, -10, 2),
                     TQ_ERR_STATE);
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 2), TQ_OK);
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x2, dq, -10, 2),
                     TQ_ERR_STATE);
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, -10, 1),
                     TQ_ERR_STATE);
    tq_net_fx_scales other = f->sc;
    other.e[3]++;
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &other, f->x, dq, -10, 2),
                     TQ_ERR_STATE);
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, -10, 2), TQ_OK);
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, -10, 2),
                     TQ_ERR_STATE);
    /* arguments */
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 0), TQ_ERR_ARG);
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x,
                                       TQ_MAX_BATCH + 1), TQ_ERR_ARG);
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, 500, 1), TQ_ERR_ARG);
    other = f->sc;
    other.e[0] = TQ_FX_EXP_MAX + 1;
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &other, f->x, f->e_x, 1), TQ_ERR_ARG);
    assert_int_equal(tq_net_forward_fx(NULL, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 1),
                     TQ_ERR_ARG);
    /* -32768 is outside fx16: refused in inputs, parameters and dq */
    int16_t keep = f->x[100];
    f->x[100] = INT16_MIN;
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 1), TQ_ERR_RANGE);
    f->x[100] = keep;
    keep = f->p[NP - 1];
    f->p[NP - 1] = INT16_MIN;
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 1), TQ_ERR_RANGE);
    f->p[NP - 1] = keep;
    assert_int_equal(tq_net_forward_fx(q, &e_q, f->ws, f->p, &f->sc, f->x, f->e_x, 2), TQ_OK);
    dq[3] = INT16_MIN;
    assert_int_equal(tq_net_backward_fx(g, &gs, f->ws, f->p, &f->sc, f->x, dq, -10, 2),
                     TQ_ERR_RANGE);
    free(g);
    fixture_free(f);
}

/* The workspaces of the fx plan at TQ_MAX_BATCH = 32, in bytes (net_fx.h gives the layout).
 * A change is a change of footprint: update deliberately (and the README). */
static void test_ws_sizes_pinned(void **state)
{
    (void)state;
    assert_int_equal(TQ_MAX_BATCH, 32);
    assert_int_equal(tq_net_train_ws_size_fx(), 2668672);
    assert_int_equal(tq_net_infer_ws_size_fx(), 274624);
}

/* Several learn steps on one fixed batch, fx (stochastic update rounding) and f32 from the
 * same parameters (the fx ones as floats) with the same hyper-parameters (MSE, gamma 0.99,
 * clip 10, Adam, lr 3e-4 so that 8 steps move the loss clearly). The loss must fall by more
 * than 10 % in both, and at every step fx's loss relative to its first must be within 2 % of
 * f32's (measured: within 0.2 %; fx's update differs from f32's by about one parameter unit
 * per step, ~1/50 of the update itself, of random sign). */
#define LEARN_N 8
#define LEARN_STEPS 8
static void test_learn_reduces_loss_like_f32(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    /* fx state */
    int16_t *tp = xcalloc(NP, 2), *g = xcalloc(NP, 2);
    int32_t *m = xcalloc(NP, 4), *rr = xcalloc(NP, 4);
    memcpy(tp, f->p, NP * 2);
    tq_net_fx_scales tsc = f->sc, gs;
    tq_net_fx_opt opt;
    tq_net_fx_opt_init(&opt, m, rr);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    cfg.adam.lr_q32 = 1288490u; /* 3e-4 */
    tq_rng rng;
    tq_rng_seed(&rng, 5, 5);
    /* f32 state */
    float *pf = f->pd, *tpf = xcalloc(NP, 4), *gf = xcalloc(NP, 4), *mf = xcalloc(NP, 4);
    float *vf = xcalloc(NP, 4), *wst = xcalloc(tq_net_train_ws_size_f32(), 4);
    memcpy(tpf, pf, NP * 4);
    tq_adam_config acfg = tq_adam_default_config();
    acfg.lr = (float)(1288490.0 / 4294967296.0);
    uint32_t step = 0;
    uint8_t act[LEARN_N], done[LEARN_N];
    float rf[LEARN_N];
    int16_t r[LEARN_N];
    for (int i = 0; i < LEARN_N; i++) {
        act[i] = (uint8_t)((3 * i + 1) % 5);
        rf[i] = (float)(i % 7 - 3) * 0.25f;
        done[i] = i % 8 == 7;
    }
    int e_r;
    assert_int_equal(tq_fx16_from_f32(r, &e_r, rf, LEARN_N, 15), TQ_OK);
    tq_fx16_to_f32(rf, r, LEARN_N, e_r);
    double l0_fx = 0, l0_f = 0;
    for (int k = 0; k < LEARN_STEPS; k++) {
        tq_net_fx_learn_stats st;
        assert_int_equal(tq_net_learn_fx(&st, f->p, &f->sc, &opt, g, &gs, f->ws, &rng, tp, &tsc,
                                         f->x, f->e_x, act, r, e_r, done, f->x2, LEARN_N, &cfg),
                         TQ_OK);
        /* f32 step */
        float qn[LEARN_N * 5], q[LEARN_N * 5], y[LEARN_N], dq[LEARN_N * 5], lf;
        assert_int_equal(tq_net_forward_f32(qn, wst, tpf, f->s2d, LEARN_N), TQ_OK);
        tq_td_target_f32(y, qn, rf, done, 0.99f, LEARN_N, 5);
        assert_int_equal(tq_net_forward_f32(q, f->wsf, pf, f->sd, LEARN_N), TQ_OK);
        assert_int_equal(tq_td_loss_f32(&lf, dq, q, act, y, LEARN_N, 5, TQ_LOSS_MSE, 0), TQ_OK);
        assert_int_equal(tq_net_backward_f32(gf, f->wsf, pf, f->sd, dq, LEARN_N), TQ_OK);
        float nf = tq_clip_grad_norm_f32(gf, NP, 10.0f);
        assert_int_equal(tq_adam_step_f32(pf, mf, vf, &step, gf, NP, &acfg), TQ_OK);
        const double lfx = ldexp(st.loss, st.e_loss), nfx = ldexp((double)st.grad_norm, st.e_grad_norm);
        if (k == 0) {
            l0_fx = lfx, l0_f = lf;
            print_message("first loss fx %.9g f32 %.9g, norm fx %.9g f32 %.9g\n", lfx, (double)lf, nfx, (double)nf);
            /* same parameters: the first loss and norm agree to the forward's tolerance */
            assert_true(fabs(lfx - lf) <= 1e-3 * lf);
            assert_true(fabs(nfx - nf) <= 2e-3 * nf);
        }
        print_message("step %d: loss fx %.6g f32 %.6g (ratio to step 0: %.4f / %.4f), "
                      "norm fx %.5g f32 %.5g\n", k, lfx, (double)lf, lfx / l0_fx, lf / l0_f,
                      nfx, (double)nf);
        assert_true(fabs(lfx / l0_fx - lf / l0_f) <= 0.02 * (lf / l0_f));
        if (k == LEARN_STEPS - 1) {
            assert_true(lf < 0.9 * l0_f); /* the problem does learn */
            assert_true(lfx < 0.9 * l0_fx);
        }
    }
    free(tp), free(g), free(m), free(rr), free(tpf), free(gf), free(mf), free(vf), free(wst);
    fixture_free(f);
}

/* Same state and RNG seed -> the same bits after learn steps (Huber loss, clipping on); another
 * seed -> other bits (the stochastic update rounding draws from the caller's RNG); bad
 * arguments change nothing. */
static void run_learn(int16_t *p, tq_net_fx_scales *sc, int32_t *m, int32_t *r,
                      tq_net_fx_opt *opt, fx_fixture *f, uint64_t seed, int steps)
{
    memcpy(p, f->p, NP * 2);
    *sc = f->sc;
    tq_net_fx_opt_init(opt, m, r);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    cfg.loss = TQ_LOSS_HUBER;
    cfg.max_norm_q16 = 1u << 15; /* 0.5: clipping active */
    tq_rng rng;
    tq_rng_seed(&rng, seed, 1);
    const uint8_t a[2] = {1, 4}, done[2] = {0, 1};
    const int16_t rw[2] = {-8000, 16000};
    int16_t *g = xcalloc(NP, 2);
    tq_net_fx_scales gs;
    for (int k = 0; k < steps; k++)
        assert_int_equal(tq_net_learn_fx(NULL, p, sc, opt, g, &gs, f->ws, &rng, f->p, &f->sc,
                                         f->x, f->e_x, a, rw, -14, done, f->x2, 2, &cfg),
                         TQ_OK);
    free(g);
}

static void test_learn_deterministic(void **state)
{
    (void)state;
    fx_fixture *f = fixture_new();
    int16_t *p1 = xcalloc(NP, 2), *p2 = xcalloc(NP, 2);
    int32_t *m1 = xcalloc(NP, 4), *m2 = xcalloc(NP, 4), *r1 = xcalloc(NP, 4), *r2 = xcalloc(NP, 4);
    tq_net_fx_scales s1, s2;
    tq_net_fx_opt o1, o2;
    run_learn(p1, &s1, m1, r1, &o1, f, 42, 2);
    run_learn(p2, &s2, m2, r2, &o2, f, 42, 2);
    assert_memory_equal(p1, p2, NP * 2);
    assert_memory_equal(&s1, &s2, sizeof s1);
    assert_memory_equal(m1, m2, NP * 4);
    assert_memory_equal(r1, r2, NP * 4);
    assert_memory_equal(&o1.m_scales, &o2.m_scales, sizeof o1.m_scales);
    assert_int_equal(o1.adam.step, 2);
    run_learn(p2, &s2, m2, r2, &o2, f, 43, 2);
    assert_true(memcmp(p1, p2, NP * 2) != 0);
    /* argument errors leave everything as it was */
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    const uint8_t bad_a[2] = {1, 5}, done[2] = {0, 0};
    const int16_t rw[2] = {0, 0};
    int16_t *g = xcalloc(NP, 2);
    tq_net_fx_scales gs;
    tq_rng rng;
    tq_rng_seed(&rng, 1, 1);
    memcpy(p2, p1, NP * 2);
    assert_int_equal(tq_net_learn_fx(NULL, p2, &s1, &o1, g, &gs, f->ws, &rng, f->p, &f->sc,
                                     f->x, f->e_x, bad_a, rw, 0, done, f->x2, 2, &cfg),
                     TQ_ERR_ARG);
    cfg.gamma_q30 = (1u << 30) + 1;
    const uint8_t a[2] = {0, 0};
    assert_int_equal(tq_net_learn_fx(NULL, p2, &s1, &o1, g, &gs, f->ws, &rng, f->p, &f->sc,
                                     f->x, f->e_x, a, rw, 0, done, f->x2, 2, &cfg),
                     TQ_ERR_ARG);
    cfg = tq_net_fx_learn_default_config();
    assert_int_equal(tq_net_learn_fx(NULL, p2, &s1, &o1, g, &gs, f->ws, NULL, f->p, &f->sc,
                                     f->x, f->e_x, a, rw, 0, done, f->x2, 2, &cfg),
                     TQ_ERR_ARG); /* stochastic rounding without an RNG */
    assert_memory_equal(p1, p2, NP * 2);
    assert_int_equal(o1.adam.step, 2);
    free(p1), free(p2), free(m1), free(m2), free(r1), free(r2), free(g);
    fixture_free(f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_obs_from_u8),
        cmocka_unit_test(test_init_fx),
        cmocka_unit_test(test_forward_vs_f32),
        cmocka_unit_test(test_backward_vs_f32),
        cmocka_unit_test(test_infer_matches_batch1),
        cmocka_unit_test(test_stamp_and_arguments),
        cmocka_unit_test(test_ws_sizes_pinned),
        cmocka_unit_test(test_learn_reduces_loss_like_f32),
        cmocka_unit_test(test_learn_deterministic),
    };
    return cmocka_run_group_tests_name("net_fx", tests, NULL, NULL);
}
