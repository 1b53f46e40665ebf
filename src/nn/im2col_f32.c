/* tinyq — im2col / col2im (eq. 24-26) for float32. */
#include "tinyq/conv.h"

#include <limits.h>

#include "tinyq/config.h"

#include "vec4.h"

static void check_shape(const tq_conv_shape *g)
{
    TQ_ASSERT(tq_conv_shape_valid(g));
}

#if defined(__GNUC__)
/* No padding, stride > 1, K a multiple of 4: each column's K taps of one kernel row are K
 * consecutive pixels, so 4 columns x 4 taps go through a 4 x 4 transpose in registers (the
 * batch-1 forward's blocks were a scalar gather per float). Rows ld floats apart (a packed-B
 * panel is such a block with ld = TQ_GEMM_NR); columns past a multiple of 4 are copied one by
 * one. */
static void im2col_rows4(float *restrict col, size_t ld, const float *restrict x, int p0,
                         int n_cols, const tq_conv_shape *g)
{
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, wo = tq_conv_w_out(g);
    const size_t plane = (size_t)H * W;
    for (int j = 0; j < n_cols; j += 4) {
        const int nj = n_cols - j < 4 ? n_cols - j : 4;
        size_t off[4]; /* each column's first pixel; the offsets repeat for every (c, ki) */
        for (int u = 0; u < 4; u++) {
            const int p = p0 + j + (u < nj ? u : 0);
            off[u] = (size_t)(p / wo) * S * W + (size_t)(p % wo) * S;
        }
        for (int c = 0; c < g->c_in; c++)
            for (int ki = 0; ki < K; ki++) {
                const float *xr = x + c * plane + (size_t)ki * W;
                float *row = col + (size_t)((c * K + ki) * K) * ld + j;
                if (nj < 4) { /* the last columns, fewer than 4 */
                    for (int u = 0; u < nj; u++)
                        for (int kj = 0; kj < K; kj++)
                            row[(size_t)kj * ld + u] = xr[off[u] + kj];
                    continue;
                }
                for (int kj = 0; kj < K; kj += 4) {
                    tq_v4f r0, r1, r2, r3;
                    memcpy(&r0, xr + off[0] + kj, sizeof r0);
                    memcpy(&r1, xr + off[1] + kj, sizeof r1);
                    memcpy(&r2, xr + off[2] + kj, sizeof r2);
                    memcpy(&r3, xr + off[3] + kj, sizeof r3);
                    tq_transpose4_v(row + (size_t)kj * ld, ld, r0, r1, r2, r3);
                }
            }
    }
}
#endif

void tq_im2col_f32(float *col, const float *x, int p0, int n_cols, const tq_conv_shape *g)
{
    check_shape(g);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int wo = tq_conv_w_out(g);
    TQ_ASSERT(col && x && p0 >= 0 && n_cols >= 1 && p0 + n_cols <= tq_conv_h_out(g) * wo);
#if defined(__GNUC__)
    if (P == 0 && K % 4 == 0 && S > 1) {
        im2col_rows4(col, (size_t)n_cols, x, p0, n_cols, g);
        return;
    }
#endif
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                float *row = col + (size_t)((c * K + ki) * K + kj) * n_cols;
                const float *xc = x + (size_t)c * H * W;
                /* output columns whose tap iw = ow*S - P + kj lies inside 0..W-1 */
                int ow_lo = P > kj ? (P - kj + S - 1) / S : 0;
                int ow_hi = W - 1 + P - kj < 0 ? 0 : (W - 1 + P - kj) / S + 1;
                if (ow_hi > wo)
                    ow_hi = wo;
                /* walk the patch range one output row segment at a time */
                for (int j = 0, p = p0; j < n_cols;) {
                    int oh = p / wo, ow0 = p % wo;
                    int len = wo - ow0 < n_cols - j ? wo - ow0 : n_cols - j;
                    int ih = oh * S - P + ki;
                    /* dst[ow - ow0] for ow in ow0 .. ow0+len-1 (row + j - ow0 may point
                     * before the array: undefined behaviour even unused) */
                    float *dst = row + j;
                    int a = ow0, b = ow0 + len;
                    if (ih < 0 || ih >= H) {
                        for (int ow = a; ow < b; ow++)
                            dst[ow - ow0] = 0.0f;
                    } else {
                        int lo = ow_lo > a ? ow_lo : a, hi = ow_hi < b ? ow_hi : b;
                        if (hi < lo)
                            hi = lo;
                        const float *src = xc + (size_t)ih * W;
                        const int off = kj - P;
                        for (int ow = a; ow < lo; ow++)
                            dst[ow - ow0] = 0.0f;
                        for (int ow = lo; ow < hi; ow++)
                            dst[ow - ow0] = src[ow * S + off];
                        for (int ow = hi; ow < b; ow++)
                            dst[ow - ow0] = 0.0f;
                    }
                    j += len;
                    p += len;
                }
            }
}

