/* tinyq tests — im2col/col2im and convolution: hand-computed columns, the adjoint identity,
 * forward against a direct 7-loop convolution, finite-difference checks of dW, db, dX on
 * small random shapes with stride > 1 and padding. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>
#include <math.h>

#include <string.h>

#include "tinyq/conv.h"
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

/* 1 channel 3x3, K=2, S=1, P=0: four patches */
static void test_im2col_by_hand(void **state)
{
    (void)state;
    const float x[9] = {1, 2, 3, 4, 5, 6, 7, 8, 9};
    tq_conv_shape g = {1, 3, 3, 1, 2, 1, 0};
    assert_int_equal(tq_conv_h_out(&g), 2);
    const float want[16] = {1, 2, 4, 5, /* (ki,kj) = (0,0) */
                            2, 3, 5, 6, /* (0,1) */
                            4, 5, 7, 8, /* (1,0) */
                            5, 6, 8, 9};
    float col[16];
    tq_im2col_f32(col, x, 0, 4, &g);
    assert_memory_equal(col, want, sizeof want);
    /* padding 1, stride 2: 2x2 output, corners read zeros */
    tq_conv_shape gp = {1, 3, 3, 1, 2, 2, 1};
    assert_int_equal(tq_conv_h_out(&gp), 2);
    const float wantp[16] = {0, 0, 0, 5, 0, 0, 4, 6, 0, 2, 0, 8, 1, 3, 7, 9};
    tq_im2col_f32(col, x, 0, 4, &gp);
    assert_memory_equal(col, wantp, sizeof wantp);
    /* a sub-range of patches equals the same columns of the full matrix */
    float part[8];
    tq_im2col_f32(part, x, 1, 2, &gp);
    for (int r = 0; r < 4; r++)
        for (int j = 0; j < 2; j++)
            assert_true(part[r * 2 + j] == wantp[r * 4 + 1 + j]);
}

static const tq_conv_shape shapes[] = {
    {1, 5, 5, 1, 3, 1, 0}, {2, 7, 6, 3, 3, 2, 1},  {3, 9, 9, 2, 4, 3, 2},
    {2, 6, 8, 4, 2, 2, 0}, {1, 4, 4, 2, 5, 1, 2},  {4, 20, 20, 5, 8, 4, 0},
    {3, 11, 7, 2, 3, 2, 1}, {16, 20, 20, 32, 4, 2, 0},
    /* C_out a multiple of 16: the fast kernels' gathered patches (conv1's 8/4, 3/3, and 15
     * output positions: an edge tile of 3 rows) */
    {4, 24, 24, 16, 8, 4, 0}, {2, 9, 9, 16, 3, 3, 0},  {3, 8, 12, 48, 4, 2, 0},
};
#define N_SHAPES (sizeof shapes / sizeof shapes[0])

/* the shape check accepts the test shapes and refuses every field out of range; the
 * space-to-depth path (stride > 1, no padding, divisible sizes) checks no shape of its own */
static void test_shape_valid(void **state)
{
    (void)state;
    for (size_t s = 0; s < N_SHAPES; s++)
        assert_true(tq_conv_shape_valid(&shapes[s]));
    static const tq_conv_shape bad[] = {
        {0, 8, 8, 1, 4, 4, 0}, {1, 0, 8, 1, 4, 4, 0}, {1, 8, 0, 1, 4, 4, 0},
        {1, 8, 8, 0, 4, 4, 0}, {1, 8, 8, 1, 0, 4, 0}, {1, 8, 8, 1, 4, 0, 0},
        {1, 8, 8, 1, 4, 4, -1}, {1, 4, 4, 1, 8, 4, 0}, /* K > H: would pass use_s2d */
        {1, 4, 8, 1, 7, 1, 1}, {1, 8, 4, 1, 7, 1, 1},
        /* sizes that overflow int: H + 2P, C_in*K*K, H_out*W_out, H x W (with one output) */
        {1, 8, 8, 1, 4, 1, 2147483647}, {1, 8, 8, 1, 4, 1, 1073741821},
        {134217728, 8, 8, 1, 4, 1, 0}, {1, 65536, 65536, 1, 1, 1, 0},
        {1, 65536, 32768, 1, 32768, 65536, 0}, {1, 46340, 46341, 1, 4, 46340, 2},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++)
        if (tq_conv_shape_valid(&bad[k]))
            fail_msg("bad shape %zu accepted", k);
    assert_false(tq_conv_shape_valid(NULL));
    const tq_conv_shape edge[] = {
        {1, 4, 8, 1, 6, 1, 1},              /* K = H + 2P exactly */
        {134217727, 8, 8, 1, 4, 1, 0},      /* C_in*K*K = 2^31 - 16 */
        {1, 65536, 32767, 1, 1, 1, 0},      /* H_out*W_out = 2^31 - 2^16 */
        {1, 46340, 46340, 1, 4, 46340, 0},  /* H x W = 2^31 - 9124 */
    };
    for (size_t k = 0; k < sizeof edge / sizeof edge[0]; k++)
        if (!tq_conv_shape_valid(&edge[k]))
            fail_msg("edge shape %zu refused", k);
}

