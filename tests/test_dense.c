/* tinyq tests — dense layer: forward against a double-precision loop (batch 1 dot path and
 * blocked path), finite-difference checks of dW, db, dX. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include <string.h>

#include "tinyq/dense.h"
#include "tinyq/exec.h"
#include "util/nn_check.h"
#include "util/skip.h"
#include "util/tasks.h"

static float *alloc_f(size_t n)
{
    float *p = malloc((n ? n : 1) * sizeof *p);
    assert_non_null(p);
    return p;
}

static const int dims[][3] = {{1, 7, 3}, {2, 33, 5}, {5, 17, 9}, {4, 300, 20}, {32, 64, 5},
                              {1, 2592, 256}};

static void test_forward_matches_loop(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 21, 0);
    for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++) {
        int n = dims[d][0], in = dims[d][1], out = dims[d][2];
        float *x = alloc_f((size_t)n * in), *w = alloc_f((size_t)out * in), *b = alloc_f(out);
        float *y = alloc_f((size_t)n * out), *yref = alloc_f((size_t)n * out);
        float *s = alloc_f(tq_dense_scratch_size_f32(n, in, out));
        tqt_fill_uniform(x, (size_t)n * in, &r, -1, 1);
        tqt_fill_uniform(w, (size_t)out * in, &r, -1, 1);
        tqt_fill_uniform(b, (size_t)out, &r, -1, 1);
        for (int i = 0; i < n; i++)
            for (int o = 0; o < out; o++) {
                double acc = b[o];
                for (int k = 0; k < in; k++)
                    acc += (double)x[(size_t)i * in + k] * w[(size_t)o * in + k];
                yref[(size_t)i * out + o] = (float)acc;
            }
        tq_dense_forward_f32(y, s, x, w, b, n, in, out);
        assert_true(tqt_max_rel_err(y, yref, (size_t)n * out, 1.0) < 1e-5);
        if (n < 4) { /* dot products: no scratch needed (dense.h) */
            for (size_t i = 0; i < (size_t)n * out; i++)
                y[i] = 0.0f;
            tq_dense_forward_f32(y, NULL, x, w, b, n, in, out);
            assert_true(tqt_max_rel_err(y, yref, (size_t)n * out, 1.0) < 1e-5);
        }
        free(x), free(w), free(b), free(y), free(yref), free(s);
    }
    assert_int_equal(tq_dense_scratch_size_f32(1, 2592, 256) > 0, 1); /* backward needs some */
}

typedef struct fd_ctx {
    int n, in, out;
    float *x, *w, *b, *y, *probe, *scr;
} fd_ctx;

static double fd_loss(void *p)
{
    fd_ctx *c = p;
    tq_dense_forward_f32(c->y, c->scr, c->x, c->w, c->b, c->n, c->in, c->out);
    double l = 0;
    for (size_t i = 0; i < (size_t)c->n * c->out; i++)
        l += (double)c->y[i] * c->probe[i];
    return l;
}

static void test_backward_finite_differences(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 22, 0);
    for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++) {
        fd_ctx c = {dims[d][0], dims[d][1], dims[d][2], 0, 0, 0, 0, 0, 0};
        size_t nx = (size_t)c.n * c.in, nw = (size_t)c.out * c.in, ny = (size_t)c.n * c.out;
        c.x = alloc_f(nx), c.w = alloc_f(nw), c.b = alloc_f((size_t)c.out), c.y = alloc_f(ny);
        c.probe = alloc_f(ny), c.scr = alloc_f(tq_dense_scratch_size_f32(c.n, c.in, c.out));
        float *dx = alloc_f(nx), *dw = alloc_f(nw), *db = alloc_f((size_t)c.out);
        tqt_fill_uniform(c.x, nx, &r, -1, 1);
        tqt_fill_uniform(c.w, nw, &r, -1, 1);
        tqt_fill_uniform(c.b, (size_t)c.out, &r, -1, 1);
        tqt_fill_uniform(c.probe, ny, &r, -1, 1);
        tq_dense_backward_f32(dx, dw, db, c.scr, c.probe, c.x, c.w, c.n, c.in, c.out);
        double ew = tqt_fd_check(c.w, nw, dw, fd_loss, &c, 1e-2f, 40, &r);
        double eb = tqt_fd_check(c.b, (size_t)c.out, db, fd_loss, &c, 1e-2f, 40, &r);
        double ex = tqt_fd_check(c.x, nx, dx, fd_loss, &c, 1e-2f, 40, &r);
        if (ew > 1e-3 || eb > 1e-3 || ex > 1e-3)
            print_error("dims %zu: dW %g db %g dX %g\n", d, ew, eb, ex);
        assert_true(ew <= 1e-3 && eb <= 1e-3 && ex <= 1e-3);
        free(c.x), free(c.w), free(c.b), free(c.y), free(c.probe), free(c.scr);
        free(dx), free(dw), free(db);
    }
}

