/* tinyq — int8 convolution: partial im2col (TQ_CONV_S8_COLS patches) + 2x2 dot blocks
 * (integer only). */
#include "tinyq/config.h"
#include "tinyq/s8.h"

#include "s8_dot.h"

static int out_size(int in, int k, int s, int p)
{
    return (in + 2 * p - k) / s + 1;
}

size_t tq_conv_scratch_size_s8(const tq_conv_shape *g)
{
    TQ_ASSERT(g != NULL);
    return (size_t)TQ_CONV_S8_COLS * TQ_S8_PATCH_BYTES *
           (size_t)tq_s8_patch_pitch(g->c_in * g->k * g->k);
}

/* patch p of x as int8 in (c, ki, kj) order; taps in the padding are pad_value */
static void gather_s8(int8_t *col, const int8_t *x, int p, int w_out, int8_t pad_value,
                      const tq_conv_shape *g)
{
    int oh = p / w_out, ow = p % w_out, k = g->k;
    int h0 = oh * g->stride - g->pad, w0 = ow * g->stride - g->pad;
    int inside = h0 >= 0 && w0 >= 0 && h0 + k <= g->h_in && w0 + k <= g->w_in;
    for (int c = 0; c < g->c_in; c++) {
        const int8_t *xc = x + (size_t)c * (size_t)g->h_in * (size_t)g->w_in;
        for (int ki = 0; ki < k; ki++, col += k) {
            int h = h0 + ki;
            const int8_t *row = xc + (size_t)h * (size_t)g->w_in + w0;
            if (inside) {
                memcpy(col, row, (size_t)k);
                continue;
            }
            for (int kj = 0; kj < k; kj++) {
                int wi = w0 + kj;
                col[kj] = h >= 0 && h < g->h_in && wi >= 0 && wi < g->w_in ? row[kj]
                                                                           : pad_value;
            }
        }
    }
}

/* patch p in the kernels' layout (s8_dot.h: int16 pairs on DSP targets) */
static void gather(tq_s8_patch *col, const int8_t *x, int p, int w_out, int8_t pad_value,
                   const tq_conv_shape *g)
{
#if TQ_S8_DSP
    const int k = g->k, c_in = g->c_in, h_in = g->h_in, w_in = g->w_in, kk = c_in * k * k;
    int oh = p / w_out, ow = p % w_out;
    int h0 = oh * g->stride - g->pad, w0 = ow * g->stride - g->pad;
    if (k % 4 == 0 && h0 >= 0 && w0 >= 0 && h0 + k <= h_in && w0 + k <= w_in) {
        /* the network's case: runs of k taps widened straight from the image */
        tq_s8_word *cw = (tq_s8_word *)(void *)col;
        const int8_t *xc = x + (size_t)h0 * (size_t)w_in + (size_t)w0;
        for (int c = 0; c < c_in; c++, xc += (size_t)h_in * (size_t)w_in) {
            const int8_t *xr = xc;
            if (k == 8) { /* conv1: two words a row, no inner loop */
                for (int ki = 0; ki < 8; ki++, xr += w_in, cw += 4) {
                    uint32_t v = tq_s8_ld4(xr), u = tq_s8_ld4(xr + 4);
                    cw[0] = __sxtb16(v);
                    cw[1] = tq_s8_sxtb16_ror8(v);
                    cw[2] = __sxtb16(u);
                    cw[3] = tq_s8_sxtb16_ror8(u);
                }
                continue;
            }
            if (k == 4) { /* conv2: one word a row */
                for (int ki = 0; ki < 4; ki++, xr += w_in, cw += 2) {
                    uint32_t v = tq_s8_ld4(xr);
                    cw[0] = __sxtb16(v);
                    cw[1] = tq_s8_sxtb16_ror8(v);
                }
                continue;
            }
            for (int ki = 0; ki < k; ki++, xr += w_in)
                for (int j = 0; j < k; j += 4, cw += 2) {
                    uint32_t v = tq_s8_ld4(xr + j);
                    cw[0] = __sxtb16(v);
                    cw[1] = tq_s8_sxtb16_ror8(v);
                }
        }
        return;
    }
    /* any other patch: int8 into the upper half of its column, widened in place */
    int8_t *tmp = (int8_t *)col + kk;
    gather_s8(tmp, x, p, w_out, pad_value, g);
    tq_s8_widen(col, tmp, kk);
#else
    gather_s8(col, x, p, w_out, pad_value, g);
#endif
}

