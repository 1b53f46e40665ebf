/* tinyq tests — the fast host kernels of the fx path (kernels fast, exec.h) give the SAME bits
 * as the plain-C reference (kernels ref, the firmware's): the AVX2 GEMM on random shapes
 * (odd sizes, every tail of the tiles and of the 16-depth dot steps, blocks past the packing
 * sizes, the accumulators' flush length) and extreme values (+-32767, whose pair products
 * come within 2^17 of int32's limit), the layers, the fast Adam step (values, exponents, the
 * random numbers it draws), and whole learn steps of the network: a few steps with ref and
 * with fast from the same state end in identical parameters, moments and RNG state. On a CPU
 * without AVX2 the fast kernels are the reference ones and the tests are skipped. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/config.h"
#include "tinyq/conv.h"
#include "tinyq/exec.h"
#include "tinyq/gemm.h"
#include "tinyq/net_fx.h"
#include "tinyq/nn_fx.h"

static void *xcalloc(size_t n, size_t s)
{
    void *p = calloc(n ? n : 1, s);
    assert_non_null(p);
    return p;
}

/* the fast context, or skip the test where the CPU has no AVX2 */
static tq_exec fast_exec(void)
{
    tq_exec ex;
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 1, NULL, NULL), TQ_OK);
    if (ex.isa < TQ_ISA_AVX2)
        skip();
    return ex;
}

/* operand values by class: 0 extremes +-32767, 1 full range, 2 small, 3 14-bit, 4 all +32767 */
static int16_t rand_val(tq_rng *r, int cls)
{
    static const int lim[4] = {32767, 32767, 127, 16383};
    if (cls == 4)
        return 32767;
    if (cls == 0)
        return (int16_t)(tq_rng_u32(r) & 1 ? 32767 : -32767);
    return (int16_t)((int)tq_rng_below(r, 2u * (unsigned)lim[cls] + 1) - lim[cls]);
}

/* one GEMM by the reference and by the fast kernels on the same operands and start C
 * (padding columns of C included: they must stay as they were) */
static void check_gemm(tq_rng *r, const tq_exec *ex, int m, int n, int k, unsigned flags, int ca,
                       int cb)
{
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    const int lda = (ta ? m : k) + (int)tq_rng_below(r, 3);
    const int ldb = (tb ? k : n) + (int)tq_rng_below(r, 3);
    const int ldc = n + (int)tq_rng_below(r, 3);
    const size_t na = (size_t)lda * (ta ? k : m) + 1, nb = (size_t)ldb * (tb ? n : k) + 1;
    int16_t *a = xcalloc(na, 2), *b = xcalloc(nb, 2);
    int64_t *c1 = xcalloc((size_t)m * ldc, 8), *c2 = xcalloc((size_t)m * ldc, 8);
    for (size_t i = 0; i < na; i++)
        a[i] = rand_val(r, ca);
    for (size_t i = 0; i < nb; i++)
        b[i] = rand_val(r, cb);
    for (size_t i = 0; i < (size_t)m * ldc; i++)
        c1[i] = c2[i] = (int64_t)tq_rng_u32(r) - 2000000000;
    tq_gemm_ref_fx(c1, a, b, m, n, k, lda, ldb, ldc, flags);
    tq_gemm_ex_fx(c2, a, b, m, n, k, lda, ldb, ldc, flags, ex);
    if (memcmp(c1, c2, (size_t)m * ldc * 8) != 0)
        print_error("m %d n %d k %d flags %u classes %d %d\n", m, n, k, flags, ca, cb);
    assert_memory_equal(c1, c2, (size_t)m * ldc * 8);
    free(a), free(b), free(c1), free(c2);
}

static void test_gemm_fast_bit_exact(void **state)
{
    (void)state;
    const tq_exec ex = fast_exec();
    tq_rng r;
    tq_rng_seed(&r, 21, 3);
    for (int it = 0; it < 400; it++) {
        const int big = it % 25 == 24; /* past the 64-row and 256-depth packing blocks */
        const int m = 1 + (int)tq_rng_below(&r, big ? 140 : 11);
        const int n = 1 + (int)tq_rng_below(&r, big ? 90 : 27);
        const int k = (int)tq_rng_below(&r, big ? 700 : 70);
        check_gemm(&r, &ex, m, n, k, tq_rng_below(&r, 8), it % 5, (it / 5) % 5);
    }
    /* the network's shapes (conv1, conv2 forward / dW / dX, fc1 forward / dW / dx) */
    check_gemm(&r, &ex, 16, 400, 256, TQ_GEMM_ACCUMULATE, 3, 1);
    check_gemm(&r, &ex, 32, 81, 256, TQ_GEMM_ACCUMULATE, 3, 1);
    check_gemm(&r, &ex, 32, 256, 81, TQ_GEMM_TRANS_B, 1, 1);
    check_gemm(&r, &ex, 256, 81, 32, TQ_GEMM_TRANS_A, 3, 1);
    check_gemm(&r, &ex, 32, 256, 2592, TQ_GEMM_TRANS_B | TQ_GEMM_ACCUMULATE, 1, 3);
    check_gemm(&r, &ex, 79, 2592, 32, TQ_GEMM_TRANS_A, 1, 1);
    check_gemm(&r, &ex, 32, 2592, 256, 0, 1, 3);
}

