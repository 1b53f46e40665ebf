/* tinyq tests — the int8 kernels and network (s8.h, net_s8.h) bit for bit against plain
 * references written here from the TFLite definitions: the convolution as a direct 7-loop sum
 * of (x - in_zp) * w with padding contributing nothing and the unfolded int32 bias, the
 * requantization from its rounding rules in 64-bit arithmetic (round half up for the doubling
 * high multiply, half away from zero for the power-of-two division). Scratch and workspace
 * sizes are checked against what the kernels touch (guard bytes after the buffer stay, and
 * the last byte of the buffer is used). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "tinyq/net_s8.h"
#include "tinyq/rng.h"
#include "tinyq/s8.h"

/* ---- references ---------------------------------------------------------------------- */

static int64_t floor_div(int64_t a, int64_t b) /* b > 0 */
{
    int64_t q = a / b;
    return (a % b != 0 && a < 0) ? q - 1 : q;
}

static int32_t ref_requant(int32_t acc, int32_t mult, int32_t shift)
{
    int64_t a = acc;
    if (shift > 0) {
        a *= (int64_t)1 << shift;
        a = a > INT32_MAX ? INT32_MAX : a < INT32_MIN ? INT32_MIN : a;
    }
    int64_t hi;
    if (a == INT32_MIN && mult == INT32_MIN)
        hi = INT32_MAX;
    else /* round half up of a * mult / 2^31 */
        hi = floor_div(2 * a * (int64_t)mult + ((int64_t)1 << 31), (int64_t)1 << 32);
    if (shift >= 0)
        return (int32_t)hi;
    int64_t d = (int64_t)1 << -shift, h = d / 2; /* half away from zero */
    return (int32_t)(hi >= 0 ? (hi + h) / d : -((-hi + h) / d));
}

static int8_t ref_out(int64_t acc, const tq_s8_requant *rq, int c)
{
    int32_t v = ref_requant((int32_t)acc, rq->mult[c], rq->shift[c]) + rq->out_zp;
    return (int8_t)(v < rq->act_min ? rq->act_min : v > rq->act_max ? rq->act_max : v);
}

/* int16 output: the same requantization, clamp to [act_min, act_max] in int16 */
static int16_t ref_out16(int64_t acc, const tq_s8_requant *rq, int c)
{
    int64_t v = (int64_t)ref_requant((int32_t)acc, rq->mult[c], rq->shift[c]) + rq->out_zp;
    return (int16_t)(v < rq->act_min ? rq->act_min : v > rq->act_max ? rq->act_max : v);
}

/* int16 x int16 sums in 64 bits, plus the bias, rounded half up to units of 2^8 */
static void ref_acc16(int32_t *y, const int16_t *x, const int16_t *w, const int32_t *bias,
                      int in, int out)
{
    for (int o = 0; o < out; o++) {
        int64_t acc = bias[o];
        for (int i = 0; i < in; i++)
            acc += (int64_t)x[i] * w[o * in + i];
        y[o] = (int32_t)floor_div(acc + 128, 256);
    }
}

/* into y (int8) or, when y is NULL, y16 (int16) */
static void ref_conv(int8_t *y, int16_t *y16, const int8_t *x, const int8_t *w,
                     const int32_t *bias, int32_t in_zp, const tq_s8_requant *rq,
                     const tq_conv_shape *g)
{
    int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), k = g->k;
    for (int o = 0; o < g->c_out; o++)
        for (int i = 0; i < ho; i++)
            for (int j = 0; j < wo; j++) {
                int64_t acc = bias[o];
                for (int c = 0; c < g->c_in; c++)
                    for (int a = 0; a < k; a++)
                        for (int b = 0; b < k; b++) {
                            int h = i * g->stride - g->pad + a, v = j * g->stride - g->pad + b;
                            if (h < 0 || h >= g->h_in || v < 0 || v >= g->w_in)
                                continue;
                            acc += (int64_t)(x[(c * g->h_in + h) * g->w_in + v] - in_zp) *
                                   w[((o * g->c_in + c) * k + a) * k + b];
                        }
                if (y)
                    y[(o * ho + i) * wo + j] = ref_out(acc, rq, o);
                else
                    y16[(o * ho + i) * wo + j] = ref_out16(acc, rq, o);
            }
}

