/* tinyq — fast GEMM kernels for AVX-512F (x86-64 only; chosen at run time, exec.h).
 * The arithmetic of each element is fixed in gemm_fast.h; this file only picks the tile:
 * 8 rows x 48 columns (3 x 16-float vectors, 24 accumulators of the 32 registers). */
#include "gemm_fast.h"

#ifdef TQ_HAVE_X86_KERNELS
#include <immintrin.h>

#define TGT __attribute__((target("avx512f,avx2,fma")))
#define MR TQ_AVX512_MR
/* B rows at least PF_MIN_LDB floats apart (fc1's weights read by column tiles for its input
 * gradient: every depth step on another page) defeat the hardware prefetchers; the full
 * tiles then fetch the chunk PF_ROWS rows ahead themselves (a hint: results unchanged) */
#define PF_ROWS 16
#define PF_MIN_LDB 1024
#define NR TQ_AVX512_NR

static TGT inline __mmask16 lane_mask(int nr, int v)
{
    int left = nr - 16 * v;
    return left >= 16 ? (__mmask16)0xFFFF : left <= 0 ? (__mmask16)0 : (__mmask16)((1u << left) - 1u);
}

/* Where row i of A sits at depth p: packed panels (kc, MR), or (direct, ars > 0) row-major
 * rows ars floats apart, read in place. */
#define A_AT(ap, ars, direct, i, p)                                                                \
    ((direct) ? (ap)[(long)(i) * (ars) + (p)] : (ap)[(long)(p) * MR + (i)])

/* one 8 x (16 nv) tile, nr <= 16 nv columns and mr <= 8 rows of it valid (a direct A has
 * only mr rows: the missing ones repeat row 0 and are not stored) */
static TGT inline __attribute__((always_inline)) void
tile_body(float *c, int ldc, const float *ap, int ars, const float *b0p, int ldb, int kc,
          const int *off, int nseg, int mr, int nr, int accumulate, const int nv, const int direct,
          const int full)
{
    /* full: all 16 nv columns valid, plain loads (no masks to keep in registers) */
    const int pfrows = ldb >= PF_MIN_LDB ? PF_ROWS : 0;
    const __mmask16 k0 = lane_mask(nr, 0), k1 = lane_mask(nr, 1), k2 = lane_mask(nr, 2);
    __m512 c00 = _mm512_setzero_ps(), c01 = c00, c02 = c00, c10 = c00, c11 = c00, c12 = c00;
    __m512 c20 = c00, c21 = c00, c22 = c00, c30 = c00, c31 = c00, c32 = c00;
    __m512 c40 = c00, c41 = c00, c42 = c00, c50 = c00, c51 = c00, c52 = c00;
    __m512 c60 = c00, c61 = c00, c62 = c00, c70 = c00, c71 = c00, c72 = c00;
    const int r1 = mr > 1, r2 = mr > 2 ? 2 : 0, r3 = mr > 3 ? 3 : 0, r4 = mr > 4 ? 4 : 0;
    const int r5 = mr > 5 ? 5 : 0, r6 = mr > 6 ? 6 : 0, r7 = mr > 7 ? 7 : 0;
    for (int sg = 0, p = 0; sg < nseg; sg++)
    for (const float *b = b0p + (off ? off[sg] : 0), *bend = b + (long)kc * ldb; b != bend;
         p++, b += ldb) {
        if (full && nv == 3 && pfrows) { /* rows far apart: fetch a later row's chunk */
            const char *q = (const char *)(b + (long)pfrows * ldb);
            _mm_prefetch(q, _MM_HINT_T0);
            _mm_prefetch(q + 64, _MM_HINT_T0);
            _mm_prefetch(q + 128, _MM_HINT_T0);
        }
        const __m512 b0 = full ? _mm512_loadu_ps(b) : _mm512_maskz_loadu_ps(k0, b);
        const __m512 b1 = nv < 2 ? b0 : full ? _mm512_loadu_ps(b + 16)
                                             : _mm512_maskz_loadu_ps(k1, b + 16);
        const __m512 b2 = nv < 3 ? b0 : full ? _mm512_loadu_ps(b + 32)
                                             : _mm512_maskz_loadu_ps(k2, b + 32);
        __m512 a;
#define ROW(i, ri)                                                                                 \
    a = _mm512_set1_ps(A_AT(ap, ars, direct, direct ? ri : i, p));                                \
    c##i##0 = _mm512_fmadd_ps(a, b0, c##i##0);                                                     \
    if (nv > 1)                                                                                    \
        c##i##1 = _mm512_fmadd_ps(a, b1, c##i##1);                                                 \
    if (nv > 2)                                                                                    \
        c##i##2 = _mm512_fmadd_ps(a, b2, c##i##2);
        ROW(0, 0) ROW(1, r1) ROW(2, r2) ROW(3, r3) ROW(4, r4) ROW(5, r5) ROW(6, r6) ROW(7, r7)
#undef ROW
    }
    const __m512 acc[MR][3] = {{c00, c01, c02}, {c10, c11, c12}, {c20, c21, c22},
                               {c30, c31, c32}, {c40, c41, c42}, {c50, c51, c52},
                               {c60, c61, c62}, {c70, c71, c72}};
    const __mmask16 km[3] = {k0, k1, k2};
    for (int i = 0; i < mr; i++)
        for (int v = 0; v < nv; v++) {
            if (!km[v])
                continue;
            float *cv = c + (long)i * ldc + 16 * v;
            __m512 t = acc[i][v];
            if (accumulate)
                t = _mm512_add_ps(_mm512_maskz_loadu_ps(km[v], cv), t);
            _mm512_mask_storeu_ps(cv, km[v], t);
        }
}

