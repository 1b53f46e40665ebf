/* tinyq — the fx GEMM for AVX2 (x86-64 only; exec.h's fast kernels, fx_fast.h). It computes
 * the exact int64 sums of tq_gemm_ref_fx, so its results are the reference's bit for bit.
 *
 * Arithmetic. _mm256_madd_epi16 multiplies 16 int16 pairs and adds adjacent products into 8
 * int32 lanes: x = a0 b0 + a1 b1, exact because |x| <= 2 * 32767^2 < 2^31 (fx16 operands
 * never hold -32768, nn_fx.h). Each lane sums its x_t, t = 1..L, in two int32 accumulators:
 *   H = sum (x_t >> 16)     arithmetic shift: h_t = floor(x_t / 2^16), |h_t| <= 2^15
 *   W = sum x_t mod 2^32    wrapping vector adds (no C arithmetic, no UB)
 * With l_t = x_t - 2^16 h_t in [0, 2^16) the exact sum is S = 2^16 H + sum l_t. For
 * L <= MAX_PAIRS = 2^15: |H| <= 2^30 (H never wraps), 0 <= sum l_t < 2^31 < 2^32, and
 * sum l_t = W - 2^16 H (mod 2^32), so S = 2^16 H + (uint32)(W - (H << 16)) exactly. Every
 * kernel turns its accumulators into int64 that way after at most MAX_PAIRS madd results per
 * lane and adds them into C in int64, exact (nn_fx.h: fewer than 2^32 products per element).
 * Integer addition is associative and nothing saturates or wraps on the way, so the order of
 * the sums (pairs, lanes, blocks) cannot change a bit.
 *
 * Structure: with B transposed (dense forward, convolution dW) every element is the dot
 * product of two contiguous rows: 1 x 4 blocks of dots, 16 depths per madd. Otherwise op(A)
 * is packed in blocks of MC rows x KC depths into depth pairs (one int32 per pair, so a pair
 * is one broadcast), B in panels of KC depths x 8 columns with the pairs interleaved (one
 * 256-bit load per pair of depths), and a 4 x 8 tile keeps its 8 accumulators in registers
 * over the block. Scratch lives on the stack (36 KiB); no heap, no state. */
#include "fx_fast.h"

#ifdef TQ_HAVE_X86_KERNELS
#include <immintrin.h>
#include <string.h>

#define TGT __attribute__((target("avx2")))
#define MR 4             /* rows of a tile */
#define NR 8             /* columns of a tile: 8 int32 lanes */
#define KC 256           /* depths of a packed block (even) */
#define MC 64            /* rows of A packed per block */
#define MAX_PAIRS 32768  /* madd results per lane between two flushes (see above) */
#define DOT_BLOCK (16 * MAX_PAIRS)

static int imin(int a, int b) { return a < b ? a : b; }

/* one madd result x into (H, W) */
#define ACC(h, w, x)                                                                              \
    do {                                                                                          \
        const __m256i x_ = (x);                                                                   \
        h = _mm256_add_epi32(h, _mm256_srai_epi32(x_, 16));                                       \
        w = _mm256_add_epi32(w, x_);                                                              \
    } while (0)

/* the 8 lanes' exact sums 2^16 H + (uint32)(W - (H << 16)) as two vectors of 4 int64 */
static TGT inline void lanes64(__m256i *s0, __m256i *s1, __m256i h, __m256i w)
{
    const __m256i lo = _mm256_sub_epi32(w, _mm256_slli_epi32(h, 16));
    const __m128i h0 = _mm256_castsi256_si128(h), h1 = _mm256_extracti128_si256(h, 1);
    const __m128i l0 = _mm256_castsi256_si128(lo), l1 = _mm256_extracti128_si256(lo, 1);
    /* shifting the two's-complement int64 left is the exact product by 2^16 (|H| 2^16 < 2^47) */
    *s0 = _mm256_add_epi64(_mm256_slli_epi64(_mm256_cvtepi32_epi64(h0), 16),
                           _mm256_cvtepu32_epi64(l0));
    *s1 = _mm256_add_epi64(_mm256_slli_epi64(_mm256_cvtepi32_epi64(h1), 16),
                           _mm256_cvtepu32_epi64(l1));
}

/* c[0..nr-1] += the lanes' sums (add), or = them (C's first block without ACCUMULATE: C is
 * neither cleared nor read first, which saves two passes over an int64 C) */