/* int16 input (zero point 0) */
static void ref_dense_acc_x16(int64_t *y, const int16_t *x, const int8_t *w, const int32_t *bias,
                              int in, int out)
{
    for (int o = 0; o < out; o++) {
        int64_t acc = bias[o];
        for (int i = 0; i < in; i++)
            acc += (int64_t)x[i] * w[o * in + i];
        y[o] = acc;
    }
}

static void ref_dense_acc(int64_t *y, const int8_t *x, const int8_t *w, const int32_t *bias,
                          int32_t in_zp, int in, int out)
{
    for (int o = 0; o < out; o++) {
        int64_t acc = bias[o];
        for (int i = 0; i < in; i++)
            acc += (int64_t)(x[i] - in_zp) * w[o * in + i];
        y[o] = acc;
    }
}

/* ---- random data --------------------------------------------------------------------- */

static tq_rng rng;

static int32_t rnd(int32_t lo, int32_t hi) /* inclusive; in 64 bits: hi - lo can pass 2^31 */
{
    return (int32_t)((int64_t)lo + tq_rng_below(&rng, (uint32_t)((int64_t)hi - lo + 1)));
}

static void fill_s8(int8_t *p, size_t n, int lo, int hi)
{
    for (size_t i = 0; i < n; i++)
        p[i] = (int8_t)rnd(lo, hi);
}

/* multipliers and shifts that keep outputs spread over the int8 range for k taps */
static void fill_requant(int32_t *mult, int32_t *shift, int n, int k)
{
    int base = 6; /* acc ~ sqrt(k) * 127 * 128 / 3: divide by about 2^(6 + log2 sqrt k) */
    while ((1 << (2 * (base - 6))) < k)
        base++;
    for (int c = 0; c < n; c++) {
        mult[c] = rnd(1 << 30, INT32_MAX);
        shift[c] = -rnd(base - 2, base + 2);
    }
}

/* ---- tests --------------------------------------------------------------------------- */

static void test_requant(void **state)
{
    (void)state;
    static const int32_t accs[] = {0,     1,      -1,      2,          -2,        3,
                                   -3,    1 << 20, -(1 << 20), INT32_MAX, INT32_MIN, 12345,
                                   -12345};
    for (int s = TQ_S8_SHIFT_MIN; s <= TQ_S8_SHIFT_MAX; s++)
        for (size_t i = 0; i < sizeof accs / sizeof accs[0]; i++) {
            int32_t ms[] = {0, 1 << 30, INT32_MAX, 1518500250};
            for (int j = 0; j < 4; j++)
                assert_int_equal(tq_requant_s8(accs[i], ms[j], s),
                                 ref_requant(accs[i], ms[j], s));
        }
    /* ties: acc * 2^30 / 2^31 = acc / 2 exactly, then a shift of 1: both roundings meet */
    for (int32_t a = -9; a <= 9; a++) {
        assert_int_equal(tq_requant_s8(a, 1 << 30, 0), ref_requant(a, 1 << 30, 0));
        assert_int_equal(tq_requant_s8(a, 1 << 30, -1), ref_requant(a, 1 << 30, -1));
    }
    assert_int_equal(tq_requant_s8(1, 1 << 30, 0), 1);   /* 0.5 -> 1 (half up) */
    assert_int_equal(tq_requant_s8(-1, 1 << 30, 0), 0);  /* -0.5 -> 0 (half up) */
    assert_int_equal(tq_requant_s8(3, 1 << 30, -1), 1);  /* 1 (0.75 rounded) / 2 -> 1 */
    assert_int_equal(tq_requant_s8(-6, 1 << 30, -1), -2); /* -3 / 2 = -1.5 -> -2 (away) */
    for (int it = 0; it < 200000; it++) {
        int32_t acc = (int32_t)tq_rng_u32(&rng) >> rnd(0, 31);
        int32_t m = rnd(1 << 30, INT32_MAX);
        int32_t s = rnd(TQ_S8_SHIFT_MIN, TQ_S8_SHIFT_MAX);
        if (tq_requant_s8(acc, m, s) != ref_requant(acc, m, s))
            fail_msg("requant(%d, %d, %d) = %d, reference %d", acc, m, s,
                     tq_requant_s8(acc, m, s), ref_requant(acc, m, s));
    }
}