#define PNR TQ_GEMM_NR

void tq_im2col_packed_f32(float *colp, const float *x, int p0, int n_cols,
                          const tq_conv_shape *g)
{
    check_shape(g);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int wo = tq_conv_w_out(g), rows = tq_conv_col_rows(g);
    TQ_ASSERT(colp && x && p0 >= 0 && n_cols >= 1 && p0 + n_cols <= tq_conv_h_out(g) * wo);
    for (int q0 = 0; q0 < n_cols; q0 += PNR) {
        const int nv = n_cols - q0 < PNR ? n_cols - q0 : PNR;
        int ihb[PNR], iwb[PNR], base[PNR];
        for (int jj = 0; jj < PNR; jj++) {
            int p = p0 + q0 + (jj < nv ? jj : 0);
            ihb[jj] = (p / wo) * S - P;
            iwb[jj] = (p % wo) * S - P;
            base[jj] = ihb[jj] * W + iwb[jj];
        }
        float *dst = colp + (size_t)q0 * rows;
#if defined(__GNUC__)
        if (P == 0 && K % 4 == 0 && S > 1) { /* the panel is a (rows, PNR) block */
            im2col_rows4(dst, PNR, x, p0 + q0, nv, g);
            for (int r = 0; r < rows && nv < PNR; r++)
                for (int jj = nv; jj < PNR; jj++)
                    dst[(size_t)r * PNR + jj] = 0.0f;
            continue;
        }
#endif
        if (S == 1 && P == 0) {
            /* stride 1: the panel's patches read runs of consecutive pixels, one run per
             * output row they span; the same runs for every row of the panel */
            int seg_d[PNR], seg_len[PNR], seg_s[PNR], n_seg = 0;
            for (int jj = 0; jj < nv;) {
                int p = p0 + q0 + jj, ow = p % wo;
                int len = wo - ow < nv - jj ? wo - ow : nv - jj;
                seg_d[n_seg] = jj;
                seg_s[n_seg] = (p / wo) * W + ow;
                seg_len[n_seg++] = len;
                jj += len;
            }
            for (int c = 0; c < g->c_in; c++)
                for (int ki = 0; ki < K; ki++)
                    for (int kj = 0; kj < K; kj++) {
                        const float *xk = x + (size_t)c * H * W + (size_t)ki * W + kj;
                        for (int u = 0; u < n_seg; u++) {
                            const float *src = xk + seg_s[u];
                            float *d = dst + seg_d[u];
                            for (int t = 0; t < seg_len[u]; t++)
                                d[t] = src[t];
                        }
                        for (int jj = nv; jj < PNR; jj++)
                            dst[jj] = 0.0f;
                        dst += PNR;
                    }
            continue;
        }
        for (int c = 0; c < g->c_in; c++) {
            const float *xc = x + (size_t)c * H * W;
            for (int ki = 0; ki < K; ki++)
                for (int kj = 0; kj < K; kj++) {
                    if (P == 0 && nv == PNR) {
                        /* no padding, full panel: a fixed-length gather */
                        const float *xk = xc + (size_t)ki * W + kj;
                        for (int jj = 0; jj < PNR; jj++)
                            dst[jj] = xk[base[jj]];
                    } else {
                        for (int jj = 0; jj < nv; jj++) {
                            int ih = ihb[jj] + ki, iw = iwb[jj] + kj;
                            dst[jj] = (ih >= 0 && ih < H && iw >= 0 && iw < W)
                                          ? xc[ih * W + iw] : 0.0f;
                        }
                        for (int jj = nv; jj < PNR; jj++)
                            dst[jj] = 0.0f;
                    }
                    dst += PNR;
                }
        }
    }
}