static TGT inline void flush_row(int64_t *c, __m256i h, __m256i w, int nr, int add)
{
    __m256i s0, s1;
    lanes64(&s0, &s1, h, w);
    if (nr == NR) {
        if (add) {
            s0 = _mm256_add_epi64(_mm256_loadu_si256((const __m256i *)(void *)c), s0);
            s1 = _mm256_add_epi64(_mm256_loadu_si256((const __m256i *)(void *)(c + 4)), s1);
        }
        _mm256_storeu_si256((__m256i *)(void *)c, s0);
        _mm256_storeu_si256((__m256i *)(void *)(c + 4), s1);
        return;
    }
    int64_t t[8];
    _mm256_storeu_si256((__m256i *)(void *)t, s0);
    _mm256_storeu_si256((__m256i *)(void *)(t + 4), s1);
    for (int j = 0; j < nr; j++)
        c[j] = add ? c[j] + t[j] : t[j];
}

/* the sum of all 8 lanes */
static TGT inline int64_t reduce(__m256i h, __m256i w)
{
    __m256i s0, s1;
    lanes64(&s0, &s1, h, w);
    const __m256i s = _mm256_add_epi64(s0, s1);
    int64_t t[4];
    _mm256_storeu_si256((__m256i *)(void *)t, s);
    return t[0] + t[1] + t[2] + t[3];
}

/* ---- B transposed: dot products ------------------------------------------------------------ */

/* s[j] += dot(x, y_j) over k <= DOT_BLOCK depths (ceil(k / 16) <= MAX_PAIRS madds a lane) */
static TGT void dot4(int64_t *s, const int16_t *x, const int16_t *y0, const int16_t *y1,
                     const int16_t *y2, const int16_t *y3, int k)
{
    __m256i h0 = _mm256_setzero_si256(), w0 = h0, h1 = h0, w1 = h0, h2 = h0, w2 = h0;
    __m256i h3 = h0, w3 = h0;
    int p = 0;
    for (; p + 16 <= k; p += 16) {
        const __m256i av = _mm256_loadu_si256((const __m256i *)(const void *)(x + p));
        ACC(h0, w0, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(const void *)(y0 + p))));
        ACC(h1, w1, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(const void *)(y1 + p))));
        ACC(h2, w2, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(const void *)(y2 + p))));
        ACC(h3, w3, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(const void *)(y3 + p))));
        __asm__("" : "+x"(h0), "+x"(w0), "+x"(h1), "+x"(w1), "+x"(h2), "+x"(w2), "+x"(h3),
                "+x"(w3)); /* as in tile() */
    }
    if (p < k) { /* the last k - p < 16 depths, zero-padded copies */
        int16_t t[5][16];
        memset(t, 0, sizeof t);
        const size_t bytes = sizeof(int16_t) * (size_t)(k - p);
        memcpy(t[0], x + p, bytes), memcpy(t[1], y0 + p, bytes), memcpy(t[2], y1 + p, bytes);
        memcpy(t[3], y2 + p, bytes), memcpy(t[4], y3 + p, bytes);
        const __m256i av = _mm256_loadu_si256((const __m256i *)(void *)t[0]);
        ACC(h0, w0, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(void *)t[1])));
        ACC(h1, w1, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(void *)t[2])));
        ACC(h2, w2, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(void *)t[3])));
        ACC(h3, w3, _mm256_madd_epi16(av, _mm256_loadu_si256((const __m256i *)(void *)t[4])));
    }
    s[0] += reduce(h0, w0), s[1] += reduce(h1, w1), s[2] += reduce(h2, w2);
    s[3] += reduce(h3, w3);
}

/* C (m, n) += A (m, lda) B^T, B stored (n, ldb): groups of 4 rows of B (they stay in L1)
 * against every row of A */
static TGT void gemm_dots(int64_t *c, int ldc, const int16_t *a, int lda, const int16_t *b,
                          int ldb, int m, int n, int k, int add)
{
    for (int j0 = 0; j0 < n; j0 += 4) {
        const int nj = imin(4, n - j0);
        const int16_t *y0 = b + (size_t)j0 * ldb; /* missing rows repeat row j0, unused */
        const int16_t *y1 = nj > 1 ? y0 + ldb : y0, *y2 = nj > 2 ? y0 + 2 * (size_t)ldb : y0;
        const int16_t *y3 = nj > 3 ? y0 + 3 * (size_t)ldb : y0;
        for (int i = 0; i < m; i++) {
            const int16_t *x = a + (size_t)i * lda;
            int64_t s[4] = {0, 0, 0, 0};
            for (int p0 = 0; p0 < k; p0 += DOT_BLOCK)
                dot4(s, x + p0, y0 + p0, y1 + p0, y2 + p0, y3 + p0, imin(DOT_BLOCK, k - p0));
            int64_t *ci = c + (size_t)i * ldc + j0;
            for (int j = 0; j < nj; j++)
                ci[j] = add ? ci[j] + s[j] : s[j];
        }
    }
}