/* The fast forward (from 8 samples on: Y^T = W X^T with W read in place, both transposes
 * through 4 x 4 blocks and scalar edges) against the double loop, for batches and sizes
 * that are and are not multiples of 4 and of the tiles; AVX2 and AVX-512, 1 and 3 tasks give
 * the same bits */
static void test_fast_forward(void **state)
{
    (void)state;
    const int best = tq_exec_detect_isa();
    if (best < TQ_ISA_AVX2)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    static const int fd[][3] = {{8, 64, 5},   {9, 7, 3},    {13, 131, 17}, {32, 2592, 256},
                                {33, 300, 20}, {16, 5, 49}, {3, 40, 6}};
    tq_rng r;
    tq_rng_seed(&r, 23, 0);
    for (size_t d = 0; d < sizeof fd / sizeof fd[0]; d++) {
        const int n = fd[d][0], in = fd[d][1], out = fd[d][2];
        const size_t ny = (size_t)n * out;
        float *x = alloc_f((size_t)n * in), *w = alloc_f((size_t)out * in), *b = alloc_f(out);
        float *y = alloc_f(ny), *y0 = alloc_f(ny), *yref = alloc_f(ny);
        float *s = alloc_f(tq_dense_scratch_size_f32(n, in, out));
        tqt_fill_uniform(x, (size_t)n * in, &r, -1, 1);
        tqt_fill_uniform(w, (size_t)out * in, &r, -1, 1);
        tqt_fill_uniform(b, (size_t)out, &r, -1, 1);
        for (int i = 0; i < n; i++)
            for (int o = 0; o < out; o++) {
                double acc = b[o];
                for (int k = 0; k < in; k++)
                    acc += (double)x[(size_t)i * in + k] * w[(size_t)o * in + k];
                yref[(size_t)i * out + o] = (float)acc;
            }
        int runs = 0;
        for (int isa = TQ_ISA_AVX2; isa <= best; isa++)
            for (int threads = 1; threads <= 3; threads += 2) {
                tq_exec ex;
                assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for, NULL),
                                 TQ_OK);
                ex.isa = isa;
                tq_dense_forward_ex_f32(runs ? y : y0, s, x, w, b, n, in, out, &ex);
                /* float rounding grows with the depth (as in test_gemm.c) */
                const double tol = 1e-5 * (in > 256 ? in / 256.0 : 1.0);
                const double e = tqt_max_rel_err(runs ? y : y0, yref, ny, 1.0);
                if (e >= tol)
                    print_error("fast dense n=%d in=%d out=%d isa %d threads %d: error %g\n", n, in,
                                out, isa, threads, e);
                assert_true(e < tol);
                if (runs++)
                    assert_memory_equal(y, y0, ny * sizeof *y);
            }
        free(x), free(w), free(b), free(y), free(y0), free(yref), free(s);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_forward_matches_loop),
        cmocka_unit_test(test_backward_finite_differences),
        cmocka_unit_test(test_fast_forward),
    };
    return cmocka_run_group_tests_name("dense", tests, NULL, NULL);
}
