/* tinyq — im2col / col2im (eq. 24-26) for float32. */
#include "tinyq/conv.h"

#include "tinyq/config.h"

int tq_conv_h_out(const tq_conv_shape *g)
{
    return (g->h_in + 2 * g->pad - g->k) / g->stride + 1;
}

int tq_conv_w_out(const tq_conv_shape *g)
{
    return (g->w_in + 2 * g->pad - g->k) / g->stride + 1;
}

int tq_conv_col_rows(const tq_conv_shape *g)
{
    return g->c_in * g->k * g->k;
}

static void check_shape(const tq_conv_shape *g)
{
    TQ_ASSERT(g && g->c_in >= 1 && g->h_in >= 1 && g->w_in >= 1 && g->c_out >= 1);
    TQ_ASSERT(g->k >= 1 && g->stride >= 1 && g->pad >= 0);
    TQ_ASSERT(g->k <= g->h_in + 2 * g->pad && g->k <= g->w_in + 2 * g->pad);
}

void tq_im2col_f32(float *col, const float *x, int p0, int n_cols, const tq_conv_shape *g)
{
    check_shape(g);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int wo = tq_conv_w_out(g);
    TQ_ASSERT(col && x && p0 >= 0 && n_cols >= 1 && p0 + n_cols <= tq_conv_h_out(g) * wo);
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                float *row = col + (size_t)((c * K + ki) * K + kj) * n_cols;
                const float *xc = x + (size_t)c * H * W;
                int oh = p0 / wo, ow = p0 % wo;
                for (int j = 0; j < n_cols; j++) {
                    int ih = oh * S - P + ki, iw = ow * S - P + kj;
                    row[j] = (ih >= 0 && ih < H && iw >= 0 && iw < W) ? xc[ih * W + iw] : 0.0f;
                    if (++ow == wo) {
                        ow = 0;
                        oh++;
                    }
                }
            }
}

void tq_col2im_f32(float *x, const float *col, const tq_conv_shape *g)
{
    check_shape(g);
    TQ_ASSERT(x && col);
    const int H = g->h_in, W = g->w_in, K = g->k, S = g->stride, P = g->pad;
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), np = ho * wo;
    for (size_t i = 0; i < (size_t)g->c_in * H * W; i++)
        x[i] = 0.0f;
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++) {
                const float *row = col + (size_t)((c * K + ki) * K + kj) * np;
                float *xc = x + (size_t)c * H * W;
                for (int oh = 0; oh < ho; oh++) {
                    int ih = oh * S - P + ki;
                    if (ih < 0 || ih >= H)
                        continue;
                    for (int ow = 0; ow < wo; ow++) {
                        int iw = ow * S - P + kj;
                        if (iw >= 0 && iw < W)
                            xc[ih * W + iw] += row[oh * wo + ow];
                    }
                }
            }
}
