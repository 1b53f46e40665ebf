/* tinyq — fast GEMM kernels for AVX2 + FMA (x86-64 only; chosen at run time, exec.h).
 * The arithmetic of each element is fixed in gemm_fast.h (the same as the AVX-512 kernels,
 * so the two give identical bits); this file only picks the tile: 4 rows x 24 columns
 * (3 x 8-float vectors, 12 accumulators of the 16 registers). */
#include "gemm_fast.h"

#ifdef TQ_HAVE_X86_KERNELS
#include <immintrin.h>

#define TGT __attribute__((target("avx2,fma")))
#define MR TQ_AVX2_MR
#define NR TQ_AVX2_NR

/* lanes 0..left-1 of an 8-float vector */
static TGT inline __m256i lane_mask(int left)
{
    const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(left), idx);
}

/* Where row i of A sits at depth p: packed panels (kc, MR), or (direct, ars > 0) row-major
 * rows ars floats apart, read in place. */
#define A_AT(ap, ars, direct, i, p)                                                                \
    ((direct) ? (ap) + (long)(i) * (ars) + (p) : (ap) + (long)(p) * MR + (i))

/* B rows at least PF_MIN_LDB floats apart (fc1's weights read by column tiles for its input
 * gradient: every depth step on another page) defeat the hardware prefetchers; the tiles
 * then fetch the row PF_ROWS ahead themselves (a hint: results unchanged) */
#define PF_ROWS 16
#define PF_MIN_LDB 1024

/* one 4 x (8 nv) tile, nr <= 8 nv columns and mr <= 4 rows valid; full: all 8 nv columns
 * valid (plain loads), else only the last vector is masked; a direct A has only mr rows (the
 * missing ones repeat row 0 and are not stored). nv < 3 keeps the FMAs of a narrow edge tile
 * (fc1's 32 batch columns: 16 + 16) to the columns it has. */
static TGT inline __attribute__((always_inline)) void
tile_body(float *c, int ldc, const float *ap, int ars, const float *b0p, int ldb, int kc,
          const int *off, int nseg, int mr, int nr, int accumulate, const int nv, const int full,
          const int direct)
{
    const int r1 = mr > 1, r2 = mr > 2 ? 2 : 0, r3 = mr > 3 ? 3 : 0;
    const int pf = ldb >= PF_MIN_LDB;
    const __m256i km = lane_mask(nr - 8 * (nv - 1)); /* the last vector's lanes */
    __m256 c00 = _mm256_setzero_ps(), c01 = c00, c02 = c00, c10 = c00, c11 = c00, c12 = c00;
    __m256 c20 = c00, c21 = c00, c22 = c00, c30 = c00, c31 = c00, c32 = c00;
    for (int sg = 0, p = 0; sg < nseg; sg++)
    for (const float *b = b0p + (off ? off[sg] : 0), *bend = b + (long)kc * ldb; b != bend;
         p++, b += ldb) {
        if (pf) { /* rows far apart: fetch a later row's chunk (first and last byte) */
            const char *q = (const char *)(b + (long)PF_ROWS * ldb);
            _mm_prefetch(q, _MM_HINT_T0);
            _mm_prefetch(q + 32 * nv - 4, _MM_HINT_T0);
        }
#define LD(v)                                                                                      \
    (full || (v) < nv - 1 ? _mm256_loadu_ps(b + 8 * (v)) : _mm256_maskload_ps(b + 8 * (v), km))
        const __m256 b0 = LD(0);
        const __m256 b1 = nv > 1 ? LD(1) : b0;
        const __m256 b2 = nv > 2 ? LD(2) : b0;
#undef LD
        __m256 a;
#define ROW(i, ri)                                                                                 \
    a = _mm256_broadcast_ss(A_AT(ap, ars, direct, direct ? ri : i, p));                           \
    c##i##0 = _mm256_fmadd_ps(a, b0, c##i##0);                                                     \
    if (nv > 1)                                                                                    \
        c##i##1 = _mm256_fmadd_ps(a, b1, c##i##1);                                                 \
    if (nv > 2)                                                                                    \
        c##i##2 = _mm256_fmadd_ps(a, b2, c##i##2);
        ROW(0, 0) ROW(1, r1) ROW(2, r2) ROW(3, r3)
#undef ROW
    }
    const __m256 acc[MR][3] = {{c00, c01, c02}, {c10, c11, c12}, {c20, c21, c22},
                               {c30, c31, c32}};
    for (int i = 0; i < mr; i++)
        for (int v = 0; v < nv; v++) {
            float *cv = c + (long)i * ldc + 8 * v;
            __m256 t = acc[i][v];
            if (full || v < nv - 1) {
                if (accumulate)
                    t = _mm256_add_ps(_mm256_loadu_ps(cv), t);
                _mm256_storeu_ps(cv, t);
            } else {
                if (accumulate)
                    t = _mm256_add_ps(_mm256_maskload_ps(cv, km), t);
                _mm256_maskstore_ps(cv, km, t);
            }
        }
}

