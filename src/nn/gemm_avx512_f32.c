/* tinyq — fast GEMM kernels for AVX-512F (x86-64 only; chosen at run time, exec.h).
 * The arithmetic of each element is fixed in gemm_fast.h; this file only picks the tile:
 * 8 rows x 48 columns (3 x 16-float vectors, 24 accumulators of the 32 registers). */
#include "gemm_fast.h"

#ifdef TQ_HAVE_X86_KERNELS
#include <immintrin.h>

#define TGT __attribute__((target("avx512f,avx2,fma")))
#define MR TQ_AVX512_MR
#define NR TQ_AVX512_NR

static TGT inline __mmask16 lane_mask(int nr, int v)
{
    int left = nr - 16 * v;
    return left >= 16 ? (__mmask16)0xFFFF : left <= 0 ? (__mmask16)0 : (__mmask16)((1u << left) - 1u);
}

/* one 8 x 48 tile, nr <= 48 columns and mr <= 8 rows of it valid */
static TGT void tile(float *c, int ldc, const float *ap, const float *b, int ldb, int kc, int mr,
                     int nr, int accumulate)
{
    const __mmask16 k0 = lane_mask(nr, 0), k1 = lane_mask(nr, 1), k2 = lane_mask(nr, 2);
    __m512 c00 = _mm512_setzero_ps(), c01 = c00, c02 = c00, c10 = c00, c11 = c00, c12 = c00;
    __m512 c20 = c00, c21 = c00, c22 = c00, c30 = c00, c31 = c00, c32 = c00;
    __m512 c40 = c00, c41 = c00, c42 = c00, c50 = c00, c51 = c00, c52 = c00;
    __m512 c60 = c00, c61 = c00, c62 = c00, c70 = c00, c71 = c00, c72 = c00;
    for (int p = 0; p < kc; p++, ap += MR, b += ldb) {
        const __m512 b0 = _mm512_maskz_loadu_ps(k0, b);
        const __m512 b1 = _mm512_maskz_loadu_ps(k1, b + 16);
        const __m512 b2 = _mm512_maskz_loadu_ps(k2, b + 32);
        __m512 a;
#define ROW(i)                                                                                     \
    a = _mm512_set1_ps(ap[i]);                                                                     \
    c##i##0 = _mm512_fmadd_ps(a, b0, c##i##0);                                                     \
    c##i##1 = _mm512_fmadd_ps(a, b1, c##i##1);                                                     \
    c##i##2 = _mm512_fmadd_ps(a, b2, c##i##2);
        ROW(0) ROW(1) ROW(2) ROW(3) ROW(4) ROW(5) ROW(6) ROW(7)
#undef ROW
    }
    const __m512 acc[MR][3] = {{c00, c01, c02}, {c10, c11, c12}, {c20, c21, c22},
                               {c30, c31, c32}, {c40, c41, c42}, {c50, c51, c52},
                               {c60, c61, c62}, {c70, c71, c72}};
    const __mmask16 km[3] = {k0, k1, k2};
    for (int i = 0; i < mr; i++)
        for (int v = 0; v < 3; v++) {
            if (!km[v])
                continue;
            float *cv = c + (long)i * ldc + 16 * v;
            __m512 t = acc[i][v];
            if (accumulate)
                t = _mm512_add_ps(_mm512_maskz_loadu_ps(km[v], cv), t);
            _mm512_mask_storeu_ps(cv, km[v], t);
        }
}

