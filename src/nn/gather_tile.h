/* tinyq — private: the gathered-A tile of tq_gemm_gather_ex_f32, written once for every
 * vector width. The including file (gemm_avx2_f32.c, gemm_avx512_f32.c, test_gemm.c's
 * 12-row AVX2 check) includes <immintrin.h> and defines
 *   GT_NAME       the function's name
 *   GT_TGT        its target attribute (and linkage)
 *   GT_ROWS       rows per tile
 *   GT_COLS       columns per tile, 16 or 32 (n a multiple of it)
 *   GT_AVX2 or GT_AVX512   the vectors: 8 or 16 floats
 * Each element is one fmaf chain over the depths in order, whatever the width: the
 * instances give identical bits (gemm_fast.h). */

#if defined(GT_AVX512)
#define GT_V __m512
#define GT_W 16
#define GT_ZERO() _mm512_setzero_ps()
#define GT_LOAD(p) _mm512_loadu_ps(p)
#define GT_BCAST(x) _mm512_set1_ps(x)
#define GT_FMA(a, b, c) _mm512_fmadd_ps(a, b, c)
#define GT_ADD(a, b) _mm512_add_ps(a, b)
#define GT_STORE(p, v) _mm512_storeu_ps(p, v)
#elif defined(GT_AVX2)
#define GT_V __m256
#define GT_W 8
#define GT_ZERO() _mm256_setzero_ps()
#define GT_LOAD(p) _mm256_loadu_ps(p)
#define GT_BCAST(x) _mm256_set1_ps(x)
#define GT_FMA(a, b, c) _mm256_fmadd_ps(a, b, c)
#define GT_ADD(a, b) _mm256_add_ps(a, b)
#define GT_STORE(p, v) _mm256_storeu_ps(p, v)
#else
#error "gather_tile.h: define GT_AVX2 or GT_AVX512"
#endif
#define GT_NV (GT_COLS / GT_W) /* vectors per tile row */

/* Rows i0..i1-1 of C, GT_ROWS at a time, columns GT_COLS at a time (n >= GT_COLS); A[i][p]
 * = a[ri[i] + pi[p]] broadcast from each row's base plus the depth's offset, once for the
 * tile row's GT_NV vectors. An edge tile's missing rows repeat its first and are not stored.
 * Column tiles outermost: B's GT_COLS columns stay in L1 for all row tiles. next: a region the caller reads after this product (a hint; results
 * unchanged), a share of its cache lines fetched before each tile: the gathered reads are
 * scattered, so the hardware's stream prefetchers do not bring the next image in time. */
GT_TGT void GT_NAME(float *c, int ldc, const float *a, const int *ri, int i0, int i1,
                    const int *pi, int k, const float *b, int ldb, int n, int accumulate,
                    const float *next, long next_floats)
{
    const long tiles = (long)(i1 - i0 + GT_ROWS - 1) / GT_ROWS * (n / GT_COLS);
    const long lines = (next_floats + 15) / 16;
    const long per_tile = next ? (lines + tiles - 1) / tiles : 0;
    long line = 0;
    for (int j = 0; j < n; j += GT_COLS)
        for (int i = i0; i < i1; i += GT_ROWS) {
            for (long e = line + per_tile < lines ? line + per_tile : lines; line < e; line++)
                _mm_prefetch((const char *)(next + 16 * line), _MM_HINT_T1);
            const int mr = i1 - i < GT_ROWS ? i1 - i : GT_ROWS;
            const float *ar[GT_ROWS];
            for (int r = 0; r < GT_ROWS; r++)
                ar[r] = a + ri[i + (r < mr ? r : 0)];
            GT_V acc[GT_ROWS][GT_NV];
            for (int r = 0; r < GT_ROWS; r++)
                for (int v = 0; v < GT_NV; v++)
                    acc[r][v] = GT_ZERO();
            const float *bp = b + j;
            for (int p = 0; p < k; p++, bp += ldb) {
                const long q = pi[p];
                GT_V bv[GT_NV];
                for (int v = 0; v < GT_NV; v++)
                    bv[v] = GT_LOAD(bp + GT_W * v);
                for (int r = 0; r < GT_ROWS; r++) {
                    const GT_V x = GT_BCAST(ar[r][q]);
                    for (int v = 0; v < GT_NV; v++)
                        acc[r][v] = GT_FMA(x, bv[v], acc[r][v]);
                }
            }
            for (int r = 0; r < mr; r++)
                for (int v = 0; v < GT_NV; v++) {
                    float *cv = c + (long)(i + r) * ldc + j + GT_W * v;
                    GT_V t = acc[r][v];
                    if (accumulate)
                        t = GT_ADD(GT_LOAD(cv), t);
                    GT_STORE(cv, t);
                }
        }
}

#undef GT_V
#undef GT_NV
#undef GT_COLS
#undef GT_W
#undef GT_ZERO
#undef GT_LOAD
#undef GT_BCAST
#undef GT_FMA
#undef GT_ADD
#undef GT_STORE