typedef void tile_fn(float *c, int ldc, const float *ap, int ars, const float *b, int ldb, int kc,
                     const int *off, int nseg, int mr, int nr, int accumulate);
#define TILE_FN(name, nv, full, direct)                                                            \
    static TGT void name(float *c, int ldc, const float *ap, int ars, const float *b, int ldb,   \
                         int kc, const int *off, int nseg, int mr, int nr, int accumulate)        \
    {                                                                                              \
        tile_body(c, ldc, ap, ars, b, ldb, kc, off, nseg, mr, nr, accumulate, nv, full, direct);   \
    }
/* 24, 16 and 8 columns, all valid (f) or not, packed or direct A */
TILE_FN(tile24f, 3, 1, 0)
TILE_FN(tile24, 3, 0, 0)
TILE_FN(tile16f, 2, 1, 0)
TILE_FN(tile16, 2, 0, 0)
TILE_FN(tile8f, 1, 1, 0)
TILE_FN(tile8, 1, 0, 0)
TILE_FN(tile24f_direct, 3, 1, 1)
TILE_FN(tile24_direct, 3, 0, 1)
TILE_FN(tile16f_direct, 2, 1, 1)
TILE_FN(tile16_direct, 2, 0, 1)
TILE_FN(tile8f_direct, 1, 1, 1)
TILE_FN(tile8_direct, 1, 0, 1)
#undef TILE_FN

/* A read in place, 16 valid columns: 6 rows x 2 vectors, 12 FMA chains where the 4-row tile
 * of 16 columns has 8 (too few to cover the FMA latency: fc1's forward, 32 batch columns);
 * mr <= 6 rows valid, the missing ones repeat row 0 and are not stored */
static TGT void tile6x16_direct(float *c, int ldc, const float *ap, int ars, const float *b0p,
                                int ldb, int kc, int mr, int accumulate)
{
    const float *ar[6];
    for (int i = 0; i < 6; i++)
        ar[i] = ap + (long)(i < mr ? i : 0) * ars;
    __m256 c00 = _mm256_setzero_ps(), c01 = c00, c10 = c00, c11 = c00, c20 = c00, c21 = c00;
    __m256 c30 = c00, c31 = c00, c40 = c00, c41 = c00, c50 = c00, c51 = c00;
    const float *b = b0p;
    for (int p = 0; p < kc; p++, b += ldb) {
        const __m256 b0 = _mm256_loadu_ps(b), b1 = _mm256_loadu_ps(b + 8);
        __m256 a;
#define ROW6(i)                                                                                    \
    a = _mm256_broadcast_ss(ar[i] + p);                                                            \
    c##i##0 = _mm256_fmadd_ps(a, b0, c##i##0);                                                     \
    c##i##1 = _mm256_fmadd_ps(a, b1, c##i##1);
        ROW6(0) ROW6(1) ROW6(2) ROW6(3) ROW6(4) ROW6(5)
#undef ROW6
    }
    const __m256 acc[6][2] = {{c00, c01}, {c10, c11}, {c20, c21},
                              {c30, c31}, {c40, c41}, {c50, c51}};
    for (int i = 0; i < mr; i++)
        for (int v = 0; v < 2; v++) {
            float *cv = c + (long)i * ldc + 8 * v;
            __m256 t = acc[i][v];
            if (accumulate)
                t = _mm256_add_ps(_mm256_loadu_ps(cv), t);
            _mm256_storeu_ps(cv, t);
        }
}