/* the dot kernel's flush: one lane sums up to 2^15 madd results of 2 * 32767^2 each before
 * it turns them into int64; depths past 16 * 2^15 cross a flush */
static void test_gemm_fast_long_sums(void **state)
{
    (void)state;
    const tq_exec ex = fast_exec();
    tq_rng r;
    tq_rng_seed(&r, 22, 3);
    const int k = 16 * 32768 + 37;
    check_gemm(&r, &ex, 2, 5, k, TQ_GEMM_TRANS_B, 4, 4); /* every product +32767^2 */
    check_gemm(&r, &ex, 1, 3, k, TQ_GEMM_TRANS_B, 4, 0);
    check_gemm(&r, &ex, 3, 9, 5000, 0, 4, 4);
    check_gemm(&r, &ex, 3, 9, 5001, TQ_GEMM_TRANS_A, 0, 4);
}

/* the convolution layer (its im2col included: 8 x 8 kernels by transposes, with outputs
 * per row below, at and above 8, other kernels by strided copies, padding by the reference)
 * and the dense layer, forward and backward, fast against ref (4 x 4 kernels likewise) */
static void test_layers_fast_bit_exact(void **state)
{
    (void)state;
    const tq_exec ex = fast_exec();
    static const tq_conv_shape shapes[] = {
        {4, 84, 84, 16, 8, 4, 0}, {16, 20, 20, 32, 4, 2, 0}, {3, 15, 13, 5, 8, 1, 0},
        {2, 30, 11, 3, 8, 3, 0},  {1, 9, 40, 2, 8, 4, 0},    {3, 12, 12, 4, 3, 2, 1},
        {2, 7, 9, 3, 1, 1, 0},    {3, 11, 30, 2, 4, 3, 0},   {2, 9, 12, 3, 4, 1, 0},
        {1, 8, 6, 2, 4, 2, 0},
    };
    tq_rng r;
    tq_rng_seed(&r, 23, 3);
    for (size_t t = 0; t < sizeof shapes / sizeof shapes[0]; t++) {
        const tq_conv_shape *g = &shapes[t];
        const int n = 2, ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
        const size_t nx = (size_t)n * g->c_in * g->h_in * g->w_in;
        const size_t ny = (size_t)n * g->c_out * ho * wo;
        const size_t nw = (size_t)g->c_out * g->c_in * g->k * g->k;
        int16_t *x = xcalloc(nx, 2), *w = xcalloc(nw, 2), *b = xcalloc((size_t)g->c_out, 2);
        int16_t *dy = xcalloc(ny, 2), *col = xcalloc(tq_conv_col_size_fx(g), 2);
        int64_t *y0 = xcalloc(ny, 8), *y1 = xcalloc(ny, 8), *dcol = xcalloc(tq_conv_dcol_size_fx(g), 8);
        int64_t *dx0 = xcalloc(nx, 8), *dx1 = xcalloc(nx, 8), *dw0 = xcalloc(nw, 8),
                *dw1 = xcalloc(nw, 8), *db0 = xcalloc((size_t)g->c_out, 8),
                *db1 = xcalloc((size_t)g->c_out, 8);
        for (size_t i = 0; i < nx; i++)
            x[i] = rand_val(&r, 1);
        for (size_t i = 0; i < nw; i++)
            w[i] = rand_val(&r, 3);
        for (int i = 0; i < g->c_out; i++)
            b[i] = rand_val(&r, 1);
        for (size_t i = 0; i < ny; i++)
            dy[i] = rand_val(&r, 1);
        const int e0 = tq_conv_forward_ex_fx(y0, col, x, -15, w, -14, b, -20, n, g, NULL);
        const int e1 = tq_conv_forward_ex_fx(y1, col, x, -15, w, -14, b, -20, n, g, &ex);
        assert_int_equal(e0, e1);
        assert_memory_equal(y0, y1, ny * 8);
        tq_conv_backward_ex_fx(dx0, dw0, db0, col, dcol, dy, x, w, n, g, NULL);
        tq_conv_backward_ex_fx(dx1, dw1, db1, col, dcol, dy, x, w, n, g, &ex);
        assert_memory_equal(dx0, dx1, nx * 8);
        assert_memory_equal(dw0, dw1, nw * 8);
        assert_memory_equal(db0, db1, (size_t)g->c_out * 8);
        free(x), free(w), free(b), free(dy), free(col), free(y0), free(y1), free(dcol);
        free(dx0), free(dx1), free(dw0), free(dw1), free(db0), free(db1);
    }
    /* dense: batch 3, 37 -> 11 */
    enum { N = 3, IN = 37, OUT = 11 };
    int16_t x[N * IN], w[OUT * IN], b[OUT], dy[N * OUT];
    int64_t y0[N * OUT], y1[N * OUT], dx0[N * IN], dx1[N * IN], dw0[OUT * IN], dw1[OUT * IN];
    int64_t db0[OUT], db1[OUT];
    for (int i = 0; i < N * IN; i++)
        x[i] = rand_val(&r, 0);
    for (int i = 0; i < OUT * IN; i++)
        w[i] = rand_val(&r, 1);
    for (int i = 0; i < OUT; i++)
        b[i] = rand_val(&r, 1);
    for (int i = 0; i < N * OUT; i++)
        dy[i] = rand_val(&r, 0);
    assert_int_equal(tq_dense_forward_ex_fx(y0, x, -15, w, -14, b, -16, N, IN, OUT, NULL),
                     tq_dense_forward_ex_fx(y1, x, -15, w, -14, b, -16, N, IN, OUT, &ex));
    assert_memory_equal(y0, y1, sizeof y0);
    tq_dense_backward_ex_fx(dx0, dw0, db0, dy, x, w, N, IN, OUT, NULL);
    tq_dense_backward_ex_fx(dx1, dw1, db1, dy, x, w, N, IN, OUT, &ex);
    assert_memory_equal(dx0, dx1, sizeof dx0);
    assert_memory_equal(dw0, dw1, sizeof dw0);
    assert_memory_equal(db0, db1, sizeof db0);
}