#define GUARD 64

/* one convolution against the reference, scratch exactly as large as the query says */
static void check_conv(const tq_conv_shape *g)
{
    assert_true(tq_conv_shape_valid(g));
    int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), kk = g->c_in * g->k * g->k;
    size_t nx = (size_t)g->c_in * g->h_in * g->w_in, ny = (size_t)g->c_out * ho * wo;
    size_t nw = (size_t)g->c_out * kk, ns = tq_conv_scratch_size_s8(g);
    int8_t *x = malloc(nx), *w = malloc(nw), *y = malloc(ny + GUARD), *yr = malloc(ny);
    int8_t *scr = malloc(ns + GUARD);
    int32_t *b = malloc(sizeof(int32_t) * g->c_out), *kb = malloc(sizeof(int32_t) * g->c_out);
    int32_t *mult = malloc(sizeof(int32_t) * g->c_out), *shift = malloc(sizeof(int32_t) * g->c_out);
    assert_true(x && w && y && yr && scr && b && kb && mult && shift);
    fill_s8(x, nx, -128, 127);
    fill_s8(w, nw, -127, 127);
    for (int o = 0; o < g->c_out; o++)
        b[o] = rnd(-20000, 20000);
    fill_requant(mult, shift, g->c_out, kk);
    int32_t in_zp = rnd(-128, 127);
    tq_s8_requant rq = {mult, shift, rnd(-128, 0), 0, 127};
    rq.act_min = rnd(0, 1) ? rq.out_zp : -128; /* ReLU folded, or none */
    tq_s8_fold_bias(kb, b, w, in_zp, g->c_out, kk);
    memset(scr, 0x5a, ns + GUARD);
    memset(y, 0x5a, ny + GUARD);
    tq_conv_forward_s8(y, scr, x, w, kb, in_zp, &rq, g);
    ref_conv(yr, NULL, x, w, b, in_zp, &rq, g);
    for (size_t i = 0; i < ny; i++)
        if (y[i] != yr[i])
            fail_msg("conv c_in %d %dx%d c_out %d k %d s %d p %d: y[%zu] = %d, reference %d",
                     g->c_in, g->h_in, g->w_in, g->c_out, g->k, g->stride, g->pad, i, y[i],
                     yr[i]);
    for (int i = 0; i < GUARD; i++) {
        assert_int_equal((uint8_t)scr[ns + (size_t)i], 0x5a); /* the query is not too small */
        assert_int_equal((uint8_t)y[ny + (size_t)i], 0x5a);
    }
    /* the query is not too large: with two or more patches the last scratch byte is used */
    if (ho * wo >= 2) {
        memset(scr, 0x5a, ns); /* every tap and padding value below differs from 0x5a */
        for (size_t i = 0; i < nx; i++)
            x[i] = (int8_t)(0x5a ^ 0x7f);
        tq_conv_forward_s8(y, scr, x, w, kb, (int8_t)(0x5a ^ 0x7f), &rq, g);
        assert_int_not_equal((uint8_t)scr[ns - 1], 0x5a);
    }
    /* int16 output (the network's h2): the same accumulators, shifts 4 smaller (16 times the
     * int8 range), clamped to a random ReLU range of up to 15 bits, or none */
    fill_s8(x, nx, -128, 127);
    for (int o = 0; o < g->c_out; o++)
        shift[o] += 4;
    tq_s8_requant r16 = {mult, shift, rnd(-2000, 0), 0, rnd(1, 32767)};
    r16.act_min = rnd(0, 1) ? r16.out_zp : -32768;
    r16.act_max = r16.act_max < r16.act_min ? r16.act_min : r16.act_max;
    int16_t *y16 = malloc(2 * (ny + GUARD)), *y16r = malloc(2 * ny);
    assert_true(y16 && y16r);
    memset(y16, 0x5a, 2 * (ny + GUARD));
    memset(scr, 0x5a, ns + GUARD);
    tq_conv_forward16_s8(y16, scr, x, w, kb, in_zp, &r16, g);
    ref_conv(NULL, y16r, x, w, b, in_zp, &r16, g);
    for (size_t i = 0; i < ny; i++)
        if (y16[i] != y16r[i])
            fail_msg("conv16 c_in %d %dx%d c_out %d k %d s %d p %d: y[%zu] = %d, reference %d",
                     g->c_in, g->h_in, g->w_in, g->c_out, g->k, g->stride, g->pad, i, y16[i],
                     y16r[i]);
    for (int i = 0; i < GUARD; i++) {
        assert_int_equal((uint8_t)scr[ns + (size_t)i], 0x5a);
        assert_int_equal((uint16_t)y16[ny + (size_t)i], 0x5a5a);
    }
    free(y16), free(y16r);
    free(x), free(w), free(y), free(yr), free(scr), free(b), free(kb), free(mult), free(shift);
}