/* ---- B plain: packed tiles ---------------------------------------------------------------------- */

static int32_t pair(int16_t lo, int16_t hi)
{
    /* the int32 whose low int16 is lo and high int16 is hi, as madd reads a pair */
    return (int32_t)(((uint32_t)(uint16_t)hi << 16) | (uint16_t)lo);
}

/* rows i0..i0+mc-1, depths p0..p0+kc-1 of op(A) (A (m, lda), or (k, lda) when ta) into
 * panels of MR rows: ap[panel][q][r] = (A[i][p0+2q], A[i][p0+2q+1]); missing rows and the
 * depth past an odd kc are 0 */
static void pack_a(int32_t *ap, const int16_t *a, int lda, int ta, int i0, int mc, int p0,
                   int kc)
{
    const int kp = (kc + 1) / 2;
    for (int ir = 0; ir < mc; ir += MR) {
        int32_t *dst = ap + (size_t)ir * kp;
        const int rows = imin(MR, mc - ir);
        memset(dst, 0, sizeof(int32_t) * (size_t)kp * MR);
        for (int r = 0; r < rows; r++) {
            const int i = i0 + ir + r;
            const size_t step = ta ? (size_t)lda : 1;
            const int16_t *src = ta ? a + (size_t)p0 * lda + i : a + (size_t)i * lda + p0;
            int q = 0;
            for (; 2 * q + 1 < kc; q++)
                dst[q * MR + r] = pair(src[2 * q * step], src[(2 * q + 1) * step]);
            if (2 * q < kc)
                dst[q * MR + r] = pair(src[2 * q * step], 0);
        }
    }
}

/* columns j0..j0+nr-1, depths p0..p0+kc-1 of B (k, ldb) into bp[q][j][2] = (B[p0+2q][j0+j],
 * B[p0+2q+1][j0+j]), zero past nr and past an odd kc */
static TGT void pack_b(int16_t *bp, const int16_t *b, int ldb, int j0, int nr, int p0, int kc)
{
    const int kp = (kc + 1) / 2;
    for (int q = 0; q < kp; q++) {
        const int has1 = 2 * q + 1 < kc;
        /* (r1 is formed only inside B) */
        const int16_t *r0 = b + (size_t)(p0 + 2 * q) * ldb + j0, *r1 = has1 ? r0 + ldb : r0;
        int16_t *d = bp + (size_t)q * NR * 2;
        if (nr == NR && has1) {
            const __m128i x0 = _mm_loadu_si128((const __m128i *)(const void *)r0);
            const __m128i x1 = _mm_loadu_si128((const __m128i *)(const void *)r1);
            _mm_storeu_si128((__m128i *)(void *)d, _mm_unpacklo_epi16(x0, x1));
            _mm_storeu_si128((__m128i *)(void *)(d + 8), _mm_unpackhi_epi16(x0, x1));
            continue;
        }
        for (int j = 0; j < NR; j++) {
            d[2 * j] = j < nr ? r0[j] : 0;
            d[2 * j + 1] = j < nr && has1 ? r1[j] : 0;
        }
    }
}

/* C tile (mr <= 4 rows, nr <= 8 columns) += A panel (kp pairs x 4) * B panel (kp pairs x 8),
 * kp <= KC / 2 <= MAX_PAIRS */
