/* tinyq — float32 dense layer on GEMM. */
#include "tinyq/dense.h"

#include "tinyq/config.h"
#include "tinyq/gemm.h"

#include "vec4.h"

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

/* The fast kernels' forward for a batch of at least T_MIN samples: Y^T (out, n) = W X^T with
 * W read in place by the tile kernels (no packing of its out*in floats) and X^T (in, n) a
 * transposed copy of the small input; smaller batches (the batch-1 forward) take the dot
 * products of the plain GEMM. */
#define T_MIN 8

static int fast_t(int n, const tq_exec *ex)
{
    return n >= T_MIN && ex && ex->kernels == TQ_KERNELS_FAST;
}

static size_t fast_t_floats(int n, int in, int out)
{
    return (size_t)in * n + (size_t)out * n +
           tq_gemm_scratch_size_f32(out, n, in, TQ_GEMM_A_DIRECT);
}

size_t tq_dense_scratch_size_f32(int n, int in, int out)
{
    size_t s = tq_gemm_scratch_size_f32(n, out, in, TQ_GEMM_TRANS_B);
    s = zmax(s, tq_gemm_scratch_size_f32(out, in, n, TQ_GEMM_TRANS_A));
    s = zmax(s, tq_gemm_scratch_size_f32(n, in, out, 0));
    return n >= T_MIN ? zmax(s, fast_t_floats(n, in, out)) : s;
}

/* xt (in, n) = x (n, in) transposed (any matrix: also Y^T back to Y), in blocks of 64 depths (their rows stay in L1), 4 x 4
 * blocks through registers where they fit */
static void transpose_in(float *restrict xt, const float *restrict x, int n, int in)
{
    for (int p0 = 0; p0 < in; p0 += 64) {
        const int p1 = in - p0 < 64 ? in : p0 + 64;
        int s0 = 0;
#if defined(__GNUC__)
        for (; s0 + 4 <= n; s0 += 4) {
            int p = p0;
            for (; p + 4 <= p1; p += 4)
                tq_transpose4(xt + (size_t)p * n + s0, (size_t)n, x + (size_t)s0 * in + p,
                              (size_t)in);
            for (; p < p1; p++)
                for (int s = s0; s < s0 + 4; s++)
                    xt[(size_t)p * n + s] = x[(size_t)s * in + p];
        }
#endif
        for (int s = s0; s < n; s++)
            for (int p = p0; p < p1; p++)
                xt[(size_t)p * n + s] = x[(size_t)s * in + p];
    }
}

void tq_dense_forward_f32(float *y, float *scratch, const float *x, const float *w,
                          const float *b, int n, int in, int out)
{
    tq_dense_forward_ex_f32(y, scratch, x, w, b, n, in, out, NULL);
}

void tq_dense_forward_ex_f32(float *y, float *scratch, const float *x, const float *w,
                             const float *b, int n, int in, int out, const tq_exec *ex)
{
    TQ_ASSERT(y && x && w && b && n >= 1 && in >= 1 && out >= 1);
    if (fast_t(n, ex)) {
        TQ_ASSERT(scratch);
        float *xt = scratch, *yt = xt + (size_t)in * n, *gs = yt + (size_t)out * n;
        transpose_in(xt, x, n, in);
        tq_gemm_ex_f32(yt, gs, w, xt, out, n, in, in, n, n, TQ_GEMM_A_DIRECT, ex);
        transpose_in(y, yt, out, n); /* y (n, out) = yt^T, then the bias */
        for (int s = 0; s < n; s++)
            for (int o = 0; o < out; o++)
                y[(size_t)s * out + o] += b[o];
        return;
    }
    for (int s = 0; s < n; s++)
        for (int o = 0; o < out; o++)
            y[(size_t)s * out + o] = b[o];
    tq_gemm_ex_f32(y, scratch, x, w, n, out, in, in, in, out,
                   TQ_GEMM_TRANS_B | TQ_GEMM_ACCUMULATE, ex);
}

void tq_dense_backward_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                           const float *x, const float *w, int n, int in, int out)
{
    tq_dense_backward_ex_f32(dx, dw, db, scratch, dy, x, w, n, in, out, NULL);
}

void tq_dense_backward_ex_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                              const float *x, const float *w, int n, int in, int out,
                              const tq_exec *ex)
{
    TQ_ASSERT(dw && db && dy && x && w && n >= 1 && in >= 1 && out >= 1);
    for (int o = 0; o < out; o++)
        db[o] = 0.0f;
    for (int s = 0; s < n; s++)
        for (int o = 0; o < out; o++)
            db[o] += dy[(size_t)s * out + o];
    /* dW (out, in) = dY^T (out, N) x (N, in); dY is stored (N, out) = A transposed */
    tq_gemm_ex_f32(dw, scratch, dy, x, out, in, n, out, in, in, TQ_GEMM_TRANS_A, ex);
    if (dx)
        tq_gemm_ex_f32(dx, scratch, dy, w, n, in, out, out, in, in, 0, ex);
}
