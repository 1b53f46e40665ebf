/* tinyq tests — the fx kernels (nn_fx.h) against the float32 kernels.
 *
 * The fx layer kernels are exact on their fx16 inputs, so each is compared with the f32
 * kernel run on the SAME values (the fx inputs converted to float, exactly): the only
 * difference left is float32's own rounding, hence the tight tolerance 1e-5 of the output
 * tensor's scale (an f32 dot product of k terms errs by about k 2^-24 of the sum of |terms|;
 * for these sizes < 1e-5 of the output's scale). Kernels that round their outputs (loss,
 * clipping, Adam) have tolerances derived from that rounding, stated at each test. The fast
 * GEMM is checked bit-exactly against the reference GEMM. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/act.h"
#include "tinyq/adam.h"
#include "tinyq/config.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"
#include "tinyq/gemm.h"
#include "tinyq/loss.h"
#include "tinyq/nn_fx.h"
#include "util/nn_check.h"

#define EXACT_TOL 1e-5

static void *xcalloc(size_t n, size_t s)
{
    void *p = calloc(n ? n : 1, s);
    assert_non_null(p);
    return p;
}

/* random fx16 tensor (values uniform in [-1, 1) * scale) and its float image */
static int rand_fx(int16_t *q, float *f, size_t n, tq_rng *r, float scale)
{
    float *t = xcalloc(n, sizeof *t);
    tqt_fill_uniform(t, n, r, -scale, scale);
    int e;
    assert_int_equal(tq_fx16_from_f32(q, &e, t, n, 15), TQ_OK);
    tq_fx16_to_f32(f, q, n, e);
    free(t);
    return e;
}

static void expect_wide_close(const char *what, const int64_t *got, int e, const float *want,
                              size_t n, double tol)
{
    float *g = xcalloc(n, sizeof *g);
    tq_fx64_to_f32(g, got, n, e);
    double err = tqt_max_err_vs_scale(g, want, n);
    if (!(err <= tol))
        print_error("%s: error %.3g of scale (tolerance %g)\n", what, err, tol);
    assert_true(err <= tol);
    free(g);
}

/* magnitude classes of the operands: the int32 block length of tq_gemm_fx follows
 * max|A| * max|B| (full range: blocks of 2; small values: blocks of thousands) */
static int16_t rand_mag(tq_rng *r, int cls)
{
    static const int lim[5] = {32767, 32767, 127, 16383, 3};
    int v = (int)tq_rng_below(r, 2u * (unsigned)lim[cls] + 1) - lim[cls];
    if (cls == 0) /* extremes: +-32767 products */
        v = tq_rng_u32(r) & 1 ? 32767 : -32767;
    return (int16_t)v;
}

static void test_gemm_fast_equals_ref(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 11, 1);
    for (int it = 0; it < 260; it++) {
        const int big = it % 20 == 19; /* long sums and rows past the 512-column chunk */
        const int m = 1 + (int)tq_rng_below(&r, big ? 3 : 9),
                  n = 1 + (int)tq_rng_below(&r, big ? 1100 : 13),
                  k = (int)tq_rng_below(&r, big ? 3000 : 40);
        const unsigned flags = tq_rng_below(&r, 8); /* TRANS_A | TRANS_B | ACCUMULATE */
        const int lda = ((flags & TQ_GEMM_TRANS_A) ? m : k) + (int)tq_rng_below(&r, 3);
        const int ldb = ((flags & TQ_GEMM_TRANS_B) ? k : n) + (int)tq_rng_below(&r, 3);
        const int ldc = n + (int)tq_rng_below(&r, 3);
        const size_t na = (size_t)lda * ((flags & TQ_GEMM_TRANS_A) ? k : m) + 1;
        const size_t nb = (size_t)ldb * ((flags & TQ_GEMM_TRANS_B) ? n : k) + 1;
        int16_t *a = xcalloc(na, 2), *b = xcalloc(nb, 2);
        int64_t *c1 = xcalloc((size_t)m * ldc, 8), *c2 = xcalloc((size_t)m * ldc, 8);
        const int ca = it % 5, cb = (it / 5) % 5;
        for (size_t i = 0; i < na; i++)
            a[i] = rand_mag(&r, ca);
        for (size_t i = 0; i < nb; i++)
            b[i] = rand_mag(&r, cb == 0 ? 1 : cb);
        for (size_t i = 0; i < (size_t)m * ldc; i++)
            c1[i] = c2[i] = (int64_t)tq_rng_u32(&r) - 2000000000;
        tq_gemm_ref_fx(c1, a, b, m, n, k, lda, ldb, ldc, flags);
        tq_gemm_fx(c2, a, b, m, n, k, lda, ldb, ldc, flags);
        assert_memory_equal(c1, c2, (size_t)m * ldc * 8);
        free(a), free(b), free(c1), free(c2);
    }
}