typedef void tile_fn(float *c, int ldc, const float *ap, int ars, const float *b, int ldb, int kc,
                     const int *off, int nseg, int mr, int nr, int accumulate);
#define TILE_FN(name, nv, direct, full)                                                            \
    static TGT void name(float *c, int ldc, const float *ap, int ars, const float *b, int ldb,   \
                         int kc, const int *off, int nseg, int mr, int nr, int accumulate)        \
    {                                                                                              \
        tile_body(c, ldc, ap, ars, b, ldb, kc, off, nseg, mr, nr, accumulate, nv, direct, full);   \
    }
/* 48, 32 and 16 columns (16: the packed-B layout's 12-column panels), packed or direct A,
 * all columns valid or some */
TILE_FN(tile48f, 3, 0, 1)
TILE_FN(tile48, 3, 0, 0)
TILE_FN(tile32f, 2, 0, 1)
TILE_FN(tile32, 2, 0, 0)
TILE_FN(tile16, 1, 0, 0)
TILE_FN(tile48f_direct, 3, 1, 1)
TILE_FN(tile48_direct, 3, 1, 0)
TILE_FN(tile32f_direct, 2, 1, 1)
TILE_FN(tile32_direct, 2, 1, 0)
TILE_FN(tile16_direct, 1, 1, 0)
#undef TILE_FN

