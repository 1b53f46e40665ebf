/* tinyq — fx GEMM: fx16 operands, exact int64 results (nn_fx.h). Integer only. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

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

/* ---- int32 blocks -------------------------------------------------------------------------
 * Every product of fx16 operands is below 2^30 in magnitude, but a sum of them is formed in
 * int32 only as long as a bound proves it cannot overflow: with P = max|A| * max|B| over the
 * operands of the call (scanned first, O(mk + kn) next to the O(mnk) products), any L <=
 * floor((2^31 - 1) / P) products sum to at most L P <= 2^31 - 1 in magnitude. Blocks of L
 * products are summed in int32 (no check per element; gcc vectorizes them, pmaddwd on x86)
 * and each block total is added to the int64 result. Integer sums that never overflow are
 * exact in any order, so the results are the reference's bits (tested). Full-range operands
 * (P close to 2^30) give L = 2, the pairs of the plain loop; the network's parameters (max
 * |q| < 2^14) against 15-bit activations give L >= 4, observations (<= 2^14) L >= 8. */

#define ROW_CHUNK 512 /* int32 scratch of the row updates, on the stack */

static int32_t maxabs_strided(const int16_t *x, int rows, int cols, int ld)
{
    int32_t m = 0;
    for (int r = 0; r < rows; r++)
        for (int c = 0; c < cols; c++) {
            int32_t v = x[(size_t)r * ld + c];
            v = v < 0 ? -v : v;
            m = v > m ? v : m;
        }
    return m;
}

/* products per int32 block for operand bounds ma, mb (>= 1; 2 or more for fx16) */
static int block_len(int32_t ma, int32_t mb, int k)
{
    int64_t p = (int64_t)ma * mb;
    int64_t l = p > 0 ? (int64_t)0x7fffffff / p : k;
    return l > k ? (k > 0 ? k : 1) : (int)l;
}

/* sum_p x[p] y[p] over contiguous rows, in int32 blocks of L products */
static int64_t dot16(const int16_t *x, const int16_t *y, int k, int L)
{
    int64_t s = 0;
    for (int p0 = 0; p0 < k; p0 += L) {
        const int p1 = p0 + L < k ? p0 + L : k;
        int32_t t = 0;
        for (int p = p0; p < p1; p++)
            t += (int32_t)x[p] * y[p];
        s += t;
    }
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
    const int32_t ma = ta ? maxabs_strided(a, k, m, lda) : maxabs_strided(a, m, k, lda);
    const int32_t mb = tb ? maxabs_strided(b, n, k, ldb) : maxabs_strided(b, k, n, ldb);
    const int L = block_len(ma, mb, k);
    if (tb && !ta) {
        /* both rows contiguous along k: dot products */
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++)
                c[(size_t)i * ldc + j] += dot16(a + (size_t)i * lda, b + (size_t)j * ldb, k, L);
        return;
    }
    if (!tb) {
        /* c[i, j0:j1] += sum over a block of p of a[i, p] * b[p, j0:j1]: contiguous rows of B,
         * the block's sums in int32 scratch, then added to C */
        int32_t t[ROW_CHUNK];
        for (int i = 0; i < m; i++) {
            int64_t *ci = c + (size_t)i * ldc;
            for (int j0 = 0; j0 < n; j0 += ROW_CHUNK) {
                const int nj = n - j0 < ROW_CHUNK ? n - j0 : ROW_CHUNK;
                for (int p0 = 0; p0 < k; p0 += L) {
                    const int p1 = p0 + L < k ? p0 + L : k;
                    int any = 0;
                    for (int p = p0; p < p1; p++) {
                        const int32_t av = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                        if (av == 0)
                            continue; /* exact: skipping zero terms changes nothing */
                        const int16_t *bp = b + (size_t)p * ldb + j0;
                        if (!any) {
                            for (int j = 0; j < nj; j++)
                                t[j] = av * bp[j];
                            any = 1;
                        } else {
                            for (int j = 0; j < nj; j++)
                                t[j] += av * bp[j];
                        }
                    }
                    if (any)
                        for (int j = 0; j < nj; j++)
                            ci[j0 + j] += t[j];
                }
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