/* Adam: several steps on tensors of odd sizes (the fast loop works in chunks of 256) with
 * gradients of different sizes and exponents, some all zero, in both rounding modes; the
 * reference and the fast step from the same state end in the same parameters, moments,
 * exponents, step state and RNG state */
static void test_adam_fast_bit_exact(void **state)
{
    (void)state;
    const tq_exec ex = fast_exec();
    enum { NT = 6 };
    const size_t bounds[NT + 1] = {0, 1, 258, 1258, 1259, 3000, 3513};
    const size_t n = bounds[NT];
    for (int mode = 0; mode < 2; mode++)
        for (int variant = 0; variant < 4; variant++) {
            tq_adam_fx_config cfg = tq_adam_fx_default_config();
            cfg.rounding = mode ? TQ_FX_ROUND_STOCHASTIC : TQ_FX_ROUND_NEAREST;
            if (variant == 1)
                cfg.lr_q32 = 1u << 30; /* lr 0.25: the update's clamp and rescaling */
            if (variant == 2)
                cfg.eps_q60 = UINT64_C(1) << 50; /* eps ~1e-3: eps dominates r */
            if (variant == 3) /* gradients in {-1, 0, 1}, lr 2^-8, eps 2^-60: quotients of
                                 a few small values, some of them exact (no draw) */
                cfg.lr_q32 = 1u << 24, cfg.eps_q60 = 1;
            tq_rng r0, r1, gen;
            tq_rng_seed(&r0, 5, 9);
            r1 = r0;
            tq_rng_seed(&gen, 31 + (uint64_t)variant, 2);
            int16_t *p0 = xcalloc(n, 2), *p1 = xcalloc(n, 2), *g = xcalloc(n, 2);
            int32_t *m0 = xcalloc(n, 4), *m1 = xcalloc(n, 4), *v0 = xcalloc(n, 4),
                    *v1 = xcalloc(n, 4);
            int ep0[NT], ep1[NT], em0[NT] = {0}, em1[NT] = {0}, er0[NT] = {0}, er1[NT] = {0};
            for (int t = 0; t < NT; t++) {
                ep0[t] = ep1[t] = -14 - 2 * t;
                for (size_t i = bounds[t]; i < bounds[t + 1]; i++)
                    p0[i] = p1[i] = (int16_t)((int)tq_rng_below(&gen, 16383) - 8191);
            }
            tq_adam_fx_state s0, s1;
            tq_adam_fx_state_init(&s0);
            tq_adam_fx_state_init(&s1);
            for (int step = 0; step < 6; step++) {
                int eg[NT];
                for (int t = 0; t < NT; t++) {
                    const int zero = (t + step) % 5 == 4;
                    const int lim = variant == 3       ? 1
                                    : step % 3 == 0 ? 32767
                                    : step % 3 == 1 ? 300
                                                    : 5;
                    eg[t] = -20 - 3 * t + step;
                    for (size_t i = bounds[t]; i < bounds[t + 1]; i++)
                        g[i] = zero ? 0
                                    : (int16_t)((int)tq_rng_below(&gen, 2u * lim + 1) - lim);
                }
                assert_int_equal(tq_adam_step_ex_fx(p0, ep0, m0, em0, v0, er0, &s0, g, eg,
                                                    bounds, NT, &cfg, &r0, NULL),
                                 TQ_OK);
                assert_int_equal(tq_adam_step_ex_fx(p1, ep1, m1, em1, v1, er1, &s1, g, eg,
                                                    bounds, NT, &cfg, &r1, &ex),
                                 TQ_OK);
                assert_memory_equal(p0, p1, n * 2);
                assert_memory_equal(m0, m1, n * 4);
                assert_memory_equal(v0, v1, n * 4);
                assert_memory_equal(ep0, ep1, sizeof ep0);
                assert_memory_equal(em0, em1, sizeof em0);
                assert_memory_equal(er0, er1, sizeof er0);
                assert_int_equal(s0.step, s1.step); /* (fields: the structs have padding) */
                assert_true(s0.beta1_pow_q32 == s1.beta1_pow_q32);
                assert_true(s0.beta2_pow_q32 == s1.beta2_pow_q32);
                assert_memory_equal(&r0, &r1, sizeof r0);
            }
            free(p0), free(p1), free(g), free(m0), free(m1), free(v0), free(v1);
        }
}

