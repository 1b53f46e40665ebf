/* tinyq — float32 GEMM: reference triple loop and a cache/register-blocked version.
 *
 * Blocked version (Goto/BLIS structure): for each NC-column block of B and KC-deep slice,
 * B is packed into NR-wide column panels (k-major); for each MC-row block of A, A is packed
 * into MR-tall row panels (k-major). The micro-kernel keeps an MR x NR tile of C in a local
 * array, which GCC keeps in vector registers; per k it does one broadcast per row and NR/8
 * vector loads of B. Transposes are absorbed by the packing, so one kernel serves all four
 * cases. Edge tiles are zero-padded in the panels and only the valid part is written. */
#include "tinyq/gemm.h"

#include "tinyq/config.h"

#define MR 4
#define NR 16
#define KC 256
#define MC 128
#define NC 2048

static int imin(int a, int b) { return a < b ? a : b; }
static int round_up(int x, int r) { return (x + r - 1) / r * r; }

/* small m with B^T: dot products of contiguous rows, no packing (batch-1 dense layer) */
static int use_dot_path(int m, unsigned flags)
{
    return m < MR && !(flags & TQ_GEMM_TRANS_A) && (flags & TQ_GEMM_TRANS_B);
}

size_t tq_gemm_scratch_size_f32(int m, int n, int k, unsigned flags)
{
    if (use_dot_path(m, flags) || k <= 0)
        return 0;
    size_t kc = (size_t)imin(k, KC);
    size_t nc = (size_t)round_up(imin(n, NC), NR);
    size_t mc = (size_t)round_up(imin(m, MC), MR);
    return kc * (nc + mc);
}

size_t tq_gemm_scratch_max_f32(void)
{
    return (size_t)KC * (NC + MC);
}

/* ---- reference ------------------------------------------------------------------------- */

void tq_gemm_ref_f32(float *c, const float *a, const float *b, int m, int n, int k, int lda,
                     int ldb, int ldc, unsigned flags)
{
    TQ_ASSERT(c && m >= 1 && n >= 1 && k >= 0 && ldc >= n);
    TQ_ASSERT(k == 0 || (a && b));
    int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            float s = 0.0f;
            for (int p = 0; p < k; p++) {
                float av = ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
                float bv = tb ? b[(size_t)j * ldb + p] : b[(size_t)p * ldb + j];
                s += av * bv;
            }
            float *cij = &c[(size_t)i * ldc + j];
            *cij = (flags & TQ_GEMM_ACCUMULATE) ? *cij + s : s;
        }
}

/* ---- blocked ---------------------------------------------------------------------------- */

/* rows i0..i0+mc, depth p0..p0+kc of op(A) into MR-row panels: ap[panel][p][MR] */
static void pack_a(float *restrict ap, const float *restrict a, int lda, int ta, int i0, int mc,
                   int p0, int kc)
{
    for (int ir = 0; ir < mc; ir += MR) {
        int mr = imin(MR, mc - ir);
        for (int p = 0; p < kc; p++) {
            for (int i = 0; i < mr; i++) {
                size_t row = (size_t)(i0 + ir + i), col = (size_t)(p0 + p);
                ap[i] = ta ? a[col * lda + row] : a[row * lda + col];
            }
            for (int i = mr; i < MR; i++)
                ap[i] = 0.0f;
            ap += MR;
        }
    }
}

/* depth p0..p0+kc, columns j0..j0+nc of op(B) into NR-column panels: bp[panel][p][NR] */
static void pack_b(float *restrict bp, const float *restrict b, int ldb, int tb, int p0, int kc,
                   int j0, int nc)
{
    for (int jr = 0; jr < nc; jr += NR) {
        int nr = imin(NR, nc - jr);
        if (!tb && nr == NR) {
            for (int p = 0; p < kc; p++) {
                const float *src = b + (size_t)(p0 + p) * ldb + j0 + jr;
                for (int j = 0; j < NR; j++)
                    bp[j] = src[j];
                bp += NR;
            }
            continue;
        }
        for (int p = 0; p < kc; p++) {
            for (int j = 0; j < nr; j++) {
                size_t row = (size_t)(p0 + p), col = (size_t)(j0 + jr + j);
                bp[j] = tb ? b[col * ldb + row] : b[row * ldb + col];
            }
            for (int j = nr; j < NR; j++)
                bp[j] = 0.0f;
            bp += NR;
        }
    }
}

