/* tinyq — fx convolution as im2col + GEMM and its backward as GEMMs + col2im (nn_fx.h).
 * Integer only. Plain per-sample im2col over the whole output (the f32 path's chunking and
 * space-to-depth are speed measures; the fx path keeps the reference structure). */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

#include "fx_fast.h"

static int n_pos(const tq_conv_shape *g)
{
    return tq_conv_h_out(g) * tq_conv_w_out(g);
}

size_t tq_conv_col_size_fx(const tq_conv_shape *g)
{
    TQ_ASSERT(tq_conv_shape_valid(g));
    return (size_t)tq_conv_col_rows(g) * (size_t)n_pos(g);
}

size_t tq_conv_dcol_size_fx(const tq_conv_shape *g)
{
    return tq_conv_col_size_fx(g);
}

void tq_im2col_fx(int16_t *col, const int16_t *x, const tq_conv_shape *g)
{
    TQ_ASSERT(col && x && tq_conv_shape_valid(g));
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                int16_t *row = col + (size_t)((c * K + ki) * K + kj) * ho * wo;
                for (int oh = 0; oh < ho; oh++) {
                    const int ih = oh * S - P + ki;
                    for (int ow = 0; ow < wo; ow++) {
                        const int iw = ow * S - P + kj;
                        row[oh * wo + ow] = (ih >= 0 && ih < H && iw >= 0 && iw < W)
                                                ? x[((size_t)c * H + ih) * W + iw]
                                                : 0;
                    }
                }
            }
}

/* tq_im2col_fx for the fast kernels: the same copy, without padding (the network's
 * convolutions) free of per-tap bounds tests, so a strided gather per output row */
static void im2col_ex(int16_t *col, const int16_t *x, const tq_conv_shape *g, const tq_exec *ex)
{
    if (!tq_fx_fast(ex) || g->pad != 0) {
        tq_im2col_fx(col, x, g);
        return;
    }
#ifdef TQ_HAVE_X86_KERNELS
    if (g->k == 8 || g->k == 4) {
        (g->k == 8 ? tq_im2col_k8_avx2_fx : tq_im2col_k4_avx2_fx)(col, x, g);
        return;
    }
#endif
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride;
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                int16_t *row = col + (size_t)((c * K + ki) * K + kj) * ho * wo;
                const int16_t *src = x + ((size_t)c * H + ki) * W + kj;
                for (int oh = 0; oh < ho; oh++, row += wo, src += (size_t)S * W)
                    for (int ow = 0; ow < wo; ow++)
                        row[ow] = src[(size_t)ow * S];
            }
}

void tq_col2im_fx(int64_t *x, const int64_t *col, const tq_conv_shape *g)
{
    TQ_ASSERT(col && x && tq_conv_shape_valid(g));
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                const int64_t *row = col + (size_t)((c * K + ki) * K + kj) * ho * wo;
                for (int oh = 0; oh < ho; oh++) {
                    const int ih = oh * S - P + ki;
                    if (ih < 0 || ih >= H)
                        continue;
                    for (int ow = 0; ow < wo; ow++) {
                        const int iw = ow * S - P + kj;
                        if (iw >= 0 && iw < W)
                            x[((size_t)c * H + ih) * W + iw] += row[oh * wo + ow];
                    }
                }
            }
}

int tq_conv_forward_fx(int64_t *y, int16_t *col, const int16_t *x, int e_x, const int16_t *w,
                       int e_w, const int16_t *b, int e_b, int n, const tq_conv_shape *g)
{
    return tq_conv_forward_ex_fx(y, col, x, e_x, w, e_w, b, e_b, n, g, NULL);
}

int tq_conv_forward_ex_fx(int64_t *y, int16_t *col, const int16_t *x, int e_x, const int16_t *w,
                          int e_w, const int16_t *b, int e_b, int n, const tq_conv_shape *g,
                          const tq_exec *ex)
{
    TQ_ASSERT(y && col && x && w && b && n >= 1 && tq_conv_shape_valid(g));
    const int rows = tq_conv_col_rows(g), np = n_pos(g), e_y = e_x + e_w;
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    for (int s = 0; s < n; s++) {
        int64_t *ys = y + (size_t)s * g->c_out * np;
        im2col_ex(col, x + (size_t)s * in_size, g, ex);
        for (int o = 0; o < g->c_out; o++) {
            const int64_t bo = tq_fx_align(b[o], e_b, e_y, TQ_FX_ROUND_NEAREST, NULL);
            for (int p = 0; p < np; p++)
                ys[(size_t)o * np + p] = bo;
        }
        /* Y (C_out, P) += W_row (C_out, rows) X_col (rows, P) */
        tq_gemm_ex_fx(ys, w, col, g->c_out, np, rows, rows, np, np, TQ_GEMM_ACCUMULATE, ex);
    }
    return e_y;
}

void tq_conv_backward_fx(int64_t *dx, int64_t *dw, int64_t *db, int16_t *col, int64_t *dcol,
                         const int16_t *dy, const int16_t *x, const int16_t *w, int n,
                         const tq_conv_shape *g)
{
    tq_conv_backward_ex_fx(dx, dw, db, col, dcol, dy, x, w, n, g, NULL);
}

void tq_conv_backward_ex_fx(int64_t *dx, int64_t *dw, int64_t *db, int16_t *col, int64_t *dcol,
                            const int16_t *dy, const int16_t *x, const int16_t *w, int n,
                            const tq_conv_shape *g, const tq_exec *ex)
{
    TQ_ASSERT(dw && db && col && dy && x && w && n >= 1 && tq_conv_shape_valid(g));
    TQ_ASSERT(!dx || dcol);
    const int rows = tq_conv_col_rows(g), np = n_pos(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    for (int o = 0; o < g->c_out; o++) {
        int64_t s = 0;
        for (int i = 0; i < n; i++)
            for (int p = 0; p < np; p++)
                s += dy[((size_t)i * g->c_out + o) * np + p];
        db[o] = s;
    }
    for (int s = 0; s < n; s++) {
        const int16_t *dys = dy + (size_t)s * g->c_out * np;
        im2col_ex(col, x + (size_t)s * in_size, g, ex);
        /* dW (C_out, rows) += dY (C_out, P) X_col^T (P, rows); X_col stored (rows, P) */
        tq_gemm_ex_fx(dw, dys, col, g->c_out, rows, np, np, np, rows,
                      TQ_GEMM_TRANS_B | (s > 0 ? TQ_GEMM_ACCUMULATE : 0u), ex);
        if (dx) {
            int64_t *dxs = dx + (size_t)s * in_size;
            /* dX_col (rows, P) = W_row^T (rows, C_out) dY (C_out, P) */
            tq_gemm_ex_fx(dcol, w, dys, rows, np, g->c_out, rows, np, np, TQ_GEMM_TRANS_A, ex);
            for (size_t i = 0; i < in_size; i++)
                dxs[i] = 0;
            tq_col2im_fx(dxs, dcol, g);
        }
    }
}
