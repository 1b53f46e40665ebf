/* tinyq — float32 convolution forward and backward on im2col + GEMM. */
#include "tinyq/conv.h"

#include "tinyq/config.h"
#include "tinyq/gemm.h"

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

static int chunk_cols(const tq_conv_shape *g)
{
    int np = tq_conv_h_out(g) * tq_conv_w_out(g);
    return np < TQ_CONV_CHUNK ? np : TQ_CONV_CHUNK;
}

/* floats of the column block: packed forward operand, packed transpose, or plain dX_col */
static size_t col_floats(const tq_conv_shape *g)
{
    int rows = tq_conv_col_rows(g), nc = chunk_cols(g);
    size_t s = tq_gemm_packed_b_size(nc, rows);
    s = zmax(s, tq_gemm_packed_b_size(rows, nc));
    return zmax(s, (size_t)rows * nc);
}

size_t tq_conv_scratch_size_f32(const tq_conv_shape *g)
{
    int rows = tq_conv_col_rows(g), nc = chunk_cols(g);
    size_t gs = tq_gemm_scratch_size_f32(g->c_out, nc, rows, TQ_GEMM_B_PACKED);
    gs = zmax(gs, tq_gemm_scratch_size_f32(g->c_out, rows, nc, TQ_GEMM_B_PACKED));
    gs = zmax(gs, tq_gemm_scratch_size_f32(rows, nc, g->c_out, TQ_GEMM_TRANS_A));
    return col_floats(g) + gs;
}

void tq_conv_forward_f32(float *y, float *scratch, const float *x, const float *w,
                         const float *b, int n, const tq_conv_shape *g)
{
    TQ_ASSERT(y && scratch && x && w && b && n >= 1);
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const int chunk = chunk_cols(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
    float *col = scratch, *gs = scratch + col_floats(g);
    for (int s = 0; s < n; s++) {
        float *ys = y + (size_t)s * out_size;
        const float *xs = x + (size_t)s * in_size;
        /* bias first, then accumulate W_row * X_col onto it */
        for (int o = 0; o < g->c_out; o++)
            for (int p = 0; p < np; p++)
                ys[(size_t)o * np + p] = b[o];
        for (int p0 = 0; p0 < np; p0 += chunk) {
            int nc = np - p0 < chunk ? np - p0 : chunk;
            tq_im2col_packed_f32(col, xs, p0, nc, g);
            tq_gemm_f32(ys + p0, gs, w, col, g->c_out, nc, rows, rows, 0, np,
                        TQ_GEMM_ACCUMULATE | TQ_GEMM_B_PACKED);
        }
    }
}

void tq_conv_backward_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                          const float *x, const float *w, int n, const tq_conv_shape *g)
{
    TQ_ASSERT(dw && db && scratch && dy && x && w && n >= 1);
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const int chunk = chunk_cols(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
    float *col = scratch, *gs = scratch + col_floats(g);
    for (int o = 0; o < g->c_out; o++)
        db[o] = 0.0f;
    for (int s = 0; s < n; s++) {
        const float *dys = dy + (size_t)s * out_size;
        const float *xs = x + (size_t)s * in_size;
        float *dxs = dx ? dx + (size_t)s * in_size : NULL;
        for (int o = 0; o < g->c_out; o++) {
            float acc = 0.0f;
            for (int p = 0; p < np; p++)
                acc += dys[(size_t)o * np + p];
            db[o] += acc;
        }
        if (dxs)
            for (size_t i = 0; i < in_size; i++)
                dxs[i] = 0.0f;
        for (int p0 = 0; p0 < np; p0 += chunk) {
            int nc = np - p0 < chunk ? np - p0 : chunk;
            /* dW (C_out, CKK) (+)= dY (C_out, nc) * X_col^T, X_col^T packed straight from x.
             * The first chunk of the first sample overwrites. */
            tq_im2col_packed_t_f32(col, xs, p0, nc, g);
            tq_gemm_f32(dw, gs, dys + p0, col, g->c_out, rows, nc, np, 0, rows,
                        TQ_GEMM_B_PACKED | (s > 0 || p0 > 0 ? TQ_GEMM_ACCUMULATE : 0u));
            if (dxs) {
                /* dX_col (CKK, nc) = W_row^T * dY, reusing the column buffer, then col2im */
                tq_gemm_f32(col, gs, w, dys + p0, rows, nc, g->c_out, rows, np, nc,
                            TQ_GEMM_TRANS_A);
                tq_col2im_f32(dxs, col, p0, nc, g);
            }
        }
    }
}