TGT void tq_gemm_tiles_avx512(float *c, int ldc, const float *ap, long apanel, int ars, int m,
                              const float *b, int ldb, int j0, int j1, int kc, const int *off,
                              int nseg, int accumulate)
{
    for (int jr = j0; jr < j1; jr += NR) {
        const int nr = j1 - jr < NR ? j1 - jr : NR;
        for (int ir = 0; ir < m; ir += MR) {
            float *ct = c + (long)ir * ldc + jr;
            const float *at = ap + ir / MR * apanel;
            const int mr = m - ir < MR ? m - ir : MR;
            tile_fn *f = nr <= 16   ? (ars ? tile16_direct : tile16)
                         : nr < 32  ? (ars ? tile32_direct : tile32)
                         : nr == 32 ? (ars ? tile32f_direct : tile32f)
                         : nr < 48  ? (ars ? tile48_direct : tile48)
                                    : (ars ? tile48f_direct : tile48f);
            f(ct, ldc, at, ars, b + jr, ldb, kc, off, nseg, mr, nr, accumulate);
        }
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

/* one A row against B rows j0..j1-1, 8 at a time (the batch-1 forward's dense layers: the
 * 4 x 4 blocks below would repeat the one row and do 4 times the multiply-adds; fc1 reads its
 * 2.6 MB of weights once per call) */
static TGT void dots_row(float *c, const float *a, const float *b, int ldb, int j0, int j1, int k,
                         int accumulate)
{
    const int k16 = k / 16 * 16;
    const __mmask16 kt = (__mmask16)((1u << (k - k16)) - 1u);
    for (int j = j0; j < j1; j += 8) {
        const float *br[8];
        for (int v = 0; v < 8; v++)
            br[v] = b + (long)(j + v < j1 ? j + v : j1 - 1) * ldb;
        __m512 s[8];
        for (int v = 0; v < 8; v++)
            s[v] = _mm512_setzero_ps();
        for (int p = 0; p < k16; p += 16) {
            const __m512 av = _mm512_loadu_ps(a + p);
            for (int v = 0; v < 8; v++)
                s[v] = _mm512_fmadd_ps(av, _mm512_loadu_ps(br[v] + p), s[v]);
        }
        if (k16 < k) {
            const __m512 av = _mm512_maskz_loadu_ps(kt, a + k16);
            for (int v = 0; v < 8; v++)
                s[v] = _mm512_fmadd_ps(av, _mm512_maskz_loadu_ps(kt, br[v] + k16), s[v]);
        }
        for (int v = 0; v < 8 && j + v < j1; v++) {
            const float d = reduce16(s[v]);
            c[j + v] = accumulate ? c[j + v] + d : d;
        }
    }
}

TGT void tq_gemm_dots_avx512(float *c, int ldc, const float *a, int lda, const float *b, int ldb,
                             int i0, int i1, int j0, int j1, int k, int accumulate)
{
    if (i1 - i0 == 1) {
        dots_row(c + (long)i0 * ldc, a + (long)i0 * lda, b, ldb, j0, j1, k, accumulate);
        return;
    }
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

/* tq_gemm_gather_ex_f32's tiles: 8 rows x 32 columns (2 vectors, 16 FMA chains), and 6 x 16
 * (6 chains) for the last 16 columns of an odd multiple of 16. Each broadcast of A feeds
 * every vector of its tile row, and the broadcasts, not the FMAs, set the pace: measured on
 * an AMD EPYC (Zen 5), conv1's forward product (400 x 16 x 256) ran at 104 GFLOP/s in the
 * 12 x 16 tile these replace, 123 in 6 x 16, and a 32-column product at 104 in 12 x 16, 164
 * in 8 x 32 (one core; its FMA peak 230). */
#define GT_NAME gather_8x32
#define GT_TGT static TGT
#define GT_ROWS 8
#define GT_COLS 32
#define GT_AVX512 1
#include "gather_tile.h"
#undef GT_NAME
#undef GT_TGT
#undef GT_ROWS
#define GT_NAME gather_6x16
#define GT_TGT static TGT
#define GT_ROWS 6
#define GT_COLS 16
#include "gather_tile.h"

/* conv1's shape (kernel 8, stride 4) in the two tiles below */
#define SR_ROWS 10
#define SR_K 8
#define SR_S 4

/* C rows 0..rows-1 (16 columns) (+)= acc */
static inline TGT void store_rows(float *c, int ldc, const __m512 *acc, int rows, int accumulate)
{
    for (int r = 0; r < rows; r++) {
        float *cv = c + (long)r * ldc;
        __m512 t = acc[r];
        if (accumulate)
            t = _mm512_add_ps(_mm512_loadu_ps(cv), t);
        _mm512_storeu_ps(cv, t);
    }
}

/* A convolution's forward, its tile's rows SR_ROWS positions SR_S pixels apart (neighbours
 * in an output row) and its depths in runs of SR_K consecutive pixels (kernel rows): pixel u
 * of a run is A[r][kj] for every r with u = SR_S r + kj, with kernel 8 and stride 4 two rows
 * of the tile. So each pixel is broadcast once for both (the 6 x 16 tile broadcasts it
 * twice), the run's SR_K B vectors stay in registers, and each row's chain still takes its
 * depths in order (kj rises with u): the same bits as gather_6x16 for any offsets that pass
 * gather_16's checks. 16 columns. */
static TGT void gather_strided_16(float *c, int ldc, const float *a, int ri0, const int *pi,
                                  int k, const float *b, int ldb, int accumulate)
{
    __m512 acc[SR_ROWS];
    for (int r = 0; r < SR_ROWS; r++)
        acc[r] = _mm512_setzero_ps();
    for (int p0 = 0; p0 < k; p0 += SR_K) {
        const float *xr = a + ri0 + pi[p0];
        __m512 bv[SR_K];
#pragma GCC unroll 16
        for (int kj = 0; kj < SR_K; kj++)
            bv[kj] = _mm512_loadu_ps(b + (long)(p0 + kj) * ldb);
#pragma GCC unroll 64
        for (int u = 0; u < SR_S * (SR_ROWS - 1) + SR_K; u++) {
            const __m512 x = _mm512_set1_ps(xr[u]);
#pragma GCC unroll 16
            for (int r = 0; r < SR_ROWS; r++) /* unrolled: the rows that read pixel u */
                if (u - SR_S * r >= 0 && u - SR_S * r < SR_K)
                    acc[r] = _mm512_fmadd_ps(x, bv[u - SR_S * r], acc[r]);
        }
    }
    store_rows(c, ldc, acc, SR_ROWS, accumulate);
}

/* 1 if the depths come in runs of SR_K consecutive pixels (pi rises by 1 inside each) */
static int strided_depths(const int *pi, int k)
{
    if (k % SR_K)
        return 0;
    for (int p = 0; p < k; p++)
        if (p % SR_K && pi[p] != pi[p - 1] + 1)
            return 0;
    return 1;
}

/* The same convolution's weight gradient, the roles swapped: the tile's SR_K rows one kernel
 * row's neighbouring pixels (ri rising by 1), the depths its output positions. When depth p
 * is the one before moved along an output row (pi up by SR_S), rows 0..SR_S-1 read what rows
 * SR_S..SR_K-1 read at p - 1: those broadcasts move down (register moves) and only SR_S are
 * new; elsewhere (a new output row, any other pi) all SR_K are read again. Each row's chain
 * takes the depths in order: the same bits as gather_6x16, for any pi. 16 columns. */
static TGT void gather_rows_16(float *c, int ldc, const float *a, int ri0, const int *pi, int k,
                               const float *b, int ldb, int accumulate)
{
    const float *x = a + ri0;
    __m512 acc[SR_K], w[SR_K];
    for (int r = 0; r < SR_K; r++)
        acc[r] = _mm512_setzero_ps(), w[r] = acc[r];
    for (int p = 0; p < k; p++) {
        const float *xp = x + pi[p];
        if (p > 0 && pi[p] == pi[p - 1] + SR_S) {
#pragma GCC unroll 16
            for (int r = 0; r < SR_K - SR_S; r++)
                w[r] = w[r + SR_S];
#pragma GCC unroll 16
            for (int r = SR_K - SR_S; r < SR_K; r++)
                w[r] = _mm512_set1_ps(xp[r]);
        } else {
#pragma GCC unroll 16
            for (int r = 0; r < SR_K; r++)
                w[r] = _mm512_set1_ps(xp[r]);
        }
        const __m512 bv = _mm512_loadu_ps(b + (long)p * ldb);
#pragma GCC unroll 16
        for (int r = 0; r < SR_K; r++)
            acc[r] = _mm512_fmadd_ps(w[r], bv, acc[r]);
    }
    store_rows(c, ldc, acc, SR_K, accumulate);
}

/* 16 columns, rows i0..i1-1: where the depths are whole kernel rows, the strided tile on
 * SR_ROWS neighbours of an output row; else the weight gradient's tile on SR_K neighbouring
 * pixels; else (and for the rows left) gather_6x16. The hint's lines spread over the tiles. */
static TGT void gather_16(float *c, int ldc, const float *a, const int *ri, int i0, int i1,
                          const int *pi, int k, const float *b, int ldb, int accumulate,
                          const float *next, long next_floats)
{
    const int fwd = strided_depths(pi, k), step = fwd ? SR_S : 1, tr = fwd ? SR_ROWS : SR_K;
    const long lines = (next_floats + 15) / 16, tiles = (i1 - i0 + tr - 1) / tr;
    const long per_tile = next ? (lines + tiles - 1) / tiles : 0;
    long line = 0;
    for (int i = i0; i < i1; i += tr) {
        for (long e = line + per_tile < lines ? line + per_tile : lines; line < e; line++)
            _mm_prefetch((const char *)(next + 16 * line), _MM_HINT_T1);
        const int rows = i1 - i < tr ? i1 - i : tr;
        int fits = rows == tr;
        for (int r = 1; r < rows && fits; r++)
            fits = ri[i + r] == ri[i] + step * r;
        if (fits && fwd)
            gather_strided_16(c + (long)i * ldc, ldc, a, ri[i], pi, k, b, ldb, accumulate);
        else if (fits)
            gather_rows_16(c + (long)i * ldc, ldc, a, ri[i], pi, k, b, ldb, accumulate);
        else
            gather_6x16(c, ldc, a, ri, i, i + rows, pi, k, b, ldb, 16, accumulate, NULL, 0);
    }
}

TGT void tq_gemm_gather_avx512(float *c, int ldc, const float *a, const int *ri, int i0, int i1,
                               const int *pi, int k, const float *b, int ldb, int n,
                               int accumulate, const float *next, long next_floats)
{
    const int n32 = n / 32 * 32;
    if (n32 > 0)
        gather_8x32(c, ldc, a, ri, i0, i1, pi, k, b, ldb, n32, accumulate, next, next_floats);
    if (n32 < n) /* the hint goes with the first product only */
        gather_16(c + n32, ldc, a, ri, i0, i1, pi, k, b + n32, ldb, accumulate,
                  n32 > 0 ? NULL : next, n32 > 0 ? 0 : next_floats);
}
#else
typedef int tq_gemm_avx512_unused; /* not an x86-64 GCC build: no kernels here */
#endif