/* the reference fx GEMM against float32's reference on small integers (exact in both) */
static void test_gemm_ref_vs_f32(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 12, 1);
    const int m = 7, n = 9, k = 11;
    for (unsigned flags = 0; flags < 4; flags++) {
        int16_t a[7 * 11], b[11 * 9];
        float af[7 * 11], bf[11 * 9], cf[7 * 9];
        int64_t c[7 * 9];
        for (int i = 0; i < m * k; i++)
            af[i] = a[i] = (int16_t)((int)tq_rng_below(&r, 201) - 100);
        for (int i = 0; i < k * n; i++)
            bf[i] = b[i] = (int16_t)((int)tq_rng_below(&r, 201) - 100);
        const int lda = (flags & TQ_GEMM_TRANS_A) ? m : k, ldb = (flags & TQ_GEMM_TRANS_B) ? k : n;
        tq_gemm_ref_fx(c, a, b, m, n, k, lda, ldb, n, flags);
        tq_gemm_ref_f32(cf, af, bf, m, n, k, lda, ldb, n, flags);
        for (int i = 0; i < m * n; i++)
            assert_true((float)c[i] == cf[i]);
    }
}

static void conv_case(const tq_conv_shape *g, int nb, uint64_t seed)
{
    tq_rng r;
    tq_rng_seed(&r, seed, 2);
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), rows = tq_conv_col_rows(g);
    const size_t nx = (size_t)nb * g->c_in * g->h_in * g->w_in, nw = (size_t)g->c_out * rows;
    const size_t ny = (size_t)nb * g->c_out * ho * wo;
    int16_t *x = xcalloc(nx, 2), *w = xcalloc(nw, 2), *b = xcalloc(g->c_out, 2);
    int16_t *dy = xcalloc(ny, 2), *col = xcalloc(tq_conv_col_size_fx(g), 2);
    float *xf = xcalloc(nx, 4), *wf = xcalloc(nw, 4), *bf = xcalloc(g->c_out, 4);
    float *dyf = xcalloc(ny, 4), *yf = xcalloc(ny, 4), *dxf = xcalloc(nx, 4);
    float *dwf = xcalloc(nw, 4), *dbf = xcalloc(g->c_out, 4);
    float *scr = xcalloc(tq_conv_scratch_size_f32(g), 4);
    int64_t *y = xcalloc(ny, 8), *dx = xcalloc(nx, 8), *dw = xcalloc(nw, 8);
    int64_t *db = xcalloc(g->c_out, 8), *dcol = xcalloc(tq_conv_dcol_size_fx(g), 8);
    const int ex = rand_fx(x, xf, nx, &r, 1.0f), ew = rand_fx(w, wf, nw, &r, 0.1f);
    const int eb = rand_fx(b, bf, g->c_out, &r, 0.3f), edy = rand_fx(dy, dyf, ny, &r, 0.01f);
    int ey = tq_conv_forward_fx(y, col, x, ex, w, ew, b, eb, nb, g);
    assert_int_equal(ey, ex + ew);
    tq_conv_forward_f32(yf, scr, xf, wf, bf, nb, g);
    expect_wide_close("conv forward", y, ey, yf, ny, EXACT_TOL);
    tq_conv_backward_fx(dx, dw, db, col, dcol, dy, x, w, nb, g);
    tq_conv_backward_f32(dxf, dwf, dbf, scr, dyf, xf, wf, nb, g);
    expect_wide_close("conv dx", dx, edy + ew, dxf, nx, EXACT_TOL);
    expect_wide_close("conv dw", dw, edy + ex, dwf, nw, EXACT_TOL);
    expect_wide_close("conv db", db, edy, dbf, g->c_out, EXACT_TOL);
    free(x), free(w), free(b), free(dy), free(col), free(xf), free(wf), free(bf), free(dyf);
    free(yf), free(dxf), free(dwf), free(dbf), free(scr), free(y), free(dx), free(dw);
    free(db), free(dcol);
}

