/* tinyq — fx dense layer on the fx GEMM (nn_fx.h). Integer only. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

int tq_dense_forward_fx(int64_t *y, const int16_t *x, int e_x, const int16_t *w, int e_w,
                        const int16_t *b, int e_b, int n, int in, int out)
{
    return tq_dense_forward_ex_fx(y, x, e_x, w, e_w, b, e_b, n, in, out, NULL);
}

int tq_dense_forward_ex_fx(int64_t *y, const int16_t *x, int e_x, const int16_t *w, int e_w,
                           const int16_t *b, int e_b, int n, int in, int out, const tq_exec *ex)
{
    TQ_ASSERT(y && x && w && b && n >= 1 && in >= 1 && out >= 1);
    const int e_y = e_x + e_w;
    for (int o = 0; o < out; o++) {
        int64_t bo = tq_fx_align(b[o], e_b, e_y, TQ_FX_ROUND_NEAREST, NULL);
        for (int s = 0; s < n; s++)
            y[(size_t)s * out + o] = bo;
    }
    tq_gemm_ex_fx(y, x, w, n, out, in, in, in, out, TQ_GEMM_TRANS_B | TQ_GEMM_ACCUMULATE, ex);
    return e_y;
}

void tq_dense_backward_fx(int64_t *dx, int64_t *dw, int64_t *db, const int16_t *dy,
                          const int16_t *x, const int16_t *w, int n, int in, int out)
{
    tq_dense_backward_ex_fx(dx, dw, db, dy, x, w, n, in, out, NULL);
}

void tq_dense_backward_ex_fx(int64_t *dx, int64_t *dw, int64_t *db, const int16_t *dy,
                             const int16_t *x, const int16_t *w, int n, int in, int out,
                             const tq_exec *ex)
{
    TQ_ASSERT(dw && db && dy && x && w && n >= 1 && in >= 1 && out >= 1);
    for (int o = 0; o < out; o++) {
        int64_t s = 0;
        for (int i = 0; i < n; i++)
            s += dy[(size_t)i * out + o];
        db[o] = s;
    }
    /* dW (out, in) = dY^T (out, N) X (N, in) */
    tq_gemm_ex_fx(dw, dy, x, out, in, n, out, in, in, TQ_GEMM_TRANS_A, ex);
    if (dx)
        tq_gemm_ex_fx(dx, dy, w, n, in, out, out, in, in, 0, ex);
}
