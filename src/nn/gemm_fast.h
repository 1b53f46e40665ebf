/* tinyq — private: the fast GEMM kernels of each instruction set (gemm_avx512_f32.c,
 * gemm_avx2_f32.c) and the driver that calls them (gemm_fast_f32.c).
 *
 * Both kernels compute every element of C the same way, so they give identical bits:
 *   tile kernel   acc = 0; for p in the depth block: acc = fma(op(A)[i][p], B[p][j], acc);
 *                 C[i][j] = acc, or C[i][j] + acc when accumulating;
 *   dot kernel    16 lanes: lane[p % 16] = fma(A[i][p], B[j][p], lane[p % 16]) over p (the
 *                 missing lanes of the last group add fma(0, 0, .)), then the tree
 *                 lane[l] += lane[l + w] for w = 8, 4, 2, 1; C[i][j] = lane[0] (+ C[i][j]).
 *   gather kernel as the tile kernel, A[i][p] read at a[ri[i] + pi[p]], one chain over all k.
 * Only the tile shapes differ (AVX-512 8 x 48, AVX2 4 x 24; gathered: AVX-512 8 x 32 and
 * 6 x 16, AVX2 6 x 16). */
#ifndef TINYQ_GEMM_FAST_H
#define TINYQ_GEMM_FAST_H

#if defined(__x86_64__) && defined(__GNUC__) && !defined(TQ_NO_FAST_KERNELS)
#define TQ_HAVE_X86_KERNELS 1
#endif

/* rows of an A panel (packed (kc, MR) per panel, zero-padded) and columns of a tile */
#define TQ_AVX512_MR 8
#define TQ_AVX512_NR 48
#define TQ_AVX2_MR 4
#define TQ_AVX2_NR 24
#define TQ_AVX2_DIRECT_MR 12 /* rows per call of the AVX2 tiles when A is read in place */
#define TQ_FAST_MR_MAX 8

#include <stddef.h>

/* Floats of scratch tq_gemm_ex_f32's fast path needs (the packed A block); part of
 * tq_gemm_scratch_size_f32. */
size_t tq_gemm_fast_scratch_size_f32(int m, int k, unsigned flags);

#ifdef TQ_HAVE_X86_KERNELS
/* C (m, cols j0..j1-1) (+)= Ap * B: ap holds ceil(m / MR) panels of MR rows, apanel floats
 * apart, packed (nseg * kc, MR) each when ars == 0, else plain rows ars floats apart (A read
 * in place); B is nseg segments of kc rows, segment s row-major (kc, ldb) from b + off[s]
 * (off NULL: one segment at b), read in place from column 0 (the caller offsets b). One
 * fmaf chain per element over all segments and depths in order. */
void tq_gemm_tiles_avx512(float *c, int ldc, const float *ap, long apanel, int ars, int m,
                          const float *b, int ldb, int j0, int j1, int kc, const int *off,
                          int nseg, int accumulate);
void tq_gemm_tiles_avx2(float *c, int ldc, const float *ap, long apanel, int ars, int m,
                        const float *b, int ldb, int j0, int j1, int kc, const int *off,
                        int nseg, int accumulate);
/* C[i][j] (+)= dot(A row i, B row j) for i in i0..i1-1, j in j0..j1-1; A (i1, lda), B (j1, ldb)
 * row-major with depth k. */
void tq_gemm_dots_avx512(float *c, int ldc, const float *a, int lda, const float *b, int ldb,
                         int i0, int i1, int j0, int j1, int k, int accumulate);
void tq_gemm_dots_avx2(float *c, int ldc, const float *a, int lda, const float *b, int ldb,
                       int i0, int i1, int j0, int j1, int k, int accumulate);
/* C rows i0..i1-1, columns 0..n-1 (n a multiple of 16) (+)= sum over p < k of
 * a[ri[i] + pi[p]] * B[p][j], one fmaf chain per element (tq_gemm_gather_ex_f32; both from
 * gather_tile.h). next (next_floats, may be NULL): fetched into cache meanwhile. */
void tq_gemm_gather_avx512(float *c, int ldc, const float *a, const int *ri, int i0, int i1,
                           const int *pi, int k, const float *b, int ldb, int n, int accumulate,
                           const float *next, long next_floats);
void tq_gemm_gather_avx2(float *c, int ldc, const float *a, const int *ri, int i0, int i1,
                         const int *pi, int k, const float *b, int ldb, int n, int accumulate,
                         const float *next, long next_floats);
#endif

#endif /* TINYQ_GEMM_FAST_H */