static void test_conv_vs_f32(void **state)
{
    (void)state;
    const tq_conv_shape net1 = {4, 84, 84, 16, 8, 4, 0}, net2 = {16, 20, 20, 32, 4, 2, 0};
    const tq_conv_shape pad = {3, 9, 7, 5, 3, 2, 1}, one = {2, 5, 5, 3, 1, 1, 0};
    conv_case(&net1, 2, 1);
    conv_case(&net2, 3, 2);
    conv_case(&pad, 2, 3);
    conv_case(&one, 1, 4);
}

static void test_dense_vs_f32(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 13, 3);
    const int n = 5, in = 300, out = 17;
    int16_t *x = xcalloc((size_t)n * in, 2), *w = xcalloc((size_t)out * in, 2), b[17], dy[5 * 17];
    float *xf = xcalloc((size_t)n * in, 4), *wf = xcalloc((size_t)out * in, 4), bf[17], dyf[5 * 17];
    float yf[5 * 17], *dxf = xcalloc((size_t)n * in, 4), *dwf = xcalloc((size_t)out * in, 4), dbf[17];
    float *scr = xcalloc(tq_dense_scratch_size_f32(n, in, out), 4);
    int64_t y[5 * 17], *dx = xcalloc((size_t)n * in, 8), *dw = xcalloc((size_t)out * in, 8), db[17];
    const int ex = rand_fx(x, xf, (size_t)n * in, &r, 2.0f);
    const int ew = rand_fx(w, wf, (size_t)out * in, &r, 0.05f);
    const int eb = rand_fx(b, bf, out, &r, 0.5f), edy = rand_fx(dy, dyf, n * out, &r, 1e-3f);
    int ey = tq_dense_forward_fx(y, x, ex, w, ew, b, eb, n, in, out);
    tq_dense_forward_f32(yf, scr, xf, wf, bf, n, in, out);
    expect_wide_close("dense forward", y, ey, yf, (size_t)n * out, EXACT_TOL);
    tq_dense_backward_fx(dx, dw, db, dy, x, w, n, in, out);
    tq_dense_backward_f32(dxf, dwf, dbf, scr, dyf, xf, wf, n, in, out);
    expect_wide_close("dense dx", dx, edy + ew, dxf, (size_t)n * in, EXACT_TOL);
    expect_wide_close("dense dw", dw, edy + ex, dwf, (size_t)out * in, EXACT_TOL);
    expect_wide_close("dense db", db, edy, dbf, out, EXACT_TOL);
    free(x), free(w), free(xf), free(wf), free(dxf), free(dwf), free(scr), free(dx), free(dw);
}

static void test_relu(void **state)
{
    (void)state;
    const int16_t x[5] = {-5, 0, 7, -32767, 32767};
    int16_t y[5], dx[5];
    tq_relu_forward_fx(y, x, 5);
    const int16_t want[5] = {0, 0, 7, 0, 32767};
    assert_memory_equal(y, want, sizeof want);
    const int16_t dy[5] = {1, 2, 3, 4, 5}, wantd[5] = {0, 0, 3, 0, 5};
    tq_relu_backward_fx(dx, dy, y, 5);
    assert_memory_equal(dx, wantd, sizeof wantd);
    int64_t wd[3] = {-1, 0, INT64_C(1) << 50};
    tq_relu_wide_fx(wd, 3);
    assert_true(wd[0] == 0 && wd[1] == 0 && wd[2] == INT64_C(1) << 50);
}

/* TD target and loss against float32 on the same values. Outputs are fx16 rounded to
 * nearest from exact values: error at most 1/2 unit, i.e. 2^-15 of the output's max (the
 * max is >= 2^14 units); d is rounded to 24 bits (2^-24 relative) first; float32 adds
 * ~1e-7. Tolerance: 4e-5 of scale (targets, dq), 1e-5 relative for the loss (fx32). */