static void test_conv_shapes(void **state)
{
    (void)state;
    /* the network's two layers */
    const tq_conv_shape c1 = {4, 84, 84, 16, 8, 4, 0}, c2 = {16, 20, 20, 32, 4, 2, 0};
    check_conv(&c1);
    check_conv(&c2);
    /* odd filter and patch counts, padding, K not a multiple of 4, 1x1 */
    const tq_conv_shape fixed[] = {
        {1, 5, 5, 1, 3, 1, 1}, {3, 7, 6, 5, 3, 2, 1}, {2, 4, 4, 3, 1, 1, 0},
        {5, 9, 9, 7, 5, 2, 2}, {4, 8, 8, 2, 8, 4, 0}, {1, 1, 1, 1, 1, 1, 0},
        {16, 6, 6, 3, 4, 2, 0}, {2, 3, 3, 4, 3, 1, 2},
    };
    for (size_t i = 0; i < sizeof fixed / sizeof fixed[0]; i++)
        check_conv(&fixed[i]);
    for (int it = 0; it < 60; it++) {
        tq_conv_shape g;
        g.c_in = rnd(1, 6);
        g.k = rnd(1, 6);
        g.pad = rnd(0, 2);
        g.stride = rnd(1, 3);
        g.h_in = rnd(g.k > 2 * g.pad ? g.k - 2 * g.pad : 1, 13);
        g.w_in = rnd(g.k > 2 * g.pad ? g.k - 2 * g.pad : 1, 13);
        g.c_out = rnd(1, 6);
        check_conv(&g);
    }
}

