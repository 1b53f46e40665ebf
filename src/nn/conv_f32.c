/* tinyq — float32 convolution forward and backward on im2col + GEMM. */
#include "tinyq/conv.h"

#include "tinyq/config.h"
#include "tinyq/gemm.h"

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

size_t tq_conv_scratch_size_f32(const tq_conv_shape *g)
{
    int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    size_t gs = tq_gemm_scratch_size_f32(g->c_out, np, rows, 0);
    gs = zmax(gs, tq_gemm_scratch_size_f32(g->c_out, rows, np, TQ_GEMM_TRANS_B));
    gs = zmax(gs, tq_gemm_scratch_size_f32(rows, np, g->c_out, TQ_GEMM_TRANS_A));
    return (size_t)rows * np + gs;
}

void tq_conv_forward_f32(float *y, float *scratch, const float *x, const float *w,
                         const float *b, int n, const tq_conv_shape *g)
{
    TQ_ASSERT(y && scratch && x && w && b && n >= 1);
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
    float *col = scratch, *gs = scratch + (size_t)rows * np;
    for (int s = 0; s < n; s++) {
        float *ys = y + (size_t)s * out_size;
        tq_im2col_f32(col, x + (size_t)s * in_size, 0, np, g);
        /* bias first, then accumulate W_row * X_col onto it */
        for (int o = 0; o < g->c_out; o++)
            for (int p = 0; p < np; p++)
                ys[(size_t)o * np + p] = b[o];
        tq_gemm_f32(ys, gs, w, col, g->c_out, np, rows, rows, np, np, TQ_GEMM_ACCUMULATE);
    }
}

void tq_conv_backward_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                          const float *x, const float *w, int n, const tq_conv_shape *g)
{
    TQ_ASSERT(dw && db && scratch && dy && x && w && n >= 1);
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
    float *col = scratch, *gs = scratch + (size_t)rows * np;
    for (int o = 0; o < g->c_out; o++)
        db[o] = 0.0f;
    for (int s = 0; s < n; s++) {
        const float *dys = dy + (size_t)s * out_size;
        for (int o = 0; o < g->c_out; o++) {
            float acc = 0.0f;
            for (int p = 0; p < np; p++)
                acc += dys[(size_t)o * np + p];
            db[o] += acc;
        }
        /* dW (C_out, CKK) (+)= dY_s (C_out, P) * X_col^T; X_col (CKK, P) is B stored (n, k) */
        tq_im2col_f32(col, x + (size_t)s * in_size, 0, np, g);
        tq_gemm_f32(dw, gs, dys, col, g->c_out, rows, np, np, np, rows,
                    TQ_GEMM_TRANS_B | (s > 0 ? TQ_GEMM_ACCUMULATE : 0u));
        if (dx) {
            /* dX_col (CKK, P) = W_row^T * dY_s, reusing the column buffer */
            tq_gemm_f32(col, gs, w, dys, rows, np, g->c_out, rows, np, np, TQ_GEMM_TRANS_A);
            tq_col2im_f32(dx + (size_t)s * in_size, col, g);
        }
    }
}