TGT void tq_gemm_tiles_avx2(float *c, int ldc, const float *ap, long apanel, int ars, int m,
                            const float *b, int ldb, int j0, int j1, int kc, const int *off,
                            int nseg, int accumulate)
{
    static tile_fn *const fns[2][3][2] = {
        {{tile8, tile8f}, {tile16, tile16f}, {tile24, tile24f}},
        {{tile8_direct, tile8f_direct}, {tile16_direct, tile16f_direct},
         {tile24_direct, tile24f_direct}}};
    for (int jr = j0, nr; jr < j1; jr += nr) {
        /* 25..32 columns left (fc1's forward: 32 batch columns) as 16 + the rest, not 24 + 8:
         * an 8-column tile has 4 FMA chains, too few to cover the FMA latency */
        const int left = j1 - jr;
        nr = left > NR && left <= NR + 8 ? 16 : left < NR ? left : NR;
        /* (B rows far apart keep the 4-row tiles, which prefetch them) */
        if (ars != 0 && nr == 16 && nseg == 1 && ldb < PF_MIN_LDB) {
            for (int ir = 0; ir < m; ir += 6)
                tile6x16_direct(c + (long)ir * ldc + jr, ldc, ap + (long)ir * ars, ars, b + jr,
                                ldb, kc, m - ir < 6 ? m - ir : 6, accumulate);
            continue;
        }
        const int nv = (nr + 7) / 8;
        tile_fn *f = fns[ars != 0][nv - 1][nr == 8 * nv];
        for (int ir = 0; ir < m; ir += MR) {
            const int mr = m - ir < MR ? m - ir : MR;
            /* a direct A's rows are ars apart (the caller's panels may hold more rows) */
            f(c + (long)ir * ldc + jr, ldc, ars ? ap + (long)ir * ars : ap + ir / MR * apanel,
              ars, b + jr, ldb, kc, off, nseg, mr, nr, accumulate);
        }
    }
}

/* 16 lanes (lo = 0..7, hi = 8..15) reduced by the fixed tree of gemm_fast.h */
static TGT float reduce16(__m256 lo, __m256 hi)
{
    float l[16];
    _mm256_storeu_ps(l, lo);
    _mm256_storeu_ps(l + 8, hi);
    for (int w = 8; w >= 1; w /= 2)
        for (int i = 0; i < w; i++)
            l[i] += l[i + w];
    return l[0];
}

/* one A row against B rows j0..j1-1, 4 at a time (the batch-1 forward's dense layers: the
 * 2 x 2 blocks below would load and multiply the one row twice) */
static TGT void dots_row(float *c, const float *a, const float *b, int ldb, int j0, int j1, int k,
                         int accumulate)
{
    const int k16 = k / 16 * 16, t = k - k16;
    const __m256i klo = lane_mask(t), khi = lane_mask(t - 8);
    for (int j = j0; j < j1; j += 4) {
        const float *br[4];
        for (int v = 0; v < 4; v++)
            br[v] = b + (long)(j + v < j1 ? j + v : j1 - 1) * ldb;
        __m256 sl[4], sh[4];
        for (int v = 0; v < 4; v++)
            sl[v] = _mm256_setzero_ps(), sh[v] = sl[v];
        for (int p = 0; p < k16; p += 16) {
            const __m256 al = _mm256_loadu_ps(a + p), ah = _mm256_loadu_ps(a + p + 8);
            for (int v = 0; v < 4; v++) {
                sl[v] = _mm256_fmadd_ps(al, _mm256_loadu_ps(br[v] + p), sl[v]);
                sh[v] = _mm256_fmadd_ps(ah, _mm256_loadu_ps(br[v] + p + 8), sh[v]);
            }
        }
        if (t) {
            const __m256 al = _mm256_maskload_ps(a + k16, klo);
            const __m256 ah = _mm256_maskload_ps(a + k16 + 8, khi);
            for (int v = 0; v < 4; v++) {
                sl[v] = _mm256_fmadd_ps(al, _mm256_maskload_ps(br[v] + k16, klo), sl[v]);
                sh[v] = _mm256_fmadd_ps(ah, _mm256_maskload_ps(br[v] + k16 + 8, khi), sh[v]);
            }
        }
        for (int v = 0; v < 4 && j + v < j1; v++) {
            const float d = reduce16(sl[v], sh[v]);
            c[j + v] = accumulate ? c[j + v] + d : d;
        }
    }
}