static void check_dense(int in, int out)
{
    int8_t *x = malloc((size_t)in), *w = malloc((size_t)in * out), *y = malloc((size_t)out);
    int32_t *b = malloc(4 * (size_t)out), *kb = malloc(4 * (size_t)out),
            *acc = malloc(4 * ((size_t)out + 4));
    int32_t *mult = malloc(4 * (size_t)out), *shift = malloc(4 * (size_t)out);
    int64_t *ra = malloc(8 * (size_t)out);
    assert_true(x && w && y && b && kb && acc && mult && shift && ra);
    fill_s8(x, (size_t)in, -128, 127);
    fill_s8(w, (size_t)in * out, -127, 127);
    for (int o = 0; o < out; o++)
        b[o] = rnd(-50000, 50000);
    fill_requant(mult, shift, out, in);
    int32_t zp = rnd(-128, 127);
    tq_s8_requant rq = {mult, shift, rnd(-128, 127), -128, 127};
    rq.act_min = rq.out_zp;
    tq_s8_fold_bias(kb, b, w, zp, out, in);
    ref_dense_acc(ra, x, w, b, zp, in, out);
    for (int i = 0; i < 4; i++)
        acc[out + i] = 0x5a5a5a5a;
    tq_dense_acc_s8(acc, x, w, kb, in, out);
    tq_dense_forward_s8(y, x, w, kb, &rq, in, out);
    for (int o = 0; o < out; o++) {
        if (acc[o] != ra[o])
            fail_msg("dense %d->%d: acc[%d] = %d, reference %lld", in, out, o, acc[o],
                     (long long)ra[o]);
        assert_int_equal(y[o], ref_out(ra[o], &rq, o));
    }
    for (int i = 0; i < 4; i++)
        assert_int_equal(acc[out + i], 0x5a5a5a5a);
    /* int16 output: mults 2^7 larger (shifts + 7), outputs spread over 0..32767 */
    for (int o = 0; o < out; o++)
        shift[o] += 7;
    tq_s8_requant r16 = {mult, shift, rnd(-3000, 3000), 0, 32767};
    r16.act_min = rnd(0, 1) ? r16.out_zp : -32768;
    int16_t *y16 = malloc(2 * ((size_t)out + 4));
    assert_non_null(y16);
    for (int i = 0; i < 4; i++)
        y16[out + i] = 0x5a5a;
    tq_dense_forward16_s8(y16, x, w, kb, &r16, in, out);
    for (int o = 0; o < out; o++)
        if (y16[o] != ref_out16(ra[o], &r16, o))
            fail_msg("dense16 %d->%d: y[%d] = %d, reference %d", in, out, o, y16[o],
                     ref_out16(ra[o], &r16, o));
    for (int i = 0; i < 4; i++)
        assert_int_equal(y16[out + i], 0x5a5a);
    free(y16);
    free(x), free(w), free(y), free(b), free(kb), free(acc), free(mult), free(shift), free(ra);
}

/* tq_dense_forward16x16_s8 (int16 input) against the 64-bit reference: x in 0..xmax or, with
 * xmax < 0, in -32768..32767 (rows short enough for the int32 bound); extreme: every row at
 * the bound of s8.h, |bias| + sum |w x| = INT32_MAX, all products of one sign */
static void check_dense16x16(int in, int out, int xmax, int extreme)
{
    int16_t *x = malloc(2 * (size_t)in), *y = malloc(2 * ((size_t)out + 4));
    int8_t *w = malloc((size_t)in * out);
    int32_t *b = malloc(4 * (size_t)out), *mult = malloc(4 * (size_t)out),
            *shift = malloc(4 * (size_t)out);
    int64_t *ra = malloc(8 * (size_t)out);
    assert_true(x && y && w && b && mult && shift && ra);
    assert_true(((uintptr_t)x & 3u) == 0);
    for (int i = 0; i < in; i++)
        x[i] = (int16_t)(extreme ? xmax : xmax < 0 ? rnd(-32768, 32767) : rnd(0, xmax));
    fill_s8(w, (size_t)in * out, -127, 127);
    for (int o = 0; o < out; o++) {
        b[o] = rnd(-500000, 500000);
        if (extreme) {
            int64_t sum = 0;
            for (int i = 0; i < in; i++) {
                w[(size_t)o * in + i] = (int8_t)(o % 2 ? 127 : -127);
                sum += (int64_t)127 * x[i];
            }
            b[o] = (int32_t)(o % 2 ? INT32_MAX - sum : -(INT32_MAX - sum));
        }
    }
    /* outputs spread over int16: the int8 scaling of fill_requant, + 7 bits for the int16
     * output, - log2 of the input's magnitude over int8's */
    fill_requant(mult, shift, out, in);
    int xbits = 0;
    while ((128 << xbits) < (xmax < 0 ? 32768 : xmax + 1))
        xbits++;
    for (int o = 0; o < out; o++)
        shift[o] += 7 - xbits, shift[o] = shift[o] < TQ_S8_SHIFT_MIN ? TQ_S8_SHIFT_MIN : shift[o];
    tq_s8_requant r16 = {mult, shift, rnd(-3000, 3000), 0, 32767};
    r16.act_min = rnd(0, 1) ? r16.out_zp : -32768;
    for (int i = 0; i < 4; i++)
        y[out + i] = 0x5a5a;
    tq_dense_forward16x16_s8(y, x, w, b, &r16, in, out);
    ref_dense_acc_x16(ra, x, w, b, in, out);
    int spread = 0;
    for (int o = 0; o < out; o++) {
        assert_true(ra[o] >= INT32_MIN && ra[o] <= INT32_MAX); /* the test keeps the bound */
        if (y[o] != ref_out16(ra[o], &r16, o))
            fail_msg("dense16x16 %d->%d: y[%d] = %d, reference %d", in, out, o, y[o],
                     ref_out16(ra[o], &r16, o));
        spread += y[o] != r16.act_min && y[o] != r16.act_max;
    }
    if (!extreme && out >= 8)
        assert_true(spread > 0); /* the data exercises the requantization */
    for (int i = 0; i < 4; i++)
        assert_int_equal(y[out + i], 0x5a5a);
    free(x), free(y), free(w), free(b), free(mult), free(shift), free(ra);
}