/* one 8 x 16 tile (nr <= 16): narrow B panels (the packed-B layout's 12 columns) */
static TGT void tile16(float *c, int ldc, const float *ap, const float *b, int ldb, int kc,
                       int mr, int nr, int accumulate)
{
    const __mmask16 k0 = lane_mask(nr, 0);
    __m512 c0 = _mm512_setzero_ps(), c1 = c0, c2 = c0, c3 = c0, c4 = c0, c5 = c0, c6 = c0,
           c7 = c0;
    for (int p = 0; p < kc; p++, ap += MR, b += ldb) {
        const __m512 b0 = _mm512_maskz_loadu_ps(k0, b);
        c0 = _mm512_fmadd_ps(_mm512_set1_ps(ap[0]), b0, c0);
        c1 = _mm512_fmadd_ps(_mm512_set1_ps(ap[1]), b0, c1);
        c2 = _mm512_fmadd_ps(_mm512_set1_ps(ap[2]), b0, c2);
        c3 = _mm512_fmadd_ps(_mm512_set1_ps(ap[3]), b0, c3);
        c4 = _mm512_fmadd_ps(_mm512_set1_ps(ap[4]), b0, c4);
        c5 = _mm512_fmadd_ps(_mm512_set1_ps(ap[5]), b0, c5);
        c6 = _mm512_fmadd_ps(_mm512_set1_ps(ap[6]), b0, c6);
        c7 = _mm512_fmadd_ps(_mm512_set1_ps(ap[7]), b0, c7);
    }
    const __m512 acc[MR] = {c0, c1, c2, c3, c4, c5, c6, c7};
    for (int i = 0; i < mr; i++) {
        float *ci = c + (long)i * ldc;
        __m512 t = acc[i];
        if (accumulate)
            t = _mm512_add_ps(_mm512_maskz_loadu_ps(k0, ci), t);
        _mm512_mask_storeu_ps(ci, k0, t);
    }
}

TGT void tq_gemm_tiles_avx512(float *c, int ldc, const float *ap, long apanel, int m,
                              const float *b, int ldb, int j0, int j1, int kc, int accumulate)
{
    for (int jr = j0; jr < j1; jr += NR) {
        const int nr = j1 - jr < NR ? j1 - jr : NR;
        for (int ir = 0; ir < m; ir += MR)
            (nr <= 16 ? tile16 : tile)(c + (long)ir * ldc + jr, ldc, ap + ir / MR * apanel,
                                       b + jr, ldb, kc, m - ir < MR ? m - ir : MR, nr,
                                       accumulate);
    }
}

/* 16 lanes reduced by the fixed tree of gemm_fast.h */
static TGT float reduce16(__m512 v)
{
    float l[16];
    _mm512_storeu_ps(l, v);
    for (int w = 8; w >= 1; w /= 2)
        for (int i = 0; i < w; i++)
            l[i] += l[i + w];
    return l[0];
}

TGT void tq_gemm_dots_avx512(float *c, int ldc, const float *a, int lda, const float *b, int ldb,
                             int i0, int i1, int j0, int j1, int k, int accumulate)
{
    const int k16 = k / 16 * 16;
    const __mmask16 kt = (__mmask16)((1u << (k - k16)) - 1u);
    /* blocks of 4 B rows x 4 A rows; a block at the edge repeats its last row and stores
     * only the valid results. B rows outer: each is read from memory once. */
    for (int j = j0; j < j1; j += 4)
        for (int i = i0; i < i1; i += 4) {
            const float *ar[4], *br[4];
            for (int u = 0; u < 4; u++) {
                ar[u] = a + (long)(i + u < i1 ? i + u : i1 - 1) * lda;
                br[u] = b + (long)(j + u < j1 ? j + u : j1 - 1) * ldb;
            }
            __m512 s[4][4];
            for (int u = 0; u < 4; u++)
                for (int v = 0; v < 4; v++)
                    s[u][v] = _mm512_setzero_ps();
            for (int p = 0; p < k16; p += 16) {
                __m512 av[4], bv[4];
                for (int u = 0; u < 4; u++) {
                    av[u] = _mm512_loadu_ps(ar[u] + p);
                    bv[u] = _mm512_loadu_ps(br[u] + p);
                }
                for (int u = 0; u < 4; u++)
                    for (int v = 0; v < 4; v++)
                        s[u][v] = _mm512_fmadd_ps(av[u], bv[v], s[u][v]);
            }
            if (k16 < k)
                for (int u = 0; u < 4; u++) {
                    const __m512 av = _mm512_maskz_loadu_ps(kt, ar[u] + k16);
                    for (int v = 0; v < 4; v++)
                        s[u][v] = _mm512_fmadd_ps(av, _mm512_maskz_loadu_ps(kt, br[v] + k16),
                                                  s[u][v]);
                }
            for (int u = 0; u < 4 && i + u < i1; u++)
                for (int v = 0; v < 4 && j + v < j1; v++) {
                    float *cij = c + (long)(i + u) * ldc + j + v;
                    const float d = reduce16(s[u][v]);
                    *cij = accumulate ? *cij + d : d;
                }
        }
}
#else
typedef int tq_gemm_avx512_unused; /* not an x86-64 GCC build: no kernels here */
#endif