void tq_im2col_packed_t_f32(float *colpt, const float *x, int p0, int n_cols,
                            const tq_conv_shape *g)
{
    check_shape(g);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int wo = tq_conv_w_out(g), rows = tq_conv_col_rows(g);
    TQ_ASSERT(colpt && x && p0 >= 0 && n_cols >= 1 && p0 + n_cols <= tq_conv_h_out(g) * wo);
    for (int r0 = 0; r0 < rows; r0 += PNR) {
        const int nv = rows - r0 < PNR ? rows - r0 : PNR;
        int kio[PNR], kjo[PNR];
        size_t off[PNR];
        for (int jj = 0; jj < nv; jj++) {
            int r = r0 + jj, c = r / (K * K);
            kio[jj] = (r / K) % K;
            kjo[jj] = r % K;
            off[jj] = (size_t)c * H * W + (size_t)kio[jj] * W + (size_t)kjo[jj];
        }
        /* rows of the panel that read consecutive pixels (kj, kj+1, ...) form runs */
        int run_d[PNR], run_len[PNR], n_runs = 0;
        size_t run_s[PNR];
        for (int jj = 0; jj < nv; jj++) {
            if (jj > 0 && off[jj] == off[jj - 1] + 1) {
                run_len[n_runs - 1]++;
            } else {
                run_d[n_runs] = jj;
                run_s[n_runs] = off[jj];
                run_len[n_runs++] = 1;
            }
        }
        float *dst = colpt + (size_t)r0 * n_cols;
        for (int j = 0, p = p0; j < n_cols; j++, p++) {
            int ihb = (p / wo) * S - P, iwb = (p % wo) * S - P;
            if (P == 0) {
                const float *xp = x + (size_t)ihb * W + iwb;
                for (int u = 0; u < n_runs; u++) {
                    const float *src = xp + run_s[u];
                    float *d = dst + run_d[u];
                    for (int t = 0; t < run_len[u]; t++)
                        d[t] = src[t];
                }
            } else {
                for (int jj = 0; jj < nv; jj++) {
                    int ih = ihb + kio[jj], iw = iwb + kjo[jj];
                    dst[jj] = (ih >= 0 && ih < H && iw >= 0 && iw < W)
                                  ? x[off[jj] - (size_t)kio[jj] * W - (size_t)kjo[jj] +
                                      (size_t)ih * W + (size_t)iw]
                                  : 0.0f;
                }
            }
            for (int jj = nv; jj < PNR; jj++)
                dst[jj] = 0.0f;
            dst += PNR;
        }
    }
}

void tq_col2im_f32(float *x, const float *col, int p0, int n_cols, const tq_conv_shape *g)
{
    check_shape(g);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int wo = tq_conv_w_out(g);
    TQ_ASSERT(x && col && p0 >= 0 && n_cols >= 1 && p0 + n_cols <= tq_conv_h_out(g) * wo);
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                const float *row = col + (size_t)((c * K + ki) * K + kj) * n_cols;
                float *xc = x + (size_t)c * H * W;
                int ow_lo = P > kj ? (P - kj + S - 1) / S : 0;
                int ow_hi = W - 1 + P - kj < 0 ? 0 : (W - 1 + P - kj) / S + 1;
                if (ow_hi > wo)
                    ow_hi = wo;
                for (int j = 0, p = p0; j < n_cols;) {
                    int oh = p / wo, ow0 = p % wo;
                    int len = wo - ow0 < n_cols - j ? wo - ow0 : n_cols - j;
                    int ih = oh * S - P + ki;
                    if (ih >= 0 && ih < H) {
                        const float *srcrow = row + j; /* srcrow[ow - ow0], as in im2col */
                        int lo = ow_lo > ow0 ? ow_lo : ow0;
                        int hi = ow_hi < ow0 + len ? ow_hi : ow0 + len;
                        float *dst = xc + (size_t)ih * W;
                        const int off = kj - P;
                        for (int ow = lo; ow < hi; ow++)
                            dst[ow * S + off] += srcrow[ow - ow0];
                    }
                    j += len;
                    p += len;
                }
            }
}
