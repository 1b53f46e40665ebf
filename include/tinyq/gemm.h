/* tinyq — general matrix multiply, the workhorse of convolution (eq. 27) and dense layers.
 *
 *   C (m, n) = op(A) (m, k) * op(B) (k, n)        [+ C when TQ_GEMM_ACCUMULATE]
 *
 * Row-major storage with leading dimensions (row strides, in elements), as in BLAS:
 *   op(A) = A   when A is stored (m, k) with row stride lda >= k,
 *   op(A) = A^T when TQ_GEMM_TRANS_A and A is stored (k, m) with row stride lda >= m;
 * likewise B, stored (k, n) or, with TQ_GEMM_TRANS_B, (n, k). C is (m, n) with row stride
 * ldc >= n. A and B are only read, so their rows may overlap (a smaller lda or ldb: the
 * convolution's backward reads overlapping windows of an image as B this way); C's may not.
 * The transposes exist because backward needs them: dW = dY X^T, dX = W^T dY.
 *
 * Two implementations with the same contract:
 *   tq_gemm_ref_f32  triple loop, the clear reference;
 *   tq_gemm_f32      cache-blocked and register-blocked (panels packed into caller scratch,
 *                    a 4x12 micro-kernel in 128-bit GCC generic vectors, or plain C with
 *                    TQ_GEMM_PORTABLE: the same bits); tested against the reference;
 *   tq_gemm_ex_f32   either that or FMA kernels (AVX2, AVX-512) chosen at run time, threads.
 * Accumulation order differs between the two, so results agree to rounding, not bit-exactly.
 * Future type variants (_fx, _s8) get their own names and files. */
#ifndef TINYQ_GEMM_H
#define TINYQ_GEMM_H

#include <stddef.h>

#include "tinyq/exec.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_GEMM_TRANS_A 1u    /* A is stored (k, m) */
#define TQ_GEMM_TRANS_B 2u    /* B is stored (n, k) */
#define TQ_GEMM_ACCUMULATE 4u /* C += op(A) op(B) instead of C = op(A) op(B) */
#define TQ_GEMM_B_PACKED 8u   /* b is op(B) already in the packed layout below; ldb unused */
#define TQ_GEMM_B_DIRECT 16u  /* read B (not transposed) in place instead of packing it, but
                                 for a partial last panel: for a small, cache-resident B,
                                 e.g. shifted views of an image; ignored with TRANS_B */
#define TQ_GEMM_A_PACKED 32u  /* a is op(A) already in the packed-A layout below; lda and
                                 TRANS_A unused: for an A shared by many products */
