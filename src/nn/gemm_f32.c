/* tinyq — float32 GEMM: reference triple loop and a cache/register-blocked version.
 *
 * Blocked version (Goto/BLIS structure): for each NC-column block of B and KC-deep slice,
 * B is packed into NR-wide column panels (k-major); for each MC-row block of A, A is packed
 * into MR-tall row panels (k-major). The micro-kernel keeps an MR x NR tile of C in a local
 * array, which GCC keeps in vector registers; per k it does one broadcast per row and NR/4
 * vector loads of B. Transposes are absorbed by the packing, so one kernel serves all four
 * cases. Edge tiles are zero-padded in the panels and only the valid part is written. */
#include "tinyq/gemm.h"

#include <string.h>

#include "tinyq/config.h"

#include "gemm_fast.h"
#include "vec4.h"

/* TQ_GEMM_PORTABLE builds the plain-C kernels instead of the GCC generic-vector ones (what a
 * compiler without vector extensions gets); `make test` builds and tests it once */
#if defined(__GNUC__) && !defined(TQ_GEMM_PORTABLE)
#define GEMM_VECTORS 1
#endif

#define MR TQ_GEMM_MR /* micro_kernel is written out for 4 rows of 3 x 4 floats */
#define NR TQ_GEMM_NR
#define KC 256
#define MC 128
#define NC 504 /* a multiple of NR: pre-packed panels are indexed across NC blocks */
typedef char gemm_nc_is_panel_multiple[(NC % NR == 0 && MC % MR == 0) ? 1 : -1];
/* micro_kernel names its 4 x 3 accumulators: another tile size needs a new kernel */
typedef char gemm_tile_is_4x12[(MR == 4 && NR == 12) ? 1 : -1];

static int imin(int a, int b) { return a < b ? a : b; }
static int round_up(int x, int r) { return (x + r - 1) / r * r; }

/* small m with B^T: dot products of contiguous rows, no packing (batch-1 dense layer) */
#define DOT_MAX_M 3
static int use_dot_path(int m, unsigned flags)
{
    return m <= DOT_MAX_M && !(flags & (TQ_GEMM_TRANS_A | TQ_GEMM_A_PACKED)) &&
           (flags & TQ_GEMM_TRANS_B);
}

static size_t ref_scratch_size(int m, int n, int k, unsigned flags)
{
    if ((use_dot_path(m, flags) && !(flags & (TQ_GEMM_B_PACKED | TQ_GEMM_B_DIRECT))) || k <= 0)
        return 0;
    size_t kc = (size_t)imin(k, KC);
    size_t nc = (flags & TQ_GEMM_B_PACKED) ? 0 : (size_t)round_up(imin(n, NC), NR);
    if ((flags & TQ_GEMM_B_DIRECT) && !(flags & (TQ_GEMM_B_PACKED | TQ_GEMM_TRANS_B)))
        nc = NR; /* only a partial last panel is packed */
    size_t mc = (flags & TQ_GEMM_A_PACKED) ? 0 : (size_t)round_up(imin(m, MC), MR);
    return kc * (nc + mc);
}

size_t tq_gemm_scratch_size_f32(int m, int n, int k, unsigned flags)
{
    /* enough for either kernel family (tq_gemm_ex_f32) */
    size_t r = ref_scratch_size(m, n, k, flags), f = tq_gemm_fast_scratch_size_f32(m, k, flags);
    return r > f ? r : f;
}

size_t tq_gemm_packed_a_size_f32(int m, int k)
{
    /* room for the panels of either kernel family (TQ_FAST_MR_MAX >= MR rows) */
    return (size_t)round_up(m, TQ_FAST_MR_MAX) * (size_t)k;
}

size_t tq_gemm_packed_b_size_f32(int n, int k)
{
    return (size_t)round_up(n, NR) * (size_t)k;
}

