/* tinyq — convolution geometry (conv.h): output sizes and shape validation. Integer only,
 * shared by the f32 and the fx convolutions. */
#include "tinyq/conv.h"

#include <limits.h>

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

int tq_conv_shape_valid(const tq_conv_shape *g)
{
    if (!g || g->c_in < 1 || g->h_in < 1 || g->w_in < 1 || g->c_out < 1 || g->k < 1 ||
        g->stride < 1 || g->pad < 0)
        return 0;
    /* in 64 bits, so that the check itself cannot overflow */
    const long long hp = g->h_in + 2LL * g->pad, wp = g->w_in + 2LL * g->pad;
    if (g->k > hp || g->k > wp || hp > INT_MAX || wp > INT_MAX)
        return 0;
    if (hp * wp > INT_MAX) /* an index into one padded plane fits (no overflow: both < 2^31) */
        return 0;
    const long long kk = (long long)g->k * g->k, ho = (hp - g->k) / g->stride + 1,
                    wo = (wp - g->k) / g->stride + 1;
    return g->c_in <= INT_MAX / kk && ho * wo <= INT_MAX;
}