static TGT void tile(int64_t *c, int ldc, const int32_t *ap, const int16_t *bp, int kp, int mr,
                     int nr, int add)
{
    __m256i h0 = _mm256_setzero_si256(), w0 = h0, h1 = h0, w1 = h0, h2 = h0, w2 = h0;
    __m256i h3 = h0, w3 = h0;
    for (int q = 0; q < kp; q++) {
        const __m256i bv = _mm256_loadu_si256((const __m256i *)(const void *)(bp + (size_t)q * 16));
        const int32_t *aq = ap + (size_t)q * MR;
        ACC(h0, w0, _mm256_madd_epi16(_mm256_set1_epi32(aq[0]), bv));
        ACC(h1, w1, _mm256_madd_epi16(_mm256_set1_epi32(aq[1]), bv));
        ACC(h2, w2, _mm256_madd_epi16(_mm256_set1_epi32(aq[2]), bv));
        ACC(h3, w3, _mm256_madd_epi16(_mm256_set1_epi32(aq[3]), bv));
        /* no code: pins the sums to their registers, or GCC adds 8 register moves a step */
        __asm__("" : "+x"(h0), "+x"(w0), "+x"(h1), "+x"(w1), "+x"(h2), "+x"(w2), "+x"(h3),
                "+x"(w3));
    }
    flush_row(c, h0, w0, nr, add);
    if (mr > 1)
        flush_row(c + ldc, h1, w1, nr, add);
    if (mr > 2)
        flush_row(c + 2 * (size_t)ldc, h2, w2, nr, add);
    if (mr > 3)
        flush_row(c + 3 * (size_t)ldc, h3, w3, nr, add);
}

static TGT void gemm_tiles(int64_t *c, int ldc, const int16_t *a, int lda, int ta,
                           const int16_t *b, int ldb, int m, int n, int k, int accumulate)
{
    int32_t ap[MC * (KC / 2)];
    int16_t bp[(KC / 2) * NR * 2];
    for (int p0 = 0; p0 < k; p0 += KC) {
        const int kc = imin(KC, k - p0), kp = (kc + 1) / 2;
        for (int i0 = 0; i0 < m; i0 += MC) {
            const int mc = imin(MC, m - i0);
            pack_a(ap, a, lda, ta, i0, mc, p0, kc);
            for (int j0 = 0; j0 < n; j0 += NR) {
                const int nr = imin(NR, n - j0);
                pack_b(bp, b, ldb, j0, nr, p0, kc);
                for (int ir = 0; ir < mc; ir += MR)
                    tile(c + (size_t)(i0 + ir) * ldc + j0, ldc, ap + (size_t)ir * kp, bp, kp,
                         imin(MR, mc - ir), nr, accumulate || p0 > 0);
            }
        }
    }
}

/* ---- im2col for 8 x 8 kernels without padding (conv1) --------------------------------------------
 * Output row (c, ki, kj) at (oh, ow) is x[c][oh S + ki][ow S + kj]: for 8 consecutive ow the
 * 8 taps kj are 8 loads of 8 contiguous values, and an 8 x 8 transpose of int16 turns them
 * into 8 stores, one per kj. A plain copy: the same values as tq_im2col_fx. */
static TGT inline void transpose8_store(int16_t *dst, size_t row_step, const int16_t *src,
                                        size_t load_step)
{
    __m128i r[8], t[8], u[8];
    for (int i = 0; i < 8; i++)
        r[i] = _mm_loadu_si128((const __m128i *)(const void *)(src + i * load_step));
    for (int i = 0; i < 4; i++) {
        t[2 * i] = _mm_unpacklo_epi16(r[2 * i], r[2 * i + 1]);
        t[2 * i + 1] = _mm_unpackhi_epi16(r[2 * i], r[2 * i + 1]);
    }
    u[0] = _mm_unpacklo_epi32(t[0], t[2]), u[1] = _mm_unpackhi_epi32(t[0], t[2]);
    u[2] = _mm_unpacklo_epi32(t[1], t[3]), u[3] = _mm_unpackhi_epi32(t[1], t[3]);
    u[4] = _mm_unpacklo_epi32(t[4], t[6]), u[5] = _mm_unpackhi_epi32(t[4], t[6]);
    u[6] = _mm_unpacklo_epi32(t[5], t[7]), u[7] = _mm_unpackhi_epi32(t[5], t[7]);
    for (int i = 0; i < 4; i++) {
        _mm_storeu_si128((__m128i *)(void *)(dst + 2 * i * row_step),
                         _mm_unpacklo_epi64(u[i], u[i + 4]));
        _mm_storeu_si128((__m128i *)(void *)(dst + (2 * i + 1) * row_step),
                         _mm_unpackhi_epi64(u[i], u[i + 4]));
    }
}

/* the same for 4 x 4 kernels (conv2): 8 outputs' 4 taps (4 x 64-bit loads paired into 4
 * registers), an 8 x 4 transpose, 4 stores */