/* C tile (mr x nr valid of MR x NR) = / += Ap (kc, MR) * Bp (kc, NR).
 * The loop vectoriser would vectorise across p (useless here); with it off for this function
 * the SLP vectoriser turns each unrolled row of the tile into NR/8 vector mul+add. */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-tree-loop-vectorize")))
#endif
static void micro_kernel(float *restrict c, int ldc, const float *restrict ap,
                         const float *restrict bp, int kc, int mr, int nr, int accumulate)
{
    float acc[MR][NR];
    for (int i = 0; i < MR; i++)
        for (int j = 0; j < NR; j++)
            acc[i][j] = 0.0f;
    for (int p = 0; p < kc; p++) {
        for (int i = 0; i < MR; i++) {
            float av = ap[i];
            for (int j = 0; j < NR; j++)
                acc[i][j] += av * bp[j];
        }
        ap += MR;
        bp += NR;
    }
    if (mr == MR && nr == NR) {
        for (int i = 0; i < MR; i++) {
            float *ci = c + (size_t)i * ldc;
            if (accumulate)
                for (int j = 0; j < NR; j++)
                    ci[j] += acc[i][j];
            else
                for (int j = 0; j < NR; j++)
                    ci[j] = acc[i][j];
        }
        return;
    }
    for (int i = 0; i < mr; i++) {
        float *ci = c + (size_t)i * ldc;
        for (int j = 0; j < nr; j++)
            ci[j] = accumulate ? ci[j] + acc[i][j] : acc[i][j];
    }
}

/* sum of a[i] * b[i] with 16 independent lanes (vectorisable without reassociation) */
static float dot_f32(const float *restrict a, const float *restrict b, int k)
{
    float lane[16];
    for (int l = 0; l < 16; l++)
        lane[l] = 0.0f;
    int p = 0;
    for (; p + 16 <= k; p += 16)
        for (int l = 0; l < 16; l++)
            lane[l] += a[p + l] * b[p + l];
    for (int l = 0; p < k; p++, l++)
        lane[l] += a[p] * b[p];
    for (int w = 8; w >= 1; w /= 2)
        for (int l = 0; l < w; l++)
            lane[l] += lane[l + w];
    return lane[0];
}

void tq_gemm_f32(float *c, float *scratch, const float *a, const float *b, int m, int n, int k,
                 int lda, int ldb, int ldc, unsigned flags)
{
    TQ_ASSERT(c && m >= 1 && n >= 1 && k >= 0 && ldc >= n);
    TQ_ASSERT(k == 0 || (a && b));
    int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    int accumulate = (flags & TQ_GEMM_ACCUMULATE) != 0;
    if (k == 0) {
        if (!accumulate)
            for (int i = 0; i < m; i++)
                for (int j = 0; j < n; j++)
                    c[(size_t)i * ldc + j] = 0.0f;
        return;
    }
    if (use_dot_path(m, flags)) {
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++) {
                float s = dot_f32(a + (size_t)i * lda, b + (size_t)j * ldb, k);
                float *cij = &c[(size_t)i * ldc + j];
                *cij = accumulate ? *cij + s : s;
            }
        return;
    }
    TQ_ASSERT(scratch);
    float *bpack = scratch;
    float *apack = scratch + (size_t)imin(k, KC) * round_up(imin(n, NC), NR);
    for (int jc = 0; jc < n; jc += NC) {
        int nc = imin(NC, n - jc);
        for (int pc = 0; pc < k; pc += KC) {
            int kc = imin(KC, k - pc);
            int acc = accumulate || pc > 0;
            pack_b(bpack, b, ldb, tb, pc, kc, jc, nc);
            for (int ic = 0; ic < m; ic += MC) {
                int mc = imin(MC, m - ic);
                pack_a(apack, a, lda, ta, ic, mc, pc, kc);
                for (int jr = 0; jr < nc; jr += NR) {
                    const float *bp = bpack + (size_t)jr * kc;
                    for (int ir = 0; ir < mc; ir += MR)
                        micro_kernel(c + (size_t)(ic + ir) * ldc + jc + jr, ldc,
                                     apack + (size_t)ir * kc, bp, kc, imin(MR, mc - ir),
                                     imin(NR, nc - jr), acc);
                }
            }
        }
    }
}