static void test_td_target_loss_vs_f32(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 14, 4);
    enum { N = 32, A = 5 };
    int16_t qn[N * A], q[N * A], rw[N], y[N], dq[N * A];
    float qnf[N * A], qf[N * A], rwf[N], yf[N], dqf[N * A], yback[N];
    uint8_t done[N], act[N];
    for (int i = 0; i < N; i++)
        done[i] = i % 5 == 4, act[i] = (uint8_t)((7 * i + 2) % A);
    for (int trial = 0; trial < 9; trial++) {
        const int nn = trial < 6 ? N : trial == 6 ? 1 : 3; /* small batches: sum / n */
        const float sq = trial % 6 < 3 ? 3.0f : 0.02f, sr = trial % 2 ? 1.5f : 40.0f;
        const int eqn = rand_fx(qn, qnf, N * A, &r, sq), eq = rand_fx(q, qf, N * A, &r, sq);
        const int er = rand_fx(rw, rwf, N, &r, sr);
        int ey;
        assert_int_equal(tq_td_target_fx(y, &ey, qn, eqn, rw, er, done, 1063004406u, nn, A), TQ_OK);
        const float gamma = (float)(1063004406.0 / 1073741824.0);
        tq_td_target_f32(yf, qnf, rwf, done, gamma, nn, A);
        tq_fx16_to_f32(yback, y, nn, ey);
        assert_true(tqt_max_err_vs_scale(yback, yf, nn) <= 4e-5);
        /* the loss on the rounded targets, both ways */
        for (int kind = 0; kind < 2; kind++) {
            int32_t loss;
            int el, edq;
            const uint32_t delta_q16 = trial % 3 == 0 ? 65536u : 3u << 14; /* 1.0, 0.75 */
            assert_int_equal(tq_td_loss_fx(&loss, &el, dq, &edq, q, eq, act, y, ey, nn, A,
                                           (tq_loss_kind)kind, delta_q16),
                             TQ_OK);
            float lf;
            assert_int_equal(tq_td_loss_f32(&lf, dqf, qf, act, yback, nn, A, (tq_loss_kind)kind,
                                            (float)delta_q16 / 65536.0f),
                             TQ_OK);
            float lfx = ldexpf((float)loss, el), dqb[N * A];
            tq_fx16_to_f32(dqb, dq, nn * A, edq);
            if (!(fabsf(lfx - lf) <= 1e-5f * fabsf(lf)))
                fail_msg("trial %d kind %d: loss %.9g want %.9g", trial, kind, lfx, lf);
            assert_true(tqt_max_err_vs_scale(dqb, dqf, nn * A) <= 4e-5);
            for (int i = 0; i < nn * A; i++) /* zero off the chosen actions */
                assert_true((dqf[i] == 0.0f) == (dq[i] == 0) || fabsf(dqf[i]) < 1e-9f);
        }
    }
    /* argument errors */
    int32_t loss;
    int el, edq, ey;
    uint8_t bad[N];
    memcpy(bad, act, N);
    bad[3] = A;
    assert_int_equal(tq_td_loss_fx(&loss, &el, dq, &edq, q, 0, bad, y, 0, N, A, TQ_LOSS_MSE, 0),
                     TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_fx(&loss, &el, dq, &edq, q, 0, act, y, 0, N, A, TQ_LOSS_HUBER, 0),
                     TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_fx(&loss, &el, dq, &edq, q, 0, act, y, 0, 0, A, TQ_LOSS_MSE, 0),
                     TQ_ERR_ARG);
    assert_int_equal(tq_td_target_fx(y, &ey, qn, 0, rw, 0, done, (1u << 30) + 1, N, A), TQ_ERR_ARG);
    assert_int_equal(tq_td_target_fx(y, &ey, qn, 0, rw, 0, done, 0, TQ_MAX_BATCH + 1, A),
                     TQ_ERR_ARG);
}

/* Norm and clipping over tensors of very different scales against float32 on the same
 * values. Norm: integer sums are exact, the square root has 31 bits: 1e-6 relative (float
 * adds ~1e-7). Clipped values: one rounding of q c 2^-31, at most 1/2 unit per element. */