/* tq_im2col_f32 against its definition, col[(c*K + ki)*K + kj][j] = x[c][oh*S - P + ki]
 * [ow*S - P + kj] for patch p0 + j = (oh, ow) (0 outside the image), on all patches and on
 * ranges that start inside an output row and end a column or three past a multiple of 4 (the
 * 4 x 4 transposes of the unpadded K % 4 == 0 shapes, conv1 and conv2 among them) */
static void test_im2col_definition(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 6, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        const int np = tq_conv_h_out(g) * tq_conv_w_out(g), rows = tq_conv_col_rows(g);
        const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
        const size_t nx = (size_t)g->c_in * H * W;
        float *x = alloc_f(nx), *col = alloc_f((size_t)rows * np);
        tqt_fill_uniform(x, nx, &r, -1, 1);
        const int ranges[4][2] = {{0, np}, {1, np - 1}, {np / 3, np / 2 + 3}, {np - 1, 1}};
        for (int k = 0; k < 4; k++) {
            const int p0 = ranges[k][0], nc = p0 + ranges[k][1] <= np ? ranges[k][1] : np - p0;
            if (nc < 1 || p0 >= np)
                continue;
            tq_im2col_f32(col, x, p0, nc, g);
            for (int c = 0; c < g->c_in; c++)
                for (int ki = 0; ki < K; ki++)
                    for (int kj = 0; kj < K; kj++)
                        for (int j = 0; j < nc; j++) {
                            const int oh = (p0 + j) / tq_conv_w_out(g);
                            const int ow = (p0 + j) % tq_conv_w_out(g);
                            const int ih = oh * S - P + ki, iw = ow * S - P + kj;
                            const float want = ih >= 0 && ih < H && iw >= 0 && iw < W
                                                   ? x[((size_t)c * H + ih) * W + iw] : 0.0f;
                            const float got = col[(size_t)((c * K + ki) * K + kj) * nc + j];
                            if (got != want)
                                fail_msg("shape %zu range %d: row %d column %d", s, k,
                                         (c * K + ki) * K + kj, j);
                        }
        }
        free(x), free(col);
    }
}

/* the packed im2col variants write exactly pack_b of the plain column matrix */
static void test_im2col_packed_layouts(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 4, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        int np = tq_conv_h_out(g) * tq_conv_w_out(g), rows = tq_conv_col_rows(g);
        size_t nx = (size_t)g->c_in * g->h_in * g->w_in;
        float *x = alloc_f(nx);
        tqt_fill_uniform(x, nx, &r, -1, 1);
        /* whole range and an odd sub-range */
        int ranges[2][2] = {{0, np}, {np / 3, np - np / 3 - (np > 2 ? 1 : 0)}};
        for (int k = 0; k < 2; k++) {
            int p0 = ranges[k][0], nc = ranges[k][1];
            if (nc < 1)
                continue;
            float *col = alloc_f((size_t)rows * nc);
            size_t n1 = tq_gemm_packed_b_size_f32(nc, rows), n2 = tq_gemm_packed_b_size_f32(rows, nc);
            float *want = alloc_f(n1 > n2 ? n1 : n2), *got = alloc_f(n1 > n2 ? n1 : n2);
            tq_im2col_f32(col, x, p0, nc, g);
            tq_gemm_pack_b_f32(want, col, nc, rows, nc, 0);
            tq_im2col_packed_f32(got, x, p0, nc, g);
            assert_memory_equal(got, want, n1 * sizeof(float));
            tq_gemm_pack_b_f32(want, col, rows, nc, nc, TQ_GEMM_TRANS_B);
            tq_im2col_packed_t_f32(got, x, p0, nc, g);
            assert_memory_equal(got, want, n2 * sizeof(float));
            free(col), free(want), free(got);
        }
        free(x);
    }
}