#define TQ_GEMM_A_DIRECT 64u  /* fast kernels: read A (not transposed) in place, row by row,
                                 instead of packing it: for a large A used once (a dense
                                 layer's weights); the same bits; ignored with TRANS_A or
                                 A_PACKED and by the reference kernels */

/* Packed layout of op(B) (k, n): column panels of TQ_GEMM_NR columns, the last one padded
 * with zeros; panel q holds rows 0..k-1 of its columns, TQ_GEMM_NR floats per row, and
 * starts at float q * k * TQ_GEMM_NR. Producers that can write this layout directly (the
 * convolution's im2col) save the GEMM a copy. */
#define TQ_GEMM_NR 12

/* Packed layout of op(A) (m, k): row panels of TQ_GEMM_MR rows, the last one padded with
 * zeros; panel q holds depths 0..k-1 of its rows, TQ_GEMM_MR floats per depth, and starts at
 * float q * k * TQ_GEMM_MR. */
#define TQ_GEMM_MR 4

/* Floats of a packed op(A) with m rows and depth k (room for the panels of any kernel
 * family: m rounded up to a multiple of 8). */
size_t tq_gemm_packed_a_size_f32(int m, int k);

/* Packs op(A) (A stored (m, k), or with TQ_GEMM_TRANS_A (k, m)) into the layout above
 * (the reference kernels'; tq_gemm_pack_a_ex_f32 packs for an execution context). */
void tq_gemm_pack_a_f32(float *ap,      /* (tq_gemm_packed_a_size_f32(m, k)) */
                        const float *a, /* (m, lda) or with TRANS_A (k, lda) */
                        int m, int k, int lda, unsigned flags);

/* The packed op(A) for the kernels of ex (exec.h): the layout above with NULL or ref
 * kernels, panels of the fast kernels' height otherwise. An A given to tq_gemm_ex_f32 with
 * TQ_GEMM_A_PACKED must have been packed by this with an ex of the same kernels and ISA. */
void tq_gemm_pack_a_ex_f32(float *ap,      /* (tq_gemm_packed_a_size_f32(m, k)) */
                           const float *a, /* (m, lda) or with TRANS_A (k, lda) */
                           int m, int k, int lda, unsigned flags, const tq_exec *ex);

/* Floats of a packed op(B) with n columns and depth k. */
size_t tq_gemm_packed_b_size_f32(int n, int k);

/* Packs op(B) (B stored (k, n), or with TQ_GEMM_TRANS_B (n, k)) into the layout above. */
void tq_gemm_pack_b_f32(float *bp,      /* (tq_gemm_packed_b_size_f32(n, k)) */
                        const float *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                        int n, int k, int ldb, unsigned flags);

/* Floats of scratch tq_gemm_f32 needs for these dimensions (0 when none is needed). Never
 * more than tq_gemm_scratch_max_f32(). Less with TQ_GEMM_B_PACKED (only A is packed) and
 * TQ_GEMM_A_PACKED (only B).
 * Products with m < 4, B transposed and A not (a
 * batch-1 dense layer) run as dot products and need none. */
size_t tq_gemm_scratch_size_f32(int m, int n, int k, unsigned flags);
/* Upper bound of tq_gemm_scratch_size_f32 over all dimensions (the blocking sizes). */
size_t tq_gemm_scratch_max_f32(void);

/* Blocked GEMM. scratch: tq_gemm_scratch_size_f32(m, n, k, flags) floats, any alignment; may be NULL
 * when that size is 0. C must not overlap A, B or scratch. m, n >= 1, k >= 0. */
void tq_gemm_f32(float *c,       /* (m, ldc) */
                 float *scratch, /* (tq_gemm_scratch_size_f32(m, n, k, flags)) */
                 const float *a, /* (m, lda) or with TRANS_A (k, lda) */
                 const float *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                 int m, int n, int k, int lda, int ldb, int ldc, unsigned flags);

/* The same product with the kernels and threads of an execution context (exec.h): ex NULL
 * or ref kernels = tq_gemm_f32; fast kernels = FMA tiles of the CPU's instruction set, split
 * into ex->threads tasks. Same scratch (tq_gemm_scratch_size_f32 covers both). Agrees with
 * tq_gemm_f32 to rounding; identical bits for any thread count and for AVX2 and AVX-512. */
void tq_gemm_ex_f32(float *c,       /* (m, ldc) */
                    float *scratch, /* (tq_gemm_scratch_size_f32(m, n, k, flags)) */
                    const float *a, /* (m, lda) or with TRANS_A (k, lda) */
                    const float *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                    int m, int n, int k, int lda, int ldb, int ldc, unsigned flags,
                    const tq_exec *ex);

/* Depth block of the fast kernels: each element of C is a chain of FMAs over each block of
 * this many depths, added to C block by block (with B transposed and A not: a dot product
 * in 16 lanes, reduced lane[l] += lane[l + w] for w = 8, 4, 2, 1). tests/test_gemm.c checks
 * the kernels bit for bit against that description in scalar fmaf. */
#define TQ_GEMM_FAST_KC 128

/* 1 when ex selects fast kernels this CPU (and build) runs, else 0: then tq_gemm_ex_f32 is
 * tq_gemm_f32 and tq_gemm_pack_a_ex_f32 packs the reference layout. */
int tq_gemm_fast_ex(const tq_exec *ex);

/* Sum of shifted products, the fast kernels' convolution by taps:
 *   C (m, n) (+)= sum over t < taps of A_t B_t
 * A_t = columns t*k .. t*k+k-1 of A (m, taps*k), given packed by tq_gemm_pack_a_ex_f32 with
 * the same ex; B_t row-major (k, ldb) at b + off[t] (shifted views of one image, overlapping
 * freely). Each element is one fmaf chain over t and then p in order, no depth blocks (the
 * same bits for AVX2, AVX-512 and any thread count). TQ_GEMM_ACCUMULATE is the only flag.
 * Only for an ex with tq_gemm_fast_ex(ex) (TQ_ASSERT); without fast kernels a caller runs
 * the taps as separate tq_gemm_ex_f32 products. */
void tq_gemm_taps_ex_f32(float *c,        /* (m, ldc) */
                        const float *ap, /* (tq_gemm_packed_a_size_f32(m, taps * k)) */
                        const float *b,  /* (max(off) + k * ldb) */
                        const int *off,  /* (taps) */
                        int taps, int m, int n, int k, int ldb, int ldc, unsigned flags,
                        const tq_exec *ex);

/* Product with A gathered, the fast kernels' convolution without im2col or rearranged copies:
 *   C (m, n) (+)= A B,   A[i][p] = a[ri[i] + pi[p]]
 * (a convolution's patches read where they lie: ri the patch origins and pi the offsets inside
 * a patch for its output; the other way round for its weight gradient). B row-major (k, ldb);
 * n a multiple of 16. Each element is one fmaf chain over p in order, no depth blocks; the
 * same bits for AVX2, AVX-512 and any thread count (threads split the rows).
 * TQ_GEMM_ACCUMULATE is the only flag. next (next_floats floats, or NULL): what the caller
 * reads after this product (the next sample's image), fetched into cache meanwhile, a hint
 * that changes no result. Only for an ex with tq_gemm_fast_ex(ex) (TQ_ASSERT). */
void tq_gemm_gather_ex_f32(float *c,       /* (m, ldc) */
                           const float *a, /* (max(ri) + max(pi) + 1) */
                           const int *ri,  /* (m) */
                           const int *pi,  /* (k) */
                           const float *b, /* (k, ldb) */
                           int m, int n, int k, int ldb, int ldc, unsigned flags,
                           const float *next, size_t next_floats, const tq_exec *ex);

/* Reference GEMM: same contract, no scratch. */
void tq_gemm_ref_f32(float *c,       /* (m, ldc) */
                     const float *a, /* (m, lda) or with TRANS_A (k, lda) */
                     const float *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                     int m, int n, int k, int lda, int ldb, int ldc, unsigned flags);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_GEMM_H */