static void test_clip_vs_f32(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 15, 5);
    const size_t bounds[4] = {0, 1000, 1010, 5000};
    const float scales[3] = {0.3f, 5e-4f, 2e-2f};
    int16_t g[5000];
    float gf[5000], gb[5000];
    int e[3];
    for (int trial = 0; trial < 3; trial++) {
        for (int t = 0; t < 3; t++)
            e[t] = rand_fx(g + bounds[t], gf + bounds[t], bounds[t + 1] - bounds[t], &r,
                           scales[t] * (trial == 2 ? 1e-3f : 1.0f));
        uint64_t norm;
        int en;
        const float max_norm = trial == 1 ? 100.0f : 1.0f;
        tq_clip_grad_norm_fx(g, e, &norm, &en, bounds, 3, (uint32_t)(max_norm * 65536),
                             TQ_FX_ROUND_NEAREST, NULL);
        float nf = tq_clip_grad_norm_f32(gf, 5000, max_norm);
        assert_true(fabs(ldexp((double)norm, en) - nf) <= 1e-6 * nf);
        for (int t = 0; t < 3; t++) {
            size_t c = bounds[t + 1] - bounds[t];
            tq_fx16_to_f32(gb + bounds[t], g + bounds[t], c, e[t]);
            /* in units of the clipped tensor: 1/2 for the rounding, 0.01 for float32's
             * product (1e-7 relative of at most 2^15 units) and c's 31 bits */
            for (size_t i = bounds[t]; i < bounds[t + 1]; i++) {
                double err = fabs((double)gb[i] - gf[i]) / ldexp(1.0, e[t]);
                if (!(err <= 0.51))
                    fail_msg("trial %d tensor %d: clipped error %.3g units", trial, t, err);
            }
        }
    }
}

/* Adam against float32 Adam, both fed the same fx16 gradients (as floats) and starting from
 * the same parameters, over 20 steps, with round-to-nearest updates. Per step the fx
 * parameter differs from f32's by at most (a) two roundings to the parameter's unit (the
 * update, and a renormalisation when one happens): 1 unit; (b) the rounding of m and r to 31
 * bits of their tensor's max: an element at 2^-k of the max carries about 2^(k-31) relative
 * error into an update of at most 8 lr; with gradients uniform in [-s, s] the elements that
 * matter are within k <= 20 (smaller ones are rare and the test data has none below 2^-15),
 * so 8 lr 2^-11 < 0.005 lr; (c) sqrt and division, below 2^-30 relative; f32's own rounding
 * is ~1e-7 relative. Tolerance after step k: k (1 unit + 0.005 lr). */
static void test_adam_vs_f32(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 16, 6);
    enum { C = 3000, T = 20 };
    const size_t bounds[3] = {0, 2000, 3000};
    int16_t p[C], g[C];
    int32_t m[C], v[C];
    float pf[C], mf[C], vf[C], gf[C], pb[C];
    int ep[2], em[2] = {0, 0}, ev[2] = {0, 0}, eg[2];
    ep[0] = rand_fx(p, pf, 2000, &r, 0.05f);
    memset(p + 2000, 0, 1000 * 2); /* a zero-initialised bias-like tensor */
    memset(pf + 2000, 0, 1000 * 4);
    ep[1] = 0;
    memset(m, 0, sizeof m), memset(v, 0, sizeof v), memset(mf, 0, sizeof mf), memset(vf, 0, sizeof vf);
    tq_adam_fx_config cfg = tq_adam_fx_default_config();
    cfg.rounding = TQ_FX_ROUND_NEAREST;
    tq_adam_fx_state st;
    tq_adam_fx_state_init(&st);
    tq_adam_config cf = tq_adam_default_config();
    uint32_t step = 0;
    double worst = 0;
    for (int k = 1; k <= T; k++) {
        eg[0] = rand_fx(g, gf, 2000, &r, 1e-3f * (float)k);
        eg[1] = rand_fx(g + 2000, gf + 2000, 1000, &r, 0.2f);
        assert_int_equal(tq_adam_step_fx(p, ep, m, em, v, ev, &st, g, eg, bounds, 2, &cfg, NULL),
                         TQ_OK);
        assert_int_equal(tq_adam_step_f32(pf, mf, vf, &step, gf, C, &cf), TQ_OK);
        for (int t = 0; t < 2; t++) {
            tq_fx16_to_f32(pb + bounds[t], p + bounds[t], bounds[t + 1] - bounds[t], ep[t]);
            const double unit = ldexp(1.0, ep[t]);
            const double tol = k * (unit + 0.005 * cf.lr);
            for (size_t i = bounds[t]; i < bounds[t + 1]; i++) {
                double d = fabs((double)pb[i] - pf[i]);
                worst = fmax(worst, d / tol);
                if (!(d <= tol))
                    fail_msg("step %d elem %zu: %.9g want %.9g (tol %.3g)", k, i, pb[i], pf[i], tol);
            }
            /* the parameter rule: max in [2^12, 2^14) */
            int32_t mp = tq_fx_maxabs16(p + bounds[t], bounds[t + 1] - bounds[t]);
            assert_true(mp >= (1 << 12) && mp < (1 << 14));
        }
    }
    print_message("adam fx vs f32: worst %.3g of the tolerance\n", worst);
    assert_int_equal(st.step, T);
    /* stochastic rounding needs an RNG; bad configs */
    cfg.rounding = TQ_FX_ROUND_STOCHASTIC;
    assert_int_equal(tq_adam_step_fx(p, ep, m, em, v, ev, &st, g, eg, bounds, 2, &cfg, NULL),
                     TQ_ERR_ARG);
    cfg = tq_adam_fx_default_config();
    cfg.lr_q32 = 0;
    assert_int_equal(tq_adam_step_fx(p, ep, m, em, v, ev, &st, g, eg, bounds, 2, &cfg, &r),
                     TQ_ERR_ARG);
    cfg = tq_adam_fx_default_config();
    st.step = UINT32_MAX;
    assert_int_equal(tq_adam_step_fx(p, ep, m, em, v, ev, &st, g, eg, bounds, 2, &cfg, &r),
                     TQ_ERR_RANGE);
}