/* <im2col(x), c> == <x, col2im(c)>: col2im is the adjoint, on all patches and on a range */
static void test_col2im_is_adjoint(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 5, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        size_t nx = (size_t)g->c_in * g->h_in * g->w_in;
        size_t nc = (size_t)tq_conv_col_rows(g) * tq_conv_h_out(g) * tq_conv_w_out(g);
        float *x = alloc_f(nx), *c = alloc_f(nc), *col = alloc_f(nc), *xb = alloc_f(nx);
        tqt_fill_uniform(x, nx, &r, -1, 1);
        tqt_fill_uniform(c, nc, &r, -1, 1);
        tq_im2col_f32(col, x, 0, tq_conv_h_out(g) * tq_conv_w_out(g), g);
        for (size_t i = 0; i < nx; i++)
            xb[i] = 0.0f;
        tq_col2im_f32(xb, c, 0, tq_conv_h_out(g) * tq_conv_w_out(g), g);
        double lhs = 0, rhs = 0;
        for (size_t i = 0; i < nc; i++)
            lhs += (double)col[i] * c[i];
        for (size_t i = 0; i < nx; i++)
            rhs += (double)x[i] * xb[i];
        assert_float_equal(lhs, rhs, 1e-4 * (1.0 + fabs(lhs)));
        /* the same on a sub-range of patches that starts and ends inside output rows */
        int np = tq_conv_h_out(g) * tq_conv_w_out(g), p0 = np / 3, n_sub = np - p0 - np / 4;
        if (n_sub >= 1) {
            tq_im2col_f32(col, x, p0, n_sub, g);
            for (size_t i = 0; i < nx; i++)
                xb[i] = 0.0f;
            tq_col2im_f32(xb, c, p0, n_sub, g);
            lhs = rhs = 0;
            for (size_t i = 0; i < (size_t)tq_conv_col_rows(g) * n_sub; i++)
                lhs += (double)col[i] * c[i];
            for (size_t i = 0; i < nx; i++)
                rhs += (double)x[i] * xb[i];
            assert_float_equal(lhs, rhs, 1e-4 * (1.0 + fabs(lhs)));
        }
        free(x), free(c), free(col), free(xb);
    }
}

/* direct convolution, eq. (10) with padding and stride, in double */
static void conv_direct(float *y, const float *x, const float *w, const float *b, int n,
                        const tq_conv_shape *g)
{
    int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), K = g->k;
    for (int s = 0; s < n; s++)
        for (int o = 0; o < g->c_out; o++)
            for (int i = 0; i < ho; i++)
                for (int j = 0; j < wo; j++) {
                    double acc = b[o];
                    for (int c = 0; c < g->c_in; c++)
                        for (int ki = 0; ki < K; ki++)
                            for (int kj = 0; kj < K; kj++) {
                                int ih = i * g->stride - g->pad + ki;
                                int iw = j * g->stride - g->pad + kj;
                                if (ih < 0 || ih >= g->h_in || iw < 0 || iw >= g->w_in)
                                    continue;
                                acc += (double)x[(((size_t)s * g->c_in + c) * g->h_in + ih) *
                                                     g->w_in + iw] *
                                       w[(((size_t)o * g->c_in + c) * K + ki) * K + kj];
                            }
                    y[(((size_t)s * g->c_out + o) * ho + i) * wo + j] = (float)acc;
                }
}