TGT void tq_gemm_dots_avx2(float *c, int ldc, const float *a, int lda, const float *b, int ldb,
                           int i0, int i1, int j0, int j1, int k, int accumulate)
{
    if (i1 - i0 == 1) {
        dots_row(c + (long)i0 * ldc, a + (long)i0 * lda, b, ldb, j0, j1, k, accumulate);
        return;
    }
    const int k16 = k / 16 * 16, t = k - k16;
    const __m256i klo = lane_mask(t), khi = lane_mask(t - 8);
    /* blocks of 2 B rows x 2 A rows, 16 lanes as two 8-float halves; edge blocks repeat
     * their last row and store only the valid results */
    for (int j = j0; j < j1; j += 2)
        for (int i = i0; i < i1; i += 2) {
            const float *a0 = a + (long)i * lda, *a1 = a + (long)(i + 1 < i1 ? i + 1 : i) * lda;
            const float *b0 = b + (long)j * ldb, *b1 = b + (long)(j + 1 < j1 ? j + 1 : j) * ldb;
            __m256 s00l = _mm256_setzero_ps(), s00h = s00l, s01l = s00l, s01h = s00l;
            __m256 s10l = s00l, s10h = s00l, s11l = s00l, s11h = s00l;
            for (int p = 0; p < k16; p += 16) {
                const __m256 a0l = _mm256_loadu_ps(a0 + p), a0h = _mm256_loadu_ps(a0 + p + 8);
                const __m256 a1l = _mm256_loadu_ps(a1 + p), a1h = _mm256_loadu_ps(a1 + p + 8);
                const __m256 b0l = _mm256_loadu_ps(b0 + p), b0h = _mm256_loadu_ps(b0 + p + 8);
                const __m256 b1l = _mm256_loadu_ps(b1 + p), b1h = _mm256_loadu_ps(b1 + p + 8);
                s00l = _mm256_fmadd_ps(a0l, b0l, s00l), s00h = _mm256_fmadd_ps(a0h, b0h, s00h);
                s01l = _mm256_fmadd_ps(a0l, b1l, s01l), s01h = _mm256_fmadd_ps(a0h, b1h, s01h);
                s10l = _mm256_fmadd_ps(a1l, b0l, s10l), s10h = _mm256_fmadd_ps(a1h, b0h, s10h);
                s11l = _mm256_fmadd_ps(a1l, b1l, s11l), s11h = _mm256_fmadd_ps(a1h, b1h, s11h);
            }
            if (t) {
                const __m256 a0l = _mm256_maskload_ps(a0 + k16, klo);
                const __m256 a0h = _mm256_maskload_ps(a0 + k16 + 8, khi);
                const __m256 a1l = _mm256_maskload_ps(a1 + k16, klo);
                const __m256 a1h = _mm256_maskload_ps(a1 + k16 + 8, khi);
                const __m256 b0l = _mm256_maskload_ps(b0 + k16, klo);
                const __m256 b0h = _mm256_maskload_ps(b0 + k16 + 8, khi);
                const __m256 b1l = _mm256_maskload_ps(b1 + k16, klo);
                const __m256 b1h = _mm256_maskload_ps(b1 + k16 + 8, khi);
                s00l = _mm256_fmadd_ps(a0l, b0l, s00l), s00h = _mm256_fmadd_ps(a0h, b0h, s00h);
                s01l = _mm256_fmadd_ps(a0l, b1l, s01l), s01h = _mm256_fmadd_ps(a0h, b1h, s01h);
                s10l = _mm256_fmadd_ps(a1l, b0l, s10l), s10h = _mm256_fmadd_ps(a1h, b0h, s10h);
                s11l = _mm256_fmadd_ps(a1l, b1l, s11l), s11h = _mm256_fmadd_ps(a1h, b1h, s11h);
            }
            const float d[2][2] = {{reduce16(s00l, s00h), reduce16(s01l, s01h)},
                                   {reduce16(s10l, s10h), reduce16(s11l, s11h)}};
            for (int u = 0; u < 2 && i + u < i1; u++)
                for (int v = 0; v < 2 && j + v < j1; v++) {
                    float *cij = c + (long)(i + u) * ldc + j + v;
                    *cij = accumulate ? *cij + d[u][v] : d[u][v];
                }
        }
}

/* tq_gemm_gather_ex_f32's tile: 6 rows x 16 columns (2 vectors), 12 FMA chains */
#define GT_NAME tq_gemm_gather_avx2
#define GT_TGT TGT
#define GT_ROWS 6
#define GT_COLS 16
#define GT_AVX2 1
#include "gather_tile.h"
#else
typedef int tq_gemm_avx2_unused; /* not an x86-64 GCC build: no kernels here */
#endif