/* tq_dense_acc16_s8 against the 64-bit reference, with extreme values included */
static void check_acc16(int in, int out, int extreme)
{
    int16_t *x = malloc(2 * (size_t)in), *w = malloc(2 * (size_t)in * out);
    int32_t *b = malloc(4 * (size_t)out), *y = malloc(4 * ((size_t)out + 4)),
            *yr = malloc(4 * (size_t)out);
    assert_true(x && w && b && y && yr);
    for (int i = 0; i < in; i++)
        x[i] = (int16_t)(extreme ? 32767 : rnd(-32768, 32767));
    for (int i = 0; i < in * out; i++)
        w[i] = (int16_t)(extreme ? (i % 2 ? 32767 : -32767) * (i / in % 2 ? 1 : -1)
                                 : rnd(-32767, 32767));
    for (int o = 0; o < out; o++)
        b[o] = extreme ? (o % 2 ? INT32_MAX : INT32_MIN) : rnd(-2000000000, 2000000000);
    if (extreme) /* every product of a row the same sign: the largest sums */
        for (int i = 0; i < in * out; i++)
            w[i] = (int16_t)(i / in % 2 ? 32767 : -32767);
    for (int i = 0; i < 4; i++)
        y[out + i] = 0x5a5a5a5a;
    tq_dense_acc16_s8(y, x, w, b, in, out);
    ref_acc16(yr, x, w, b, in, out);
    for (int o = 0; o < out; o++)
        if (y[o] != yr[o])
            fail_msg("acc16 %d->%d: y[%d] = %d, reference %d", in, out, o, y[o], yr[o]);
    for (int i = 0; i < 4; i++)
        assert_int_equal(y[out + i], 0x5a5a5a5a);
    free(x), free(w), free(b), free(y), free(yr);
}

static void test_dense_shapes(void **state)
{
    (void)state;
    check_dense(2592, 256);
    check_dense(256, 5);
    for (int it = 0; it < 100; it++)
        check_dense(rnd(1, 40), rnd(1, 11));
    check_dense16x16(2592, 256, TQ_NET_S8_H2_MAX, 0); /* the network's fc1 */
    check_dense16x16(2592, 8, TQ_NET_S8_H2_MAX, 1);   /* at the int32 bound */
    check_dense16x16(2592, 5, TQ_NET_S8_H2_MAX, 0);
    for (int it = 0; it < 60; it++)
        check_dense16x16(rnd(1, 40), rnd(1, 11), rnd(0, 1) ? -1 : TQ_NET_S8_H2_MAX, 0);
    check_acc16(256, 5, 0);
    check_acc16(256, 6, 1);
    for (int it = 0; it < 50; it++)
        check_acc16(rnd(1, 256), rnd(1, 7), 0);
    int32_t y[2];
    const int16_t x[2] = {1, -1}, w[4] = {128, 0, 0, 128};
    const int32_t b[2] = {0, 0};
    tq_dense_acc16_s8(y, x, w, b, 2, 2); /* 128 / 256 = 0.5 -> 1, -0.5 -> 0 (half up) */
    assert_int_equal(y[0], 1);
    assert_int_equal(y[1], 0);
}