static void test_forward_matches_direct(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 6, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        int n = 3;
        size_t nx = (size_t)n * g->c_in * g->h_in * g->w_in;
        size_t nw = (size_t)g->c_out * tq_conv_col_rows(g);
        size_t ny = (size_t)n * g->c_out * tq_conv_h_out(g) * tq_conv_w_out(g);
        float *x = alloc_f(nx), *w = alloc_f(nw), *b = alloc_f((size_t)g->c_out);
        float *y = alloc_f(ny), *yref = alloc_f(ny), *scr = alloc_f(tq_conv_scratch_size_f32(g));
        tqt_fill_uniform(x, nx, &r, 0, 1);
        tqt_fill_uniform(w, nw, &r, -1, 1);
        tqt_fill_uniform(b, (size_t)g->c_out, &r, -1, 1);
        tq_conv_forward_f32(y, scr, x, w, b, n, g);
        conv_direct(yref, x, w, b, n, g);
        assert_true(tqt_max_rel_err(y, yref, ny, 1.0) < 1e-5);
        free(x), free(w), free(b), free(y), free(yref), free(scr);
    }
}

/* L = sum(y * probe), evaluated in double */
typedef struct fd_ctx {
    const tq_conv_shape *g;
    int n;
    float *x, *w, *b, *y, *probe, *scr;
    size_t ny;
} fd_ctx;

static double fd_loss(void *p)
{
    fd_ctx *c = p;
    tq_conv_forward_f32(c->y, c->scr, c->x, c->w, c->b, c->n, c->g);
    double l = 0;
    for (size_t i = 0; i < c->ny; i++)
        l += (double)c->y[i] * c->probe[i];
    return l;
}

static void test_backward_finite_differences(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 7, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        fd_ctx c = {g, 2, 0, 0, 0, 0, 0, 0, 0};
        size_t nx = (size_t)c.n * g->c_in * g->h_in * g->w_in;
        size_t nw = (size_t)g->c_out * tq_conv_col_rows(g), nb = (size_t)g->c_out;
        c.ny = (size_t)c.n * g->c_out * tq_conv_h_out(g) * tq_conv_w_out(g);
        c.x = alloc_f(nx), c.w = alloc_f(nw), c.b = alloc_f(nb), c.y = alloc_f(c.ny);
        c.probe = alloc_f(c.ny), c.scr = alloc_f(tq_conv_scratch_size_f32(g));
        float *dx = alloc_f(nx), *dw = alloc_f(nw), *db = alloc_f(nb);
        tqt_fill_uniform(c.x, nx, &r, -1, 1);
        tqt_fill_uniform(c.w, nw, &r, -1, 1);
        tqt_fill_uniform(c.b, nb, &r, -1, 1);
        tqt_fill_uniform(c.probe, c.ny, &r, -1, 1);
        /* dL/dy = probe */
        tq_conv_backward_f32(dx, dw, db, c.scr, c.probe, c.x, c.w, c.n, g);
        double ew = tqt_fd_check(c.w, nw, dw, fd_loss, &c, 1e-2f, 60, &r);
        double eb = tqt_fd_check(c.b, nb, db, fd_loss, &c, 1e-2f, 60, &r);
        double ex = tqt_fd_check(c.x, nx, dx, fd_loss, &c, 1e-2f, 60, &r);
        if (ew > 1e-3 || eb > 1e-3 || ex > 1e-3)
            print_error("shape %zu: dW %g db %g dX %g\n", s, ew, eb, ex);
        assert_true(ew <= 1e-3 && eb <= 1e-3 && ex <= 1e-3);
        /* dx = NULL computes the same dW, db */
        float *dw2 = alloc_f(nw), *db2 = alloc_f(nb);
        tq_conv_backward_f32(NULL, dw2, db2, c.scr, c.probe, c.x, c.w, c.n, g);
        assert_memory_equal(dw, dw2, nw * sizeof *dw);
        assert_memory_equal(db, db2, nb * sizeof *db);
        free(c.x), free(c.w), free(c.b), free(c.y), free(c.probe), free(c.scr);
        free(dx), free(dw), free(db), free(dw2), free(db2);
    }
}