/* output element i of channel c: int8 into y8, or int16 into y16 when y8 is NULL */
static inline void put(int8_t *y8, int16_t *y16, size_t i, int32_t acc, const tq_s8_requant *rq,
                       int c)
{
    int32_t v = tq_s8_out32(acc, rq, c);
    if (y8)
        y8[i] = (int8_t)v;
    else
        tq_s8_put16(y16, i, v);
}

/* the convolution into y8 (int8) or, when y8 is NULL, y16 (int16); inlined into both entries
 * so the store's branch folds away (the int8 conv1 would pay 3 instructions an output) */
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline void conv_run(int8_t *y8, int16_t *y16, int8_t *scratch, const int8_t *x,
                            const int8_t *w, const int32_t *kbias, int32_t in_zp,
                            const tq_s8_requant *rq, const tq_conv_shape *g)
{
    TQ_ASSERT(scratch && x && w && kbias && rq && g);
    TQ_ASSERT(g->c_in >= 1 && g->c_out >= 1 && g->k >= 1 && g->stride >= 1 && g->pad >= 0 &&
              g->k <= g->h_in + 2 * g->pad && g->k <= g->w_in + 2 * g->pad);
    TQ_ASSERT(in_zp >= -128 && in_zp <= 127);
    int h_out = out_size(g->h_in, g->k, g->stride, g->pad);
    int w_out = out_size(g->w_in, g->k, g->stride, g->pad);
    int np = h_out * w_out, kk = g->c_in * g->k * g->k;
    const tq_s8_requant rql = *rq; /* a copy the output stores (may alias) cannot change */
    rq = &rql;
    tq_s8_patch *c0 = (tq_s8_patch *)(void *)scratch, *c1 = c0 + tq_s8_patch_pitch(kk);
    for (int p = 0; p < np; p += 2) {
        int two = p + 1 < np;
        gather(c0, x, p, w_out, (int8_t)in_zp, g);
        if (two)
            gather(c1, x, p + 1, w_out, (int8_t)in_zp, g);
        else /* odd count: the second patch repeats the first, its results dropped */
            memcpy(c1, c0, (size_t)kk * sizeof *c0);
        size_t y0 = (size_t)p; /* output index of (channel o, position p) */
        int o = 0;
        for (; o + 2 <= g->c_out; o += 2, y0 += 2 * (size_t)np) {
            int32_t acc[2][2] = {{kbias[o], kbias[o + 1]}, {kbias[o], kbias[o + 1]}};
            const int8_t *wo = w + (size_t)o * (size_t)kk;
            if (kk == 256) /* both layers of the network: constant offsets */
                tq_s8_dot_2x2(acc, c0, wo, 256);
            else
                tq_s8_dot_2x2(acc, c0, wo, kk);
            put(y8, y16, y0, acc[0][0], rq, o);
            put(y8, y16, y0 + (size_t)np, acc[0][1], rq, o + 1);
            if (two) {
                put(y8, y16, y0 + 1, acc[1][0], rq, o);
                put(y8, y16, y0 + (size_t)np + 1, acc[1][1], rq, o + 1);
            }
        }
        if (o < g->c_out) {
            const int8_t *wa = w + (size_t)o * (size_t)kk;
            put(y8, y16, y0, tq_s8_dot_patch(kbias[o], c0, wa, kk), rq, o);
            if (two)
                put(y8, y16, y0 + 1, tq_s8_dot_patch(kbias[o], c1, wa, kk), rq, o);
        }
    }
}

void tq_conv_forward_s8(int8_t *y, int8_t *scratch, const int8_t *x, const int8_t *w,
                        const int32_t *kbias, int32_t in_zp, const tq_s8_requant *rq,
                        const tq_conv_shape *g)
{
    TQ_ASSERT(y != NULL);
    conv_run(y, NULL, scratch, x, w, kbias, in_zp, rq, g);
}

void tq_conv_forward16_s8(int16_t *y, int8_t *scratch, const int8_t *x, const int8_t *w,
                          const int32_t *kbias, int32_t in_zp, const tq_s8_requant *rq,
                          const tq_conv_shape *g)
{
    TQ_ASSERT(y && rq);
    TQ_ASSERT(rq->act_min >= INT16_MIN && rq->act_max <= INT16_MAX &&
              rq->act_min <= rq->act_max && rq->out_zp >= INT16_MIN && rq->out_zp <= INT16_MAX);
    conv_run(NULL, y, scratch, x, w, kbias, in_zp, rq, g);
}