/* a random int8 network whose activations stay spread (not all saturated or all zero) */
static void random_net(tq_net_s8 *m)
{
    memset(m, 0, sizeof *m);
    fill_s8(m->conv1_w, sizeof m->conv1_w, -127, 127);
    fill_s8(m->conv2_w, sizeof m->conv2_w, -127, 127);
    fill_s8(m->fc1_w, sizeof m->fc1_w, -127, 127);
    for (int i = 0; i < 5 * 256; i++)
        m->fc2_w[i] = (int16_t)rnd(-32767, 32767);
    for (int i = 0; i < 16; i++)
        m->conv1_b[i] = rnd(-30000, 30000);
    for (int i = 0; i < 32; i++)
        m->conv2_b[i] = rnd(-30000, 30000);
    for (int i = 0; i < 256; i++)
        m->fc1_b[i] = rnd(-30000, 30000);
    for (int i = 0; i < 5; i++)
        m->fc2_b[i] = rnd(-30000, 30000);
    fill_requant(m->conv1_m, m->conv1_s, 16, 256);
    fill_requant(m->conv2_m, m->conv2_s, 32, 256);
    for (int i = 0; i < 32; i++) /* h2 is int16 0..4095: 2^4 times the int8 scale */
        m->conv2_s[i] += 4;
    fill_requant(m->fc1_m, m->fc1_s, 256, 2592);
    for (int i = 0; i < 256; i++) /* h3 is int16 0..32767 (+7 bits) from h2 (4 bits more) */
        m->fc1_s[i] += 3;
    m->in_zp = -128;
    m->h1_zp = rnd(-128, -100);
    m->h2_zp = 0;
    m->h3_zp = 0;
    tq_net_s8_fold(m);
}

static void test_net(void **state)
{
    (void)state;
    static tq_net_s8 m;
    random_net(&m);
    assert_int_equal(tq_net_s8_check(&m, NULL, NULL), TQ_OK);
    size_t nws = tq_net_infer_ws_size_s8();
    int8_t *ws = malloc(nws + GUARD), *x = malloc(TQ_NET_IN_SIZE + 4),
           *x0 = malloc(TQ_NET_IN_SIZE);
    assert_true(ws && x && x0);
    fill_s8(x0, TQ_NET_IN_SIZE, -128, 127);
    memcpy(x, x0, TQ_NET_IN_SIZE);
    memset(ws, 0x5a, nws + GUARD);
    int32_t q[5];
    assert_int_equal(tq_net_infer_s8(q, ws, &m, x), TQ_OK);
    for (int i = 0; i < GUARD; i++)
        assert_int_equal((uint8_t)ws[nws + (size_t)i], 0x5a);
    assert_int_not_equal((uint8_t)ws[nws - 1], 0x5a); /* the conv scratch ends it */
    /* the input holds h2 (2592 int16) and nothing more was written there */
    assert_memory_equal(x + 2 * TQ_NET_H2_SIZE, x0 + 2 * TQ_NET_H2_SIZE,
                        TQ_NET_IN_SIZE - 2 * TQ_NET_H2_SIZE);
    /* the same network from the reference kernels */
    const tq_conv_shape c1 = {4, 84, 84, 16, 8, 4, 0}, c2 = {16, 20, 20, 32, 4, 2, 0};
    static int8_t h1[6400];
    static int16_t h2[2592], h3[256];
    tq_s8_requant r1 = {m.conv1_m, m.conv1_s, m.h1_zp, m.h1_zp, 127};
    tq_s8_requant r2 = {m.conv2_m, m.conv2_s, 0, 0, TQ_NET_S8_H2_MAX};
    tq_s8_requant r3 = {m.fc1_m, m.fc1_s, 0, 0, 32767};
    ref_conv(h1, NULL, x0, m.conv1_w, m.conv1_b, m.in_zp, &r1, &c1);
    ref_conv(NULL, h2, h1, m.conv2_w, m.conv2_b, m.h1_zp, &r2, &c2);
    assert_memory_equal(x, h2, sizeof h2);
    int64_t a3[256];
    int32_t qr[5];
    ref_dense_acc_x16(a3, h2, m.fc1_w, m.fc1_b, 2592, 256);
    int spread[3] = {0, 0, 0};
    for (int i = 0; i < 256; i++) {
        h3[i] = ref_out16(a3[i], &r3, i);
        spread[2] += h3[i] != 0 && h3[i] != 32767;
    }
    for (int i = 0; i < 6400; i++)
        spread[0] += h1[i] != m.h1_zp && h1[i] != 127;
    for (int i = 0; i < 2592; i++)
        spread[1] += h2[i] != 0 && h2[i] != TQ_NET_S8_H2_MAX;
    /* the test data exercises the requantization (not everything clamped) */
    assert_true(spread[0] > 640 && spread[1] > 259 && spread[2] > 25);
    ref_acc16(qr, h3, m.fc2_w, m.fc2_b, 256, 5);
    for (int a = 0; a < 5; a++)
        assert_int_equal(q[a], qr[a]);
    int best = 0;
    for (int a = 1; a < 5; a++)
        best = qr[a] > qr[best] ? a : best;
    assert_int_equal(tq_net_greedy_s8(q), best);
    int32_t tie[5] = {3, 7, 7, 1, 7};
    assert_int_equal(tq_net_greedy_s8(tie), 1);
    assert_int_equal(tq_net_infer_s8(NULL, ws, &m, x), TQ_ERR_ARG);
    assert_int_equal(tq_net_infer_s8(q, ws, &m, x + 2), TQ_ERR_ARG); /* h2 needs alignment */
    assert_int_equal(tq_net_infer_s8(q, ws + 1, &m, x), TQ_ERR_ARG);
    static tq_net_s8 old;
    old = m;
    old.h2_zp = -128; /* a header exported before the int16-h2 format */
    assert_int_equal(tq_net_infer_s8(q, ws, &old, x), TQ_ERR_RANGE);
    free(ws), free(x), free(x0);
}