/* stochastic updates below one unit are unbiased: a parameter with a unit of 16 lr moved by
 * updates of ~lr gets, on average, the f32 total */
static void test_adam_stochastic_small_updates(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 17, 7);
    enum { C = 4000, T = 30 };
    const size_t bounds[2] = {0, C};
    static int16_t p[C], g[C];
    static int32_t m[C], v[C];
    static float pf[C], mf[C], vf[C], gf[C];
    int ep[1], em[1] = {0}, ev[1] = {0}, eg[1];
    for (int i = 0; i < C; i++) /* max 2^13.x units: the unit is 2^-17, ~ lr / 13 */
        p[i] = (int16_t)(i % 2 ? 12000 : -12000);
    ep[0] = -17;
    tq_fx16_to_f32(pf, p, C, ep[0]);
    tq_adam_fx_config cfg = tq_adam_fx_default_config();
    cfg.lr_q32 = 429497u / 16; /* lr ~ 6.25e-6: updates below one unit (7.6e-6) */
    tq_adam_config cf = tq_adam_default_config();
    cf.lr = 1e-4f / 16;
    tq_adam_fx_state st;
    tq_adam_fx_state_init(&st);
    uint32_t step = 0;
    for (int k = 0; k < T; k++) {
        for (int i = 0; i < C; i++)
            g[i] = (int16_t)(20000 + (int)tq_rng_below(&r, 4000)); /* all positive */
        eg[0] = -30;
        tq_fx16_to_f32(gf, g, C, eg[0]);
        assert_int_equal(tq_adam_step_fx(p, ep, m, em, v, ev, &st, g, eg, bounds, 1, &cfg, &r),
                         TQ_OK);
        assert_int_equal(tq_adam_step_f32(pf, mf, vf, &step, gf, C, &cf), TQ_OK);
    }
    assert_int_equal(ep[0], -17); /* no renormalisation happened */
    double sum_fx = 0, sum_f = 0;
    for (int i = 0; i < C; i++)
        sum_fx += ldexp((double)p[i], ep[0]) - (i % 2 ? 12000 : -12000) * ldexp(1.0, -17),
            sum_f += (double)pf[i] - (i % 2 ? 12000 : -12000) * ldexp(1.0, -17);
    /* mean total change ~ -30 lr; stochastic error per element ~ sqrt(T)/2 units, so the
     * mean over C elements is within 3 sqrt(T) / (2 sqrt(C)) units of f32's */
    const double tol = 3 * sqrt((double)T) / (2 * sqrt((double)C)) * ldexp(1.0, -17);
    print_message("stochastic: mean change %.4g, f32 %.4g (tol %.3g)\n", sum_fx / C, sum_f / C, tol);
    assert_true(fabs(sum_fx / C - sum_f / C) <= tol);
    assert_true(sum_fx / C < -20 * cf.lr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gemm_fast_equals_ref),
        cmocka_unit_test(test_gemm_ref_vs_f32),
        cmocka_unit_test(test_conv_vs_f32),
        cmocka_unit_test(test_dense_vs_f32),
        cmocka_unit_test(test_relu),
        cmocka_unit_test(test_td_target_loss_vs_f32),
        cmocka_unit_test(test_clip_vs_f32),
        cmocka_unit_test(test_adam_vs_f32),
        cmocka_unit_test(test_adam_stochastic_small_updates),
    };
    return cmocka_run_group_tests_name("nn_fx", tests, NULL, NULL);
}