/* The fast kernels (the tap-chain products and the gathered patches of the space-to-depth
 * shapes included) on every shape, AVX2 and AVX-512, 1 and 3 tasks: y, dX, dW and db within
 * rounding of the reference kernels, and the same bits for every ISA and task count */
static void test_fast_matches_reference(void **state)
{
    (void)state;
    const int best = tq_exec_detect_isa();
    if (best < TQ_ISA_AVX2)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    tq_rng r;
    tq_rng_seed(&r, 8, 0);
    for (size_t s = 0; s < N_SHAPES; s++) {
        const tq_conv_shape *g = &shapes[s];
        const int n = 5;
        size_t nx = (size_t)n * g->c_in * g->h_in * g->w_in;
        size_t nw = (size_t)g->c_out * tq_conv_col_rows(g);
        size_t ny = (size_t)n * g->c_out * tq_conv_h_out(g) * tq_conv_w_out(g);
        float *x = alloc_f(nx), *w = alloc_f(nw), *b = alloc_f((size_t)g->c_out);
        float *dy = alloc_f(ny), *scr = alloc_f(tq_conv_scratch_size_f32(g));
        /* [0]: reference, [1]: first fast run, [2]: the others */
        float *y[3], *dx[3], *dw[3], *db[3];
        for (int k = 0; k < 3; k++)
            y[k] = alloc_f(ny), dx[k] = alloc_f(nx), dw[k] = alloc_f(nw),
            db[k] = alloc_f((size_t)g->c_out);
        tqt_fill_uniform(x, nx, &r, 0, 1);
        tqt_fill_uniform(w, nw, &r, -1, 1);
        tqt_fill_uniform(b, (size_t)g->c_out, &r, -1, 1);
        tqt_fill_uniform(dy, ny, &r, -1, 1);
        tq_conv_forward_f32(y[0], scr, x, w, b, n, g);
        tq_conv_backward_f32(dx[0], dw[0], db[0], scr, dy, x, w, n, g);
        int runs = 0;
        for (int isa = TQ_ISA_AVX2; isa <= best; isa++)
            for (int threads = 1; threads <= 3; threads += 2) {
                tq_exec ex;
                assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for, NULL),
                                 TQ_OK);
                ex.isa = isa;
                const int k = runs++ ? 2 : 1;
                tq_conv_forward_ex_f32(y[k], scr, x, w, b, n, g, &ex);
                tq_conv_backward_ex_f32(dx[k], dw[k], db[k], scr, dy, x, w, n, g, &ex);
                assert_true(tqt_max_rel_err(y[k], y[0], ny, 1.0) < 1e-5);
                assert_true(tqt_max_rel_err(dx[k], dx[0], nx, 1.0) < 1e-5);
                assert_true(tqt_max_rel_err(dw[k], dw[0], nw, 1.0) < 1e-5);
                assert_true(tqt_max_rel_err(db[k], db[0], (size_t)g->c_out, 1.0) < 1e-5);
                if (k == 2) {
                    assert_memory_equal(y[2], y[1], ny * sizeof(float));
                    assert_memory_equal(dx[2], dx[1], nx * sizeof(float));
                    assert_memory_equal(dw[2], dw[1], nw * sizeof(float));
                    assert_memory_equal(db[2], db[1], (size_t)g->c_out * sizeof(float));
                }
            }
        for (int k = 0; k < 3; k++)
            free(y[k]), free(dx[k]), free(dw[k]), free(db[k]);
        free(x), free(w), free(b), free(dy), free(scr);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_im2col_by_hand),
        cmocka_unit_test(test_shape_valid),
        cmocka_unit_test(test_im2col_definition),
        cmocka_unit_test(test_im2col_packed_layouts),
        cmocka_unit_test(test_col2im_is_adjoint),
        cmocka_unit_test(test_forward_matches_direct),
        cmocka_unit_test(test_backward_finite_differences),
        cmocka_unit_test(test_fast_matches_reference),
    };
    return cmocka_run_group_tests_name("conv", tests, NULL, NULL);
}