size_t tq_gemm_scratch_max_f32(void)
{
    /* the fast path's largest block (gemm_fast_f32.c: 128 x 128) is smaller */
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
        if (mr == MR) { /* full panel: MR fixed, no bounds tests in the loop */
            const size_t r0 = (size_t)(i0 + ir);
            if (ta) {
                const float *src = a + (size_t)p0 * lda + r0;
                for (int p = 0; p < kc; p++, src += lda, ap += MR)
                    for (int i = 0; i < MR; i++)
                        ap[i] = src[i];
            } else {
                const float *src = a + r0 * lda + p0;
                for (int p = 0; p < kc; p++, ap += MR)
                    for (int i = 0; i < MR; i++)
                        ap[i] = src[(size_t)i * lda + p];
            }
            continue;
        }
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
        if (tb) {
            int j_done = 0;
#ifdef GEMM_VECTORS
            /* 4 stored rows x 4 depths at a time, transposed in registers */
            if (nr == NR) {
                const int kc4 = kc / 4 * 4;
                for (int j = 0; j < NR; j += 4) {
                    const float *s0 = b + (size_t)(j0 + jr + j) * ldb + p0;
                    for (int p = 0; p < kc4; p += 4)
                        tq_transpose4(bp + (size_t)p * NR + j, NR, s0 + p, (size_t)ldb);
                    for (int p = kc4; p < kc; p++)
                        for (int jj = 0; jj < 4; jj++)
                            bp[(size_t)p * NR + j + jj] = s0[(size_t)jj * ldb + p];
                }
                j_done = NR;
            }
#endif
            /* one stored row (a column of op(B)) at a time: contiguous reads */
            for (int j = j_done; j < nr; j++) {
                const float *src = b + (size_t)(j0 + jr + j) * ldb + p0;
                for (int p = 0; p < kc; p++)
                    bp[(size_t)p * NR + j] = src[p];
            }
            for (int p = 0; p < kc; p++)
                for (int j = nr; j < NR; j++)
                    bp[(size_t)p * NR + j] = 0.0f;
            bp += (size_t)kc * NR;
            continue;
        }
        for (int p = 0; p < kc; p++) {
            for (int j = 0; j < nr; j++)
                bp[j] = b[(size_t)(p0 + p) * ldb + (size_t)(j0 + jr + j)];
            for (int j = nr; j < NR; j++)
                bp[j] = 0.0f;
            bp += NR;
        }
    }
}

void tq_gemm_pack_a_f32(float *ap, const float *a, int m, int k, int lda, unsigned flags)
{
    TQ_ASSERT(ap && a && m >= 1 && k >= 1);
    /* panel q of the whole matrix = panel q of a single block spanning all k depths */
    pack_a(ap, a, lda, (flags & TQ_GEMM_TRANS_A) != 0, 0, m, 0, k);
}

void tq_gemm_pack_b_f32(float *bp, const float *b, int n, int k, int ldb, unsigned flags)
{
    TQ_ASSERT(bp && b && n >= 1 && k >= 1);
    /* panel q of the whole matrix = panel q of a single block spanning all k rows */
    pack_b(bp, b, ldb, (flags & TQ_GEMM_TRANS_B) != 0, 0, k, 0, n);
}

/* Write an MR x NR tile (mr x nr of it valid) to C, adding to C when accumulating. */
static void store_tile(float *restrict c, int ldc, const float *restrict tile, int mr, int nr,
                       int accumulate)
{
    for (int i = 0; i < mr; i++) {
        float *ci = c + (size_t)i * ldc;
        const float *ti = tile + i * NR;
        if (accumulate)
            for (int j = 0; j < nr; j++)
                ci[j] += ti[j];
        else
            for (int j = 0; j < nr; j++)
                ci[j] = ti[j];
    }
}

#ifdef GEMM_VECTORS
/* C tile = / += Ap (kc, MR) * Bp (kc, NR), rows of Bp bstride floats apart (NR when packed,
 * ldb when read in place), with GCC's generic vectors (not intrinsics: the
 * same source compiles for any target; without SIMD GCC lowers it to scalar code). The twelve
 * accumulators are named variables so they stay in registers; plain arrays made GCC keep
 * them in memory or vectorise across p instead. Still mul then add, no FMA contraction.
 * 128-bit vectors, not 256: on the benchmark host (AMD EPYC, 128-bit FP datapath, 256-bit ops
 * split in two) the 4x12 tile of 4-float vectors ran ~10% faster than a 4x24 tile of 8-float
 * ones (fewer uops per load, no spilled B vector), and it pads the network's shapes less. */
typedef float tq_v4f __attribute__((vector_size(16)));

