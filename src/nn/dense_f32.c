/* tinyq — float32 dense layer on GEMM. */
#include "tinyq/dense.h"

#include "tinyq/config.h"
#include "tinyq/gemm.h"

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

size_t tq_dense_scratch_size_f32(int n, int in, int out)
{
    size_t s = tq_gemm_scratch_size_f32(n, out, in, TQ_GEMM_TRANS_B);
    s = zmax(s, tq_gemm_scratch_size_f32(out, in, n, TQ_GEMM_TRANS_A));
    return zmax(s, tq_gemm_scratch_size_f32(n, in, out, 0));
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