/* one learner: parameters, target, optimizer, gradients, workspace, RNG */
typedef struct learner {
    int16_t *p, *tp, *g;
    int32_t *m, *r;
    tq_net_fx_scales sc, tsc, gsc;
    tq_net_fx_opt opt;
    void *ws;
    tq_rng rng;
} learner;

static void learner_init(learner *l, const learner *from)
{
    l->p = xcalloc(TQ_NET_N_PARAMS, 2), l->tp = xcalloc(TQ_NET_N_PARAMS, 2);
    l->g = xcalloc(TQ_NET_N_PARAMS, 2);
    l->m = xcalloc(TQ_NET_N_PARAMS, 4), l->r = xcalloc(TQ_NET_N_PARAMS, 4);
    l->ws = xcalloc(tq_net_train_ws_size_fx() / 8 + 1, 8);
    tq_net_fx_opt_init(&l->opt, l->m, l->r);
    if (!from) {
        tq_rng_seed(&l->rng, 77, 1);
        tq_net_init_fx(l->p, &l->sc, &l->rng);
        memcpy(l->tp, l->p, 2 * TQ_NET_N_PARAMS);
        l->tsc = l->sc;
        return;
    }
    memcpy(l->p, from->p, 2 * TQ_NET_N_PARAMS), memcpy(l->tp, from->tp, 2 * TQ_NET_N_PARAMS);
    l->sc = from->sc, l->tsc = from->tsc, l->rng = from->rng;
}

static void learner_free(learner *l)
{
    free(l->p), free(l->tp), free(l->g), free(l->m), free(l->r), free(l->ws);
}

/* Whole learn steps (target forward, TD target, forward, loss, backward, clipping, Adam):
 * kernels ref and fast from the same state give the same losses, norms, parameters,
 * gradients, moments, exponents and RNG state, step after step (MSE without clipping, then
 * Huber with a clip that acts), and the batch-1 forward the same Q-values */