static void micro_kernel(float *restrict c, int ldc, const float *restrict ap,
                         const float *restrict bp, int bstride, int kc, int mr, int nr,
                         int accumulate)
{
    tq_v4f c00 = {0}, c01 = {0}, c02 = {0}, c10 = {0}, c11 = {0}, c12 = {0}, c20 = {0},
           c21 = {0}, c22 = {0}, c30 = {0}, c31 = {0}, c32 = {0};
    for (int p = 0; p < kc; p++) {
        tq_v4f b0, b1, b2;
        memcpy(&b0, bp, sizeof b0);
        memcpy(&b1, bp + 4, sizeof b1);
        memcpy(&b2, bp + 8, sizeof b2);
        const float a0 = ap[0], a1 = ap[1], a2 = ap[2], a3 = ap[3];
        c00 += a0 * b0, c01 += a0 * b1, c02 += a0 * b2;
        c10 += a1 * b0, c11 += a1 * b1, c12 += a1 * b2;
        c20 += a2 * b0, c21 += a2 * b1, c22 += a2 * b2;
        c30 += a3 * b0, c31 += a3 * b1, c32 += a3 * b2;
        ap += MR;
        bp += bstride;
    }
    const tq_v4f acc[3 * MR] = {c00, c01, c02, c10, c11, c12, c20, c21, c22, c30, c31, c32};
    if (mr == MR && nr == NR) { /* full tile: straight from the registers */
        for (int i = 0; i < MR; i++)
            for (int v = 0; v < 3; v++) {
                float *cv = c + (size_t)i * ldc + 4 * v;
                tq_v4f t = acc[3 * i + v];
                if (accumulate) {
                    tq_v4f old;
                    memcpy(&old, cv, sizeof old);
                    t = old + t;
                }
                memcpy(cv, &t, sizeof t);
            }
        return;
    }
    float tile[MR * NR];
    memcpy(tile, acc, sizeof tile);
    store_tile(c, ldc, tile, mr, nr, accumulate);
}
#else
/* portable C version of the same tile product */
static void micro_kernel(float *restrict c, int ldc, const float *restrict ap,
                         const float *restrict bp, int bstride, int kc, int mr, int nr,
                         int accumulate)
{
    float tile[MR * NR];
    for (int i = 0; i < MR * NR; i++)
        tile[i] = 0.0f;
    for (int p = 0; p < kc; p++) {
        for (int i = 0; i < MR; i++)
            for (int j = 0; j < NR; j++)
                tile[i * NR + j] += ap[i] * bp[j];
        ap += MR;
        bp += bstride;
    }
    store_tile(c, ldc, tile, mr, nr, accumulate);
}
#endif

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
    if (use_dot_path(m, flags) && !(flags & (TQ_GEMM_B_PACKED | TQ_GEMM_B_DIRECT))) {
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++) {
                float s = dot_f32(a + (size_t)i * lda, b + (size_t)j * ldb, k);
                float *cij = &c[(size_t)i * ldc + j];
                *cij = accumulate ? *cij + s : s;
            }
        return;
    }
    const int prepacked = (flags & TQ_GEMM_B_PACKED) != 0;
    const int a_packed = (flags & TQ_GEMM_A_PACKED) != 0;
    TQ_ASSERT(scratch || (prepacked && a_packed));
    const int direct = (flags & TQ_GEMM_B_DIRECT) && !tb && !prepacked;
    float *bpack = scratch;
    float *apack = scratch + (size_t)imin(k, KC) * (prepacked ? 0 : direct ? NR
                                                         : round_up(imin(n, NC), NR));
    for (int jc = 0; jc < n; jc += NC) {
        int nc = imin(NC, n - jc);
        for (int pc = 0; pc < k; pc += KC) {
            int kc = imin(KC, k - pc);
            int acc = accumulate || pc > 0;
            const int nfull = nc / NR * NR;
            if (direct && nfull < nc) /* the partial last panel only */
                pack_b(bpack, b, ldb, 0, pc, kc, jc + nfull, nc - nfull);
            else if (!prepacked && !direct)
                pack_b(bpack, b, ldb, tb, pc, kc, jc, nc);
            for (int ic = 0; ic < m; ic += MC) {
                int mc = imin(MC, m - ic);
                /* panel ir of this block: packed here (kc deep), or in the caller's
                 * whole-matrix layout (k deep, from depth pc) */
                const float *ab = apack;
                size_t a_panel = (size_t)kc * MR;
                if (a_packed)
                    ab = a + (size_t)(ic / MR) * k * MR + (size_t)pc * MR,
                    a_panel = (size_t)k * MR;
                else
                    pack_a(apack, a, lda, ta, ic, mc, pc, kc);
                for (int jr = 0; jr < nc; jr += NR) {
                    const float *bp;
                    int bstride = NR;
                    if (prepacked)
                        bp = b + (size_t)((jc + jr) / NR) * k * NR + (size_t)pc * NR;
                    else if (direct && jr < nfull)
                        bp = b + (size_t)pc * ldb + jc + jr, bstride = ldb;
                    else
                        bp = bpack + (size_t)(direct ? 0 : jr) * kc;
                    for (int ir = 0; ir < mc; ir += MR)
                        micro_kernel(c + (size_t)(ic + ir) * ldc + jc + jr, ldc,
                                     ab + (size_t)(ir / MR) * a_panel, bp, bstride, kc,
                                     imin(MR, mc - ir), imin(NR, nc - jr), acc);
                }
            }
        }
    }
}
