/* tinyq firmware — the int8 kernels' DSP paths (SXTB16/SMLAD, int16 patches) against their
 * portable C build on the target: conv and dense on random shapes (padding, strides, K not a
 * multiple of 4, odd patch and channel counts, unaligned rows) and data, bit for bit, and the
 * DSP scratch-size query against what the kernel writes. The
 * portable objects are the same sources built with TQ_S8_NO_DSP and the ref_ prefix. Prints
 * one line and exits 0 when every output matches, 1 at the first difference. */
#include <stdint.h>
#include <string.h>

#include "semihost.h"
#include "tinyq/s8.h"

size_t ref_conv_scratch_size_s8(const tq_conv_shape *g);
void ref_conv_forward_s8(int8_t *y, int8_t *scratch, const int8_t *x, const int8_t *w,
                         const int32_t *kbias, int32_t in_zp, const tq_s8_requant *rq,
                         const tq_conv_shape *g);
void ref_dense_forward_s8(int8_t *y, const int8_t *x, const int8_t *w, const int32_t *kbias,
                          const tq_s8_requant *rq, int in, int out);
void ref_dense_acc_s8(int32_t *y, const int8_t *x, const int8_t *w, const int32_t *kbias,
                      int in, int out);
void ref_conv_forward16_s8(int16_t *y, int8_t *scratch, const int8_t *x, const int8_t *w,
                           const int32_t *kbias, int32_t in_zp, const tq_s8_requant *rq,
                           const tq_conv_shape *g);
void ref_dense_forward16x16_s8(int16_t *y, const int16_t *x, const int8_t *w,
                               const int32_t *kbias, const tq_s8_requant *rq, int in, int out);
void tq_mcu_assert_fail(const char *file, int line);

void tq_mcu_assert_fail(const char *file, int line)
{
    (void)file;
    char b[48] = "kernel-check: assertion failed, line ", *p = b + 37;
    p = tq_sh_fmt_i32(p, line);
    *p++ = '\n';
    *p = '\0';
    tq_sh_puts(b);
    tq_sh_exit(2);
}

static uint32_t rs = 12345u;
static int32_t rnd(int32_t lo, int32_t hi)
{
    rs = rs * 1664525u + 1013904223u;
    return lo + (int32_t)((rs >> 8) % (uint32_t)(hi - lo + 1));
}

static int8_t x[2 * 16 * 20 * 20 + 8], w[32 * 256 + 8], y[32 * 100], yr[32 * 100];
static int8_t scr[4 * 16 * 4 * 4 * 16] __attribute__((aligned(4)));
static int8_t scr_r[4 * 16 * 4 * 4 * 16] __attribute__((aligned(4)));
static int32_t kb[64], mult[64], shift[64], acc[64], acc_r[64];
static int8_t wbig[2592 * 9 + 8]; /* fc1's input length (its written-out loop), 9 rows */
static int16_t y16[32 * 100], y16r[32 * 100];
static int16_t x16[2592] __attribute__((aligned(4))); /* fc1's int16 input (h2) */

static int fail(const char *what, int c)
{
    char b[64], *p = b;
    for (const char *s = "kernel-check: DSP differs from portable in "; *s; s++)
        *p++ = *s;
    while (*what)
        *p++ = *what++;
    *p++ = ' ';
    p = tq_sh_fmt_i32(p, c);
    *p++ = '\n';
    *p = '\0';
    tq_sh_puts(b);
    return 1;
}