static TGT inline void transpose8x4_store(int16_t *dst, size_t row_step, const int16_t *src,
                                          size_t load_step)
{
    __m128i r[4];
    for (int i = 0; i < 4; i++) {
        const __m128i lo = _mm_loadl_epi64((const __m128i *)(const void *)(src + 2 * i * load_step));
        const __m128i hi =
            _mm_loadl_epi64((const __m128i *)(const void *)(src + (2 * i + 1) * load_step));
        r[i] = _mm_unpacklo_epi64(lo, hi); /* outputs 2i, 2i+1: 4 taps each */
    }
    const __m128i t0 = _mm_unpacklo_epi16(r[0], r[1]), t1 = _mm_unpackhi_epi16(r[0], r[1]);
    const __m128i t2 = _mm_unpacklo_epi16(r[2], r[3]), t3 = _mm_unpackhi_epi16(r[2], r[3]);
    const __m128i u0 = _mm_unpacklo_epi16(t0, t1), u1 = _mm_unpackhi_epi16(t0, t1);
    const __m128i u2 = _mm_unpacklo_epi16(t2, t3), u3 = _mm_unpackhi_epi16(t2, t3);
    _mm_storeu_si128((__m128i *)(void *)dst, _mm_unpacklo_epi64(u0, u2));
    _mm_storeu_si128((__m128i *)(void *)(dst + row_step), _mm_unpackhi_epi64(u0, u2));
    _mm_storeu_si128((__m128i *)(void *)(dst + 2 * row_step), _mm_unpacklo_epi64(u1, u3));
    _mm_storeu_si128((__m128i *)(void *)(dst + 3 * row_step), _mm_unpackhi_epi64(u1, u3));
}

typedef void transpose_fn(int16_t *dst, size_t row_step, const int16_t *src, size_t load_step);

/* im2col of a K x K kernel without padding, 8 outputs of a row at a time by tr (K taps each;
 * inlined into each caller with its tr, which must also be TGT: clang refuses to inline an
 * AVX2 function into one compiled without it) */
static TGT inline __attribute__((always_inline)) void
im2col_transposed(int16_t *col, const int16_t *x, const tq_conv_shape *g, int K, transpose_fn *tr)
{
    TQ_ASSERT(g->k == K && g->pad == 0);
    const int H = g->h_in, W = g->w_in, S = g->stride;
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    const size_t plane = (size_t)ho * wo; /* one output row of col */
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++) {
            int16_t *rows = col + (size_t)((c * K + ki) * K) * plane; /* kj = 0..K-1 */
            for (int oh = 0; oh < ho; oh++) {
                const int16_t *src = x + ((size_t)c * H + (size_t)oh * S + ki) * W;
                int16_t *dst = rows + (size_t)oh * wo;
                int ow = 0;
                for (; ow + 8 <= wo; ow += 8) /* taps ow S .. ow S + K - 1 lie in the row */
                    tr(dst + ow, plane, src + (size_t)ow * S, (size_t)S);
                if (ow < wo && wo >= 8) /* the last 8 outputs again (the overlap: same values) */
                    tr(dst + wo - 8, plane, src + (size_t)(wo - 8) * S, (size_t)S);
                else
                    for (; ow < wo; ow++)
                        for (int kj = 0; kj < K; kj++)
                            dst[kj * plane + ow] = src[(size_t)ow * S + kj];
            }
        }
}

TGT void tq_im2col_k8_avx2_fx(int16_t *col, const int16_t *x, const tq_conv_shape *g)
{
    im2col_transposed(col, x, g, 8, transpose8_store);
}

TGT void tq_im2col_k4_avx2_fx(int16_t *col, const int16_t *x, const tq_conv_shape *g)
{
    im2col_transposed(col, x, g, 4, transpose8x4_store);
}

void tq_gemm_avx2_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k,
                     int lda, int ldb, int ldc, unsigned flags)
{
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    TQ_ASSERT(!(ta && tb));
    const int acc = (flags & TQ_GEMM_ACCUMULATE) != 0;
    if (k == 0) {
        if (!acc)
            for (int i = 0; i < m; i++)
                memset(c + (size_t)i * ldc, 0, sizeof(int64_t) * (size_t)n);
        return;
    }
    if (tb)
        gemm_dots(c, ldc, a, lda, b, ldb, m, n, k, acc);
    else
        gemm_tiles(c, ldc, a, lda, ta, b, ldb, m, n, k, acc);
}
#endif