static void test_net_check(void **state)
{
    (void)state;
    static tq_net_s8 m, bad;
    random_net(&m);
    const char *what;
    size_t idx;
    assert_int_equal(tq_net_s8_check(&m, &what, &idx), TQ_OK);
    bad = m;
    bad.fc1_w[1000] = -128;
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_string_equal(what, "fc1.weight value -128");
    assert_int_equal(idx, 1000);
    bad = m;
    bad.conv2_s[3] = 9;
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "conv2 shift"));
    assert_int_equal(idx, 3);
    bad = m;
    bad.conv1_m[0] = 12345;
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "conv1 multiplier"));
    bad = m;
    bad.fc2_b[4] += 1; /* biases changed without refolding */
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "fc2 folded bias"));
    bad = m;
    bad.fc2_w[77] = -32768;
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_string_equal(what, "fc2.weight value -32768");
    assert_int_equal(idx, 77);
    bad = m;
    bad.h3_zp = -128; /* an int8 h3 */
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "h3 zero point"));
    bad = m;
    bad.h2_zp = -128; /* an int8 h2, as files before the int16-h2 format */
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "h2 zero point"));
    /* fc1's int32 bound: row 9 all 127 with the largest bias that keeps it, then one more */
    bad = m;
    memset(bad.fc1_w + 9 * 2592, 127, 2592);
    bad.fc1_b[9] = INT32_MAX - 2592 * 4095 * 127;
    tq_net_s8_fold(&bad);
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_OK);
    bad.fc1_b[9] += 1;
    tq_net_s8_fold(&bad);
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "fc1 bias too large"));
    assert_int_equal(idx, 9);
    bad.fc1_b[9] = -(INT32_MAX - 2592 * 4095 * 127) - 1;
    tq_net_s8_fold(&bad);
    assert_int_equal(tq_net_s8_check(&bad, &what, &idx), TQ_ERR_RANGE);
}

int main(void)
{
    tq_rng_seed(&rng, 20261215, 8);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_requant),
        cmocka_unit_test(test_conv_shapes),
        cmocka_unit_test(test_dense_shapes),
        cmocka_unit_test(test_net),
        cmocka_unit_test(test_net_check),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