static void test_learn_steps_fast_equal_ref(void **state)
{
    (void)state;
    const tq_exec ex = fast_exec();
    enum { N = 3 };
    const size_t obs = TQ_NET_IN_SIZE;
    int16_t *s = xcalloc(N * obs, 2), *s2 = xcalloc(N * obs, 2);
    uint8_t *gray = xcalloc(N * obs, 1);
    tq_rng gen;
    tq_rng_seed(&gen, 4, 4);
    for (size_t i = 0; i < N * obs; i++) /* blocky images with noise */
        gray[i] = (uint8_t)((i / 84 / 9 * 37 + i % 84 / 9 * 91) + tq_rng_below(&gen, 24));
    tq_net_fx_obs_from_u8(s, gray, N * obs);
    for (size_t i = 0; i < N * obs; i++)
        gray[i] = (uint8_t)(gray[i] * 3 + 17);
    tq_net_fx_obs_from_u8(s2, gray, N * obs);
    const uint8_t action[N] = {0, 3, 4}, done[N] = {0, 0, 1};
    const int16_t reward[N] = {256, -77, -25600};
    learner a, b;
    learner_init(&a, NULL);
    learner_init(&b, &a);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    cfg.max_norm_q16 = 0;
    for (int step = 0; step < 4; step++) {
        if (step == 2) {
            cfg.loss = TQ_LOSS_HUBER;
            cfg.max_norm_q16 = 1u << 8; /* clip at 1/256: it acts */
        }
        tq_net_fx_learn_stats st0, st1;
        assert_int_equal(tq_net_learn_ex_fx(&st0, a.p, &a.sc, &a.opt, a.g, &a.gsc, a.ws, &a.rng,
                                            a.tp, &a.tsc, s, TQ_NET_FX_OBS_EXP, action, reward,
                                            -8, done, s2, N, &cfg, NULL),
                         TQ_OK);
        assert_int_equal(tq_net_learn_ex_fx(&st1, b.p, &b.sc, &b.opt, b.g, &b.gsc, b.ws, &b.rng,
                                            b.tp, &b.tsc, s, TQ_NET_FX_OBS_EXP, action, reward,
                                            -8, done, s2, N, &cfg, &ex),
                         TQ_OK);
        assert_int_equal(st0.loss, st1.loss); /* (fields: the struct has padding) */
        assert_int_equal(st0.e_loss, st1.e_loss);
        assert_true(st0.grad_norm == st1.grad_norm);
        assert_int_equal(st0.e_grad_norm, st1.e_grad_norm);
        if (step >= 2) /* the clip acted: norm above 1/256 */
            assert_true(ldexp((double)st0.grad_norm, st0.e_grad_norm) > 1.0 / 256);
        assert_memory_equal(a.p, b.p, 2 * TQ_NET_N_PARAMS);
        assert_memory_equal(a.g, b.g, 2 * TQ_NET_N_PARAMS);
        assert_memory_equal(a.m, b.m, 4 * TQ_NET_N_PARAMS);
        assert_memory_equal(a.r, b.r, 4 * TQ_NET_N_PARAMS);
        assert_memory_equal(&a.sc, &b.sc, sizeof a.sc);
        assert_memory_equal(&a.gsc, &b.gsc, sizeof a.gsc);
        assert_memory_equal(&a.opt.m_scales, &b.opt.m_scales, sizeof a.opt.m_scales);
        assert_memory_equal(&a.opt.r_scales, &b.opt.r_scales, sizeof a.opt.r_scales);
        assert_int_equal(a.opt.adam.step, b.opt.adam.step);
        assert_true(a.opt.adam.beta1_pow_q32 == b.opt.adam.beta1_pow_q32);
        assert_true(a.opt.adam.beta2_pow_q32 == b.opt.adam.beta2_pow_q32);
        assert_memory_equal(&a.rng, &b.rng, sizeof a.rng);
        if (step == 1) { /* a target sync, as the agent does */
            memcpy(a.tp, a.p, 2 * TQ_NET_N_PARAMS), memcpy(b.tp, b.p, 2 * TQ_NET_N_PARAMS);
            a.tsc = a.sc, b.tsc = b.sc;
        }
    }
    int16_t q0[5], q1[5];
    int e0, e1;
    void *iws = xcalloc(tq_net_infer_ws_size_fx() / 8 + 1, 8);
    assert_int_equal(tq_net_infer_ex_fx(q0, &e0, iws, a.p, &a.sc, s2, TQ_NET_FX_OBS_EXP, NULL),
                     TQ_OK);
    assert_int_equal(tq_net_infer_ex_fx(q1, &e1, iws, b.p, &b.sc, s2, TQ_NET_FX_OBS_EXP, &ex),
                     TQ_OK);
    assert_memory_equal(q0, q1, sizeof q0);
    assert_int_equal(e0, e1);
    free(iws), free(s), free(s2), free(gray);
    learner_free(&a), learner_free(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gemm_fast_bit_exact),
        cmocka_unit_test(test_gemm_fast_long_sums),
        cmocka_unit_test(test_layers_fast_bit_exact),
        cmocka_unit_test(test_adam_fast_bit_exact),
        cmocka_unit_test(test_learn_steps_fast_equal_ref),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