int main(void);
int main(void)
{
    int cases = 0;
    for (int it = 0; it < 300; it++) {
        tq_conv_shape g;
        g.c_in = rnd(1, 16);
        g.k = rnd(1, 8);
        g.pad = rnd(0, 2);
        g.stride = rnd(1, 4);
        int lo = g.k > 2 * g.pad ? g.k - 2 * g.pad : 1;
        g.h_in = rnd(lo, 20);
        g.w_in = rnd(lo, 20);
        g.c_out = rnd(1, 32);
        if (it == 0)
            g = (tq_conv_shape){4, 20, 20, 16, 8, 4, 0}; /* conv1's geometry, smaller image */
        if (it == 1)
            g = (tq_conv_shape){16, 20, 20, 32, 4, 2, 0}; /* conv2 */
        int ho = (g.h_in + 2 * g.pad - g.k) / g.stride + 1;
        int wo = (g.w_in + 2 * g.pad - g.k) / g.stride + 1;
        int kk = g.c_in * g.k * g.k;
        if ((size_t)g.c_in * g.h_in * g.w_in + 1 > sizeof x || (size_t)g.c_out * kk + 1 > sizeof w ||
            ho * wo * g.c_out > (int)sizeof y || tq_conv_scratch_size_s8(&g) > sizeof scr)
            continue;
        int xo = it % 2, wofs = (it / 2) % 2; /* odd addresses: unaligned rows */
        for (int i = 0; i < g.c_in * g.h_in * g.w_in; i++)
            x[xo + i] = (int8_t)rnd(-128, 127);
        for (int i = 0; i < g.c_out * kk; i++)
            w[wofs + i] = (int8_t)rnd(-127, 127);
        for (int c = 0; c < g.c_out; c++) {
            kb[c] = rnd(-100000, 100000);
            mult[c] = rnd(1 << 30, 0x7fffffff);
            shift[c] = -rnd(6, 12);
        }
        tq_s8_requant rq = {mult, shift, rnd(-128, 0), -128, 127};
        rq.act_min = rnd(0, 1) ? rq.out_zp : -128;
        int32_t zp = rnd(-128, 127);
        size_t ns = tq_conv_scratch_size_s8(&g); /* the DSP query: guard bytes after it */
        memset(scr, 0x5a, sizeof scr);
        tq_conv_forward_s8(y, scr, x + xo, w + wofs, kb, zp, &rq, &g);
        for (size_t i = ns; i < ns + 64 && i < sizeof scr; i++)
            if ((uint8_t)scr[i] != 0x5a)
                return fail("conv scratch beyond its size query, case", it);
        ref_conv_forward_s8(yr, scr_r, x + xo, w + wofs, kb, zp, &rq, &g);
        if (memcmp(y, yr, (size_t)(ho * wo * g.c_out)) != 0)
            return fail("conv, case", it);
        /* int16 output (conv2 -> h2): 16 times the int8 range, ReLU at 0, 12 bits */
        for (int c = 0; c < g.c_out; c++)
            shift[c] += 4;
        tq_s8_requant r16 = {mult, shift, 0, 0, 4095};
        tq_conv_forward16_s8(y16, scr, x + xo, w + wofs, kb, zp, &r16, &g);
        ref_conv_forward16_s8(y16r, scr_r, x + xo, w + wofs, kb, zp, &r16, &g);
        if (memcmp(y16, y16r, 2 * (size_t)(ho * wo * g.c_out)) != 0)
            return fail("conv16, case", it);
        for (int c = 0; c < g.c_out; c++)
            shift[c] -= 4;
        /* dense on the same data: in = kk, out = c_out */
        tq_dense_acc_s8(acc, x + xo, w + wofs, kb, kk, g.c_out);
        ref_dense_acc_s8(acc_r, x + xo, w + wofs, kb, kk, g.c_out);
        if (memcmp(acc, acc_r, sizeof(int32_t) * (size_t)g.c_out) != 0)
            return fail("dense acc, case", it);
        tq_dense_forward_s8(y, x + xo, w + wofs, kb, &rq, kk, g.c_out);
        ref_dense_forward_s8(yr, x + xo, w + wofs, kb, &rq, kk, g.c_out);
        if (memcmp(y, yr, (size_t)g.c_out) != 0)
            return fail("dense, case", it);
        /* int16 input, as large as the int32 bound of s8.h allows for kk taps (|kb| <=
         * 100000): the full int16 range up to 515 taps */
        int32_t xm = (0x7fffffff - 100000) / (kk * 127);
        xm = xm > 32767 ? 32767 : xm;
        for (int i = 0; i < kk; i++)
            x16[i] = (int16_t)rnd(-xm, xm);
        tq_s8_requant rd16 = {mult, shift, rnd(-3000, 3000), -32768, 32767};
        tq_dense_forward16x16_s8(y16, x16, w + wofs, kb, &rd16, kk, g.c_out);
        ref_dense_forward16x16_s8(y16r, x16, w + wofs, kb, &rd16, kk, g.c_out);
        if (memcmp(y16, y16r, 2 * (size_t)g.c_out) != 0)
            return fail("dense16x16, case", it);
        cases++;
    }
    /* fc1's length: 2 blocks of 4 rows + 1, aligned and not */
    for (int it = 0; it < 4; it++) {
        int xo = it % 2, wofs = it / 2;
        for (int i = 0; i < 2592; i++)
            x[xo + i] = (int8_t)rnd(-128, 127);
        for (int i = 0; i < 2592 * 9; i++)
            wbig[wofs + i] = (int8_t)rnd(-127, 127);
        for (int c = 0; c < 9; c++)
            kb[c] = rnd(-100000, 100000);
        tq_dense_acc_s8(acc, x + xo, wbig + wofs, kb, 2592, 9);
        ref_dense_acc_s8(acc_r, x + xo, wbig + wofs, kb, 2592, 9);
        if (memcmp(acc, acc_r, sizeof(int32_t) * 9) != 0)
            return fail("dense 2592 acc, case", it);
        /* fc1 on int16 h2 (its written-out loop): inputs 0..4095, ReLU to int16 */
        for (int i = 0; i < 2592; i++)
            x16[i] = (int16_t)rnd(0, 4095);
        for (int c = 0; c < 9; c++) {
            mult[c] = rnd(1 << 30, 0x7fffffff);
            shift[c] = -rnd(6, 12);
        }
        tq_s8_requant r16 = {mult, shift, 0, 0, 32767};
        tq_dense_forward16x16_s8(y16, x16, wbig + wofs, kb, &r16, 2592, 9);
        ref_dense_forward16x16_s8(y16r, x16, wbig + wofs, kb, &r16, 2592, 9);
        if (memcmp(y16, y16r, 2 * 9) != 0)
            return fail("dense16x16 2592, case", it);
        cases++;
    }
    char b[96] = "kernel-check: ", *p = b + 14;
    p = tq_sh_fmt_i32(p, cases);
    for (const char *s = " conv + dense cases, DSP == portable bit for bit\n"; *s; s++)
        *p++ = *s;
    *p = '\0';
    tq_sh_puts(b);
    return cases >= 200 ? 0 : 1;
}
