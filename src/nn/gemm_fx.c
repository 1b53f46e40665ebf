/* tinyq — fx GEMM: fx16 operands, exact int64 results (nn_fx.h). Integer only. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

#include "fx_fast.h"

static void check_args(const int64_t *c, const int16_t *a, const int16_t *b, int m, int n,
                       int k, int lda, int ldb, int ldc, unsigned flags)
{
    TQ_ASSERT(c && m >= 1 && n >= 1 && k >= 0 && (k == 0 || (a && b)));
    TQ_ASSERT(ldc >= n);
    TQ_ASSERT(lda >= ((flags & TQ_GEMM_TRANS_A) ? m : k));
    TQ_ASSERT(ldb >= ((flags & TQ_GEMM_TRANS_B) ? k : n));
    TQ_ASSERT(!(flags & (TQ_GEMM_A_PACKED | TQ_GEMM_B_PACKED)));
    (void)c, (void)a, (void)b, (void)m, (void)n, (void)k, (void)lda, (void)ldb, (void)ldc;
    (void)flags;
}

void tq_gemm_ref_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k,
                    int lda, int ldb, int ldc, unsigned flags)
{
    check_args(c, a, b, m, n, k, lda, ldb, ldc, flags);
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            int64_t s = 0;
            for (int p = 0; p < k; p++) {
                int32_t av = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                int32_t bv = tb ? b[(size_t)j * ldb + p] : b[(size_t)p * ldb + j];
                s += (int64_t)(av * bv);
            }
            int64_t *cij = c + (size_t)i * ldc + j;
            *cij = (flags & TQ_GEMM_ACCUMULATE) ? *cij + s : s;
        }
}

/* sum_p x[p] y[p] over contiguous rows. Products pairwise in int32 first: |a b + c d| <=
 * 2 * 32767^2 < 2^31 for the symmetric fx16 range (never -32768), so the pair cannot
 * overflow (x86's pmaddwd does exactly this); the pairs add up in int64. */
static int64_t dot16(const int16_t *x, const int16_t *y, int k)
{
    int64_t s = 0;
    int p = 0;
    for (; p + 1 < k; p += 2)
        s += (int32_t)x[p] * y[p] + (int32_t)x[p + 1] * y[p + 1];
    if (p < k)
        s += (int32_t)x[p] * y[p];
    return s;
}

void tq_gemm_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k, int lda,
                int ldb, int ldc, unsigned flags)
{
    check_args(c, a, b, m, n, k, lda, ldb, ldc, flags);
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    if (!(flags & TQ_GEMM_ACCUMULATE))
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++)
                c[(size_t)i * ldc + j] = 0;
    if (k == 0)
        return;
    if (tb && !ta) {
        /* both rows contiguous along k: dot products */
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++)
                c[(size_t)i * ldc + j] += dot16(a + (size_t)i * lda, b + (size_t)j * ldb, k);
        return;
    }
    if (!tb) {
        /* c[i, :] += a[i, p] * b[p, :]: contiguous rows of B and C */
        for (int i = 0; i < m; i++) {
            int64_t *ci = c + (size_t)i * ldc;
            int p = 0;
            for (; p + 3 < k; p += 4) { /* four rows of B per pass over C: two int32 pairs */
                const int32_t a0 = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                const int32_t a1 = ta ? a[(size_t)(p + 1) * lda + i] : a[(size_t)i * lda + p + 1];
                const int32_t a2 = ta ? a[(size_t)(p + 2) * lda + i] : a[(size_t)i * lda + p + 2];
                const int32_t a3 = ta ? a[(size_t)(p + 3) * lda + i] : a[(size_t)i * lda + p + 3];
                if ((a0 | a1 | a2 | a3) == 0)
                    continue;
                const int16_t *b0 = b + (size_t)p * ldb, *b1 = b0 + ldb, *b2 = b1 + ldb,
                              *b3 = b2 + ldb;
                for (int j = 0; j < n; j++)
                    ci[j] += (int64_t)(a0 * b0[j] + a1 * b1[j]) +
                             (int64_t)(a2 * b2[j] + a3 * b3[j]);
            }
            for (; p + 1 < k; p += 2) { /* two rows of B at a time, pairs in int32 as dot16 */
                const int32_t a0 = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                const int32_t a1 = ta ? a[(size_t)(p + 1) * lda + i] : a[(size_t)i * lda + p + 1];
                if ((a0 | a1) == 0)
                    continue; /* exact: skipping zero terms changes nothing */
                const int16_t *b0 = b + (size_t)p * ldb, *b1 = b0 + ldb;
                for (int j = 0; j < n; j++)
                    ci[j] += (int64_t)(a0 * b0[j] + a1 * b1[j]);
            }
            if (p < k) {
                const int32_t av = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                const int16_t *bp = b + (size_t)p * ldb;
                for (int j = 0; j < n; j++)
                    ci[j] += (int64_t)(av * bp[j]);
            }
        }
        return;
    }
    /* A and B both transposed (not used by the layers): strided dot products */
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            int64_t s = 0;
            for (int p = 0; p < k; p++)
                s += (int32_t)a[(size_t)p * lda + i] * b[(size_t)j * ldb + p];
            c[(size_t)i * ldc + j] += s;
        }
}

void tq_gemm_ex_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k, int lda,
                   int ldb, int ldc, unsigned flags, const tq_exec *ex)
{
#ifdef TQ_HAVE_X86_KERNELS
    const unsigned both = TQ_GEMM_TRANS_A | TQ_GEMM_TRANS_B;
    if (tq_fx_fast(ex) && (flags & both) != both) {
        check_args(c, a, b, m, n, k, lda, ldb, ldc, flags);
        tq_gemm_avx2_fx(c, a, b, m, n, k, lda, ldb, ldc, flags);
        return;
    }
#endif
    (void)ex;
    tq_gemm_fx(c, a, b, m, n, k, lda, ldb, ldc, flags);
}
