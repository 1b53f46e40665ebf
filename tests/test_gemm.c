/* tinyq tests — GEMM: the blocked kernel against the reference for all transposes, edge
 * tiles, leading dimensions, accumulation and sizes crossing every blocking boundary; the
 * reference against hand-computed products. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <math.h>
#include <string.h>
#include <cmocka.h>

#include "tinyq/exec.h"
#include "tinyq/gemm.h"
#include "util/skip.h"
#include "util/nn_check.h"
#include "util/tasks.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(TQ_NO_FAST_KERNELS)
/* The gathered tile's template at the AVX-512 32-column tile's 8 rows, in AVX2 operations
 * (4 vectors a row): that instance cannot run on an AVX2-only CPU, this checks its row and
 * column logic (edge tiles, the rows' bases, the vectors of a row) wherever AVX2 runs; only
 * the vector width differs. (Its 6 x 16 tile has the AVX2 instance's rows.) */
#include <immintrin.h>
#define GT_NAME gather8x32_avx2
#define GT_TGT static __attribute__((target("avx2,fma")))
#define GT_ROWS 8
#define GT_COLS 32
#define GT_AVX2 1
#include "../src/nn/gather_tile.h"
#define HAVE_GATHER8X32 1
#endif

/* 2x3 * 3x2 by hand, in all four storage combinations */
static void test_ref_small_by_hand(void **state)
{
    (void)state;
    const float a[6] = {1, 2, 3, 4, 5, 6};       /* (2,3) */
    const float at[6] = {1, 4, 2, 5, 3, 6};      /* same, stored (3,2) */
    const float b[6] = {7, 8, 9, 10, 11, 12};    /* (3,2) */
    const float bt[6] = {7, 9, 11, 8, 10, 12};   /* same, stored (2,3) */
    const float want[4] = {58, 64, 139, 154};
    float c[4];
    tq_gemm_ref_f32(c, a, b, 2, 2, 3, 3, 2, 2, 0);
    assert_memory_equal(c, want, sizeof want);
    tq_gemm_ref_f32(c, at, b, 2, 2, 3, 2, 2, 2, TQ_GEMM_TRANS_A);
    assert_memory_equal(c, want, sizeof want);
    tq_gemm_ref_f32(c, a, bt, 2, 2, 3, 3, 3, 2, TQ_GEMM_TRANS_B);
    assert_memory_equal(c, want, sizeof want);
    tq_gemm_ref_f32(c, at, bt, 2, 2, 3, 2, 3, 2, TQ_GEMM_TRANS_A | TQ_GEMM_TRANS_B);
    assert_memory_equal(c, want, sizeof want);
    tq_gemm_ref_f32(c, a, b, 2, 2, 3, 3, 2, 2, TQ_GEMM_ACCUMULATE);
    for (int i = 0; i < 4; i++)
        assert_true(c[i] == 2 * want[i]);
}

/* blocked vs reference on (m, n, k) with padding in every leading dimension */
static void check_case(int m, int n, int k, unsigned flags, tq_rng *r)
{
    int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    int lda = (ta ? m : k) + 3, ldb = (tb ? k : n) + 5, ldc = n + 2;
    size_t na = (size_t)(ta ? k : m) * lda, nb = (size_t)(tb ? n : k) * ldb;
    size_t nc = (size_t)m * ldc;
    float *a = malloc((na + 1) * sizeof *a), *b = malloc((nb + 1) * sizeof *b);
    float *c = malloc(nc * sizeof *c), *cref = malloc(nc * sizeof *c);
    size_t ns = tq_gemm_scratch_size_f32(m, n, k, flags);
    assert_true(ns <= tq_gemm_scratch_max_f32());
    float *s = malloc((ns + 1) * sizeof *s);
    assert_non_null(a && b && c && cref && s);
    tqt_fill_uniform(a, na, r, -1, 1);
    tqt_fill_uniform(b, nb, r, -1, 1);
    tqt_fill_uniform(c, nc, r, -1, 1);
    for (size_t i = 0; i < nc; i++)
        cref[i] = c[i];
    float *c2 = malloc(nc * sizeof *c2), *c0 = malloc(nc * sizeof *c0);
    assert_non_null(c2 && c0);
    for (size_t i = 0; i < nc; i++)
        c2[i] = c0[i] = c[i];
    tq_gemm_f32(c, ns ? s : NULL, a, b, m, n, k, lda, ldb, ldc, flags);
    tq_gemm_ref_f32(cref, a, b, m, n, k, lda, ldb, ldc, flags);
    if (k > 0) {
        /* pre-packed B: the same products in the same order, so the same bits */
        float *bp = malloc(tq_gemm_packed_b_size_f32(n, k) * sizeof *bp);
        unsigned pf = (flags & ~TQ_GEMM_TRANS_B) | TQ_GEMM_B_PACKED;
        size_t np = tq_gemm_scratch_size_f32(m, n, k, pf);
        float *s2 = malloc((np + 1) * sizeof *s2);
        assert_non_null(bp && s2);
        assert_true(np <= ns || (flags & TQ_GEMM_TRANS_B));
        tq_gemm_pack_b_f32(bp, b, n, k, ldb, flags & TQ_GEMM_TRANS_B);
        tq_gemm_f32(c2, s2, a, bp, m, n, k, lda, 0, ldc, pf);
        if (!(m <= 3 && (flags & TQ_GEMM_TRANS_B) && !(flags & TQ_GEMM_TRANS_A)))
            assert_memory_equal(c, c2, nc * sizeof *c);
        else /* the unpacked call took the dot-product path: rounding differs */
            assert_true(tqt_max_rel_err(c2, cref, nc, 1.0) <= 1e-5);
        /* B read in place: same bits again */
        unsigned df = flags | TQ_GEMM_B_DIRECT;
        size_t nd = tq_gemm_scratch_size_f32(m, n, k, df);
        float *s3 = malloc((nd + 1) * sizeof *s3);
        assert_non_null(s3);
        memcpy(c2, c0, nc * sizeof *c2);
        tq_gemm_f32(c2, s3, a, b, m, n, k, lda, ldb, ldc, df);
        if (!(m <= 3 && (flags & TQ_GEMM_TRANS_B) && !(flags & TQ_GEMM_TRANS_A)))
            assert_memory_equal(c, c2, nc * sizeof *c);
        else
            assert_true(tqt_max_rel_err(c2, cref, nc, 1.0) <= 1e-5);
        /* pre-packed A (with or without pre-packed B): same bits again */
        float *ap = malloc(tq_gemm_packed_a_size_f32(m, k) * sizeof *ap);
        unsigned af = (flags & ~TQ_GEMM_TRANS_A) | TQ_GEMM_A_PACKED;
        size_t na2 = tq_gemm_scratch_size_f32(m, n, k, af);
        size_t nab =
            tq_gemm_scratch_size_f32(m, n, k, (af & ~TQ_GEMM_TRANS_B) | TQ_GEMM_B_PACKED);
        float *s4 = malloc((na2 + 1) * sizeof *s4);
        assert_non_null(ap && s4);
        int dot = m <= 3 && (flags & TQ_GEMM_TRANS_B) && !(flags & TQ_GEMM_TRANS_A);
        assert_true(dot || (na2 <= ns && nab <= np)); /* packing A only saves scratch */
        tq_gemm_pack_a_f32(ap, a, m, k, lda, flags & TQ_GEMM_TRANS_A);
        memcpy(c2, c0, nc * sizeof *c2);
        tq_gemm_f32(c2, s4, ap, b, m, n, k, 0, ldb, ldc, af);
        if (!dot)
            assert_memory_equal(c, c2, nc * sizeof *c);
        else
            assert_true(tqt_max_rel_err(c2, cref, nc, 1.0) <= 1e-5);
        memcpy(c2, c0, nc * sizeof *c2);
        tq_gemm_f32(c2, nab ? s4 : NULL, ap, bp, m, n, k, 0, 0, ldc,
                    (af & ~TQ_GEMM_TRANS_B) | TQ_GEMM_B_PACKED);
        if (!dot)
            assert_memory_equal(c, c2, nc * sizeof *c);
        else
            assert_true(tqt_max_rel_err(c2, cref, nc, 1.0) <= 1e-5);
        free(bp), free(s2), free(s3), free(ap), free(s4);
    }
    free(c2), free(c0);
    /* elementwise, against sqrt(k)-sized sums of unit terms: rounding only */
    double worst = 0.0;
    for (int i = 0; i < m; i++) {
        double e = tqt_max_rel_err(c + (size_t)i * ldc, cref + (size_t)i * ldc, (size_t)n, 1.0);
        if (e > worst)
            worst = e;
        /* padding columns of C are never written */
        for (int j = n; j < ldc; j++)
            assert_true(c[(size_t)i * ldc + j] == cref[(size_t)i * ldc + j]);
    }
    if (worst > 1e-5)
        print_error("m=%d n=%d k=%d flags=%u: max err %g\n", m, n, k, flags, worst);
    assert_true(worst <= 1e-5);
    free(a), free(b), free(c), free(cref), free(s);
}

static void test_blocked_matches_reference(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 11, 0);
    /* edge tiles (m % 4, n % 12), one k block, k > KC (256), m > MC (128), n > NC (504) */
    const int dims[][3] = {{1, 1, 1},   {3, 5, 7},     {4, 16, 8},   {5, 17, 33},
                           {16, 400, 256}, {32, 81, 256}, {7, 300, 513}, {130, 20, 40},
                           {2, 37, 300}, {256, 33, 32},  {33, 2100, 9}, {9, 9, 0},
                           {4, 24, 1},  {8, 48, 16},  {6, 25, 257}, {4, 12, 3}, {5, 13, 260}};
    for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++)
        for (unsigned f = 0; f < 8; f++)
            check_case(dims[d][0], dims[d][1], dims[d][2], f, &r);
}

/* the dot-product path (m < 4, B^T) is exact-free of scratch */
static void test_dot_path_needs_no_scratch(void **state)
{
    (void)state;
    assert_int_equal(tq_gemm_scratch_size_f32(1, 256, 2592, TQ_GEMM_TRANS_B), 0);
    assert_true(tq_gemm_scratch_size_f32(1, 256, 2592, 0) > 0);
    assert_true(tq_gemm_scratch_size_f32(4, 256, 2592, TQ_GEMM_TRANS_B) > 0);
}


/* ---- fast kernels (tq_gemm_ex_f32) ------------------------------------------------------ */

/* The arithmetic gemm.h promises for the fast kernels, in scalar fmaf: dot products in 16
 * lanes reduced by a fixed tree (B transposed, A not), else per element a chain of fmaf over
 * each TQ_GEMM_FAST_KC-deep block added to C. Products with no fast kernel (A and B both
 * transposed) are tq_gemm_f32's. */
static void fast_model(float *c, const float *a, const float *b, int m, int n, int k, int lda,
                       int ldb, int ldc, unsigned flags, float *scratch)
{
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    const int acc = (flags & TQ_GEMM_ACCUMULATE) != 0;
    if (k == 0 || (ta && tb)) {
        tq_gemm_f32(c, scratch, a, b, m, n, k, lda, ldb, ldc, flags);
        return;
    }
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            float *cij = &c[(size_t)i * ldc + j];
            if (tb) {
                float lane[16] = {0};
                int p = 0;
                for (; p < k; p++)
                    lane[p % 16] = fmaf(a[(size_t)i * lda + p], b[(size_t)j * ldb + p],
                                        lane[p % 16]);
                for (; p % 16; p++)
                    lane[p % 16] = fmaf(0.0f, 0.0f, lane[p % 16]);
                for (int w = 8; w >= 1; w /= 2)
                    for (int l = 0; l < w; l++)
                        lane[l] += lane[l + w];
                *cij = acc ? *cij + lane[0] : lane[0];
                continue;
            }
            for (int p0 = 0; p0 < k; p0 += TQ_GEMM_FAST_KC) {
                float s = 0.0f;
                for (int p = p0; p < k && p < p0 + TQ_GEMM_FAST_KC; p++)
                    s = fmaf(ta ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p],
                             b[(size_t)p * ldb + j], s);
                *cij = (acc || p0 > 0) ? *cij + s : s;
            }
        }
}

/* tq_gemm_ex_f32 with the given ISA and threads on one case against the model (bit-exact),
 * the reference (rounding) and itself with B or A pre-packed / B read in place */
static void check_fast_case(int m, int n, int k, unsigned flags, int isa, int threads,
                            int *pool, tq_rng *r)
{
    const int ta = (flags & TQ_GEMM_TRANS_A) != 0, tb = (flags & TQ_GEMM_TRANS_B) != 0;
    const int lda = (ta ? m : k) + 3, ldb = (tb ? k : n) + 5, ldc = n + 2;
    const size_t na = (size_t)(ta ? k : m) * lda, nb = (size_t)(tb ? n : k) * ldb;
    const size_t nc = (size_t)m * ldc;
    float *a = malloc((na + 1) * sizeof *a), *b = malloc((nb + 1) * sizeof *b);
    float *c0 = malloc(nc * sizeof *c0), *c = malloc(nc * sizeof *c);
    float *cm = malloc(nc * sizeof *cm), *cref = malloc(nc * sizeof *cref);
    const size_t ns = tq_gemm_scratch_size_f32(m, n, k, flags);
    float *s = malloc((ns + 1) * sizeof *s);
    assert_non_null(a && b && c0 && c && cm && cref && s);
    tqt_fill_uniform(a, na, r, -1, 1);
    tqt_fill_uniform(b, nb, r, -1, 1);
    tqt_fill_uniform(c0, nc, r, -1, 1);
    tq_exec ex;
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for, pool), TQ_OK);
    ex.isa = isa;
    memcpy(c, c0, nc * sizeof *c), memcpy(cm, c0, nc * sizeof *c), memcpy(cref, c0, nc * sizeof *c);
    tq_gemm_ex_f32(c, ns ? s : NULL, a, b, m, n, k, lda, ldb, ldc, flags, &ex);
    fast_model(cm, a, b, m, n, k, lda, ldb, ldc, flags, s);
    tq_gemm_ref_f32(cref, a, b, m, n, k, lda, ldb, ldc, flags);
    if (memcmp(c, cm, nc * sizeof *c) != 0)
        print_error("fast %s m=%d n=%d k=%d flags=%u threads=%d differs from the model\n",
                    tq_exec_isa_name(isa), m, n, k, flags, threads);
    assert_memory_equal(c, cm, nc * sizeof *c);
    /* rounding: |error| <= k * 2^-24 * sum_p |a_ip b_pj| per product for either order; the
     * unit-size terms here sum to about k / 4, the results to about sqrt(k) */
    const double tol = 1e-5 * (k > 256 ? k / 256.0 : 1.0);
    for (int i = 0; i < m; i++) {
        double e = tqt_max_rel_err(c + (size_t)i * ldc, cref + (size_t)i * ldc, (size_t)n, 1.0);
        if (e > tol)
            print_error("fast m=%d n=%d k=%d flags=%u: error %g vs reference\n", m, n, k,
                        flags, e);
        assert_true(e <= tol);
    }
    if (k > 0 && !tb) {
        /* B read in place and A pre-packed give the same bits; B pre-packed too */
        float *ap = malloc(tq_gemm_packed_a_size_f32(m, k) * sizeof *ap);
        float *bp = malloc(tq_gemm_packed_b_size_f32(n, k) * sizeof *bp);
        const unsigned keep = flags & TQ_GEMM_ACCUMULATE;
        const unsigned variants[4] = {flags | TQ_GEMM_B_DIRECT, keep | TQ_GEMM_A_PACKED,
                                      keep | TQ_GEMM_A_PACKED | TQ_GEMM_B_PACKED,
                                      flags | TQ_GEMM_A_DIRECT};
        assert_non_null(ap && bp);
        tq_gemm_pack_a_ex_f32(ap, a, m, k, lda, flags & TQ_GEMM_TRANS_A, &ex);
        tq_gemm_pack_b_f32(bp, b, n, k, ldb, 0);
        for (int v = 0; v < 4; v++) {
            const size_t nv = tq_gemm_scratch_size_f32(m, n, k, variants[v]);
            float *sv = malloc((nv + 1) * sizeof *sv);
            assert_non_null(sv);
            memcpy(cm, c0, nc * sizeof *cm);
            /* A read in place (A_DIRECT, A not transposed) needs no scratch */
            tq_gemm_ex_f32(cm, v == 3 && !ta ? NULL : sv, v == 1 || v == 2 ? ap : a, v == 2 ? bp : b, m,
                           n, k, lda, ldb, ldc, variants[v], &ex);
            assert_memory_equal(c, cm, nc * sizeof *c);
            free(sv);
        }
        free(ap), free(bp);
    }
    free(a), free(b), free(c0), free(c), free(cm), free(cref), free(s);
}

/* the ISAs of the fast kernels this CPU runs (each tested explicitly) */
static int fast_isas(int *isas)
{
    int n = 0, best = tq_exec_detect_isa();
    if (best >= TQ_ISA_AVX2)
        isas[n++] = TQ_ISA_AVX2;
    if (best >= TQ_ISA_AVX512)
        isas[n++] = TQ_ISA_AVX512;
    return n;
}

static void test_fast_matches_model_and_reference(void **state)
{
    (void)state;
    int isas[2];
    const int n_isa = fast_isas(isas);
    if (n_isa == 0) {
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    }
    /* edge tiles of both ISAs (m % 8, m % 4, n % 48, n % 24, n % 12), k across the depth
     * block (128) and not a multiple of 16 (dot lanes), m > 128 (row blocks), the network's
     * shapes (conv taps 16 x 419 x 64, fc1 32 x 256 x 2592) */
    const int dims[][3] = {{1, 1, 1},      {3, 5, 7},     {8, 48, 16},    {9, 49, 129},
                           {5, 23, 17},    {16, 419, 64}, {32, 256, 2592}, {130, 30, 40},
                           {2, 100, 300},  {7, 12, 0},    {64, 89, 32},   {33, 25, 256},
                           /* AVX2 edge tiles of 8 and 16 columns, all valid or not: fc1's
                            * forward (n = 32 = 16 + 16), 16, 8 + 3, and the other
                            * remainders of 25..32 columns (24 + 32, 16 + 13) */
                           {26, 32, 300},  {6, 16, 9},    {5, 11, 20},    {3, 56, 20},
                           {7, 29, 40},
                           /* one A row: the AVX2 dots' 1 x 4 blocks, 3 left, depth 16 + 3;
                            * the AVX-512 dots' 1 x 8 blocks, 2 + 3, depth 32 + 3; the batch-1
                            * fc1 */
                           {1, 7, 19},     {1, 19, 35},   {1, 256, 2592}};
    tq_rng r;
    tq_rng_seed(&r, 21, 0);
    for (int i = 0; i < n_isa; i++)
        for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++)
            for (unsigned f = 0; f < 8; f++) {
                int calls = 0;
                check_fast_case(dims[d][0], dims[d][1], dims[d][2], f, isas[i], 1, &calls, &r);
                assert_int_equal(calls, 0);
            }
}

/* threads split the outputs, never a sum: 1 and 3 tasks give the same bits, and the big
 * cases do go through the parallel-for */
static void test_fast_threads_same_bits(void **state)
{
    (void)state;
    int isas[2];
    const int n_isa = fast_isas(isas);
    if (n_isa == 0)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    const int dims[][3] = {{32, 256, 2592}, {16, 419, 256}, {256, 2592, 32}, {5, 1000, 300}};
    for (int i = 0; i < n_isa; i++)
        for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++)
            for (unsigned f = 0; f < 4; f++) {
                tq_rng r;
                int calls = 0;
                tq_rng_seed(&r, 5, d); /* same data: check_fast_case compares to the model */
                check_fast_case(dims[d][0], dims[d][1], dims[d][2], f, isas[i], 3, &calls, &r);
                /* A and B both transposed has no fast kernel (reference, serial) */
                assert_true(f == (TQ_GEMM_TRANS_A | TQ_GEMM_TRANS_B) ? calls == 0 : calls > 0);
            }
}

/* A fast product's C (m, n, ldc) bit for bit against its scalar fmaf model cm and within
 * rounding (1e-5 of each row's scale) of the double-sum reference cref; what / isa / k /
 * threads name the case in the message */
static void expect_model_and_reference(const float *c, const float *cm, const float *cref, int m,
                                       int n, int ldc, const char *what, int isa, int k,
                                       int threads)
{
    const size_t nc = (size_t)m * ldc;
    if (memcmp(c, cm, nc * sizeof *c) != 0)
        print_error("%s %s m=%d n=%d k=%d threads=%d differ\n", what, tq_exec_isa_name(isa), m,
                    n, k, threads);
    assert_memory_equal(c, cm, nc * sizeof *c);
    for (int i = 0; i < m; i++)
        assert_true(tqt_max_rel_err(c + (size_t)i * ldc, cref + (size_t)i * ldc, (size_t)n,
                                    1.0) < 1e-5);
}

/* tq_gemm_taps_ex_f32: one fmaf chain per element over the taps, then the depths, of shifted
 * views of one B (the convolutions' layout: offsets (t / kw) * ldb_row + t % kw), against
 * that model in scalar fmaf bit for bit and against the reference to rounding; AVX2 and
 * AVX-512, 1 and 3 tasks, edge tiles, accumulate */
static void test_fast_taps_match_model(void **state)
{
    (void)state;
    int isas[2];
    const int n_isa = fast_isas(isas);
    if (n_isa == 0)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    /* m, n, k, taps, row width of the image (the offsets' row step) */
    const int dims[][5] = {{16, 419, 64, 4, 21}, {32, 89, 64, 4, 10}, {5, 50, 7, 3, 9},
                           {9, 97, 33, 9, 13},   {1, 1, 1, 1, 1},    {8, 48, 16, 2, 48}};
    tq_rng r;
    tq_rng_seed(&r, 33, 0);
    for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++) {
        const int m = dims[d][0], n = dims[d][1], k = dims[d][2], taps = dims[d][3];
        const int row = dims[d][4], kw = taps >= 4 ? 2 + (taps == 9) : taps;
        const int ldb = n + 7, ldc = n + 1;
        int off[9];
        int max_off = 0;
        for (int t = 0; t < taps; t++) {
            off[t] = (t / kw) * row + t % kw;
            max_off = off[t] > max_off ? off[t] : max_off;
        }
        const size_t nb = (size_t)max_off + (size_t)k * ldb, nc = (size_t)m * ldc;
        const int kt = taps * k;
        float *a = malloc((size_t)m * kt * sizeof *a), *b = malloc(nb * sizeof *b);
        float *ap = malloc(tq_gemm_packed_a_size_f32(m, kt) * sizeof *ap);
        float *c0 = malloc(nc * sizeof *c0), *c = malloc(nc * sizeof *c);
        float *cm = malloc(nc * sizeof *cm), *cref = malloc(nc * sizeof *cref);
        assert_non_null(a && b && ap && c0 && c && cm && cref);
        tqt_fill_uniform(a, (size_t)m * kt, &r, -1, 1);
        tqt_fill_uniform(b, nb, &r, -1, 1);
        tqt_fill_uniform(c0, nc, &r, -1, 1);
        for (int accumulate = 0; accumulate < 2; accumulate++) {
            /* the model and the reference (taps as separate products, double sums) */
            memcpy(cm, c0, nc * sizeof *cm);
            for (int i = 0; i < m; i++)
                for (int j = 0; j < n; j++) {
                    float s = 0.0f;
                    double sd = 0.0;
                    for (int t = 0; t < taps; t++)
                        for (int p = 0; p < k; p++) {
                            const float av = a[(size_t)i * kt + (size_t)t * k + p];
                            const float bv = b[off[t] + (size_t)p * ldb + j];
                            s = fmaf(av, bv, s);
                            sd += (double)av * bv;
                        }
                    float *cij = &cm[(size_t)i * ldc + j];
                    cref[(size_t)i * ldc + j] = (float)((accumulate ? *cij : 0.0) + sd);
                    *cij = accumulate ? *cij + s : s;
                }
            for (int i = 0; i < n_isa; i++)
                for (int threads = 1; threads <= 3; threads += 2) {
                    int calls = 0;
                    tq_exec ex;
                    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for,
                                                  &calls),
                                     TQ_OK);
                    ex.isa = isas[i];
                    assert_true(tq_gemm_fast_ex(&ex));
                    tq_gemm_pack_a_ex_f32(ap, a, m, kt, kt, 0, &ex);
                    memcpy(c, c0, nc * sizeof *c);
                    tq_gemm_taps_ex_f32(c, ap, b, off, taps, m, n, k, ldb, ldc,
                                        accumulate ? TQ_GEMM_ACCUMULATE : 0u, &ex);
                    expect_model_and_reference(c, cm, cref, m, n, ldc, "taps", isas[i], k,
                                               threads);
                }
        }
        free(a), free(b), free(ap), free(c0), free(c), free(cm), free(cref);
    }
    /* no fast kernels: the callers take the plain products */
    assert_false(tq_gemm_fast_ex(NULL));
    tq_exec ref;
    assert_int_equal(tq_exec_init(&ref, TQ_KERNELS_REF, 1, NULL, NULL), TQ_OK);
    assert_false(tq_gemm_fast_ex(&ref));
}

/* tq_gemm_gather_ex_f32 on one case (ri, pi given): against the scalar fmaf model bit for bit
 * and against double sums to rounding; AVX2 and AVX-512, 1 and 3 tasks, accumulate or not */
static void check_gather(const int *ri, const int *pi, int m, int n, int k, const int *isas,
                         int n_isa, tq_rng *r)
{
    const int ldb = n + 8, ldc = n + 3;
    int na = 0;
    for (int i = 0; i < m; i++)
        for (int p = 0; p < k; p++)
            na = ri[i] + pi[p] + 1 > na ? ri[i] + pi[p] + 1 : na;
    const size_t nb = (size_t)k * ldb, nc = (size_t)m * ldc;
    float *a = malloc((size_t)na * sizeof *a), *b = malloc(nb * sizeof *b);
    float *c0 = malloc(nc * sizeof *c0), *c = malloc(nc * sizeof *c);
    float *cm = malloc(nc * sizeof *cm), *cref = malloc(nc * sizeof *cref);
    assert_non_null(a && b && c0 && c && cm && cref);
    tqt_fill_uniform(a, (size_t)na, r, -1, 1);
    tqt_fill_uniform(b, nb, r, -1, 1);
    tqt_fill_uniform(c0, nc, r, -1, 1);
    for (int accumulate = 0; accumulate < 2; accumulate++) {
        memcpy(cm, c0, nc * sizeof *cm);
        memcpy(cref, c0, nc * sizeof *cref);
        for (int i = 0; i < m; i++)
            for (int j = 0; j < n; j++) {
                float s = 0.0f;
                double sd = 0.0;
                for (int p = 0; p < k; p++) {
                    const float av = a[ri[i] + pi[p]], bv = b[(size_t)p * ldb + j];
                    s = fmaf(av, bv, s);
                    sd += (double)av * bv;
                }
                float *cij = &cm[(size_t)i * ldc + j];
                cref[(size_t)i * ldc + j] = (float)((accumulate ? *cij : 0.0) + sd);
                *cij = accumulate ? *cij + s : s;
            }
        for (int i = 0; i < n_isa; i++)
            for (int threads = 1; threads <= 3; threads += 2) {
                int calls = 0;
                tq_exec ex;
                assert_int_equal(
                    tq_exec_init(&ex, TQ_KERNELS_FAST, threads, tqt_reverse_for, &calls), TQ_OK);
                ex.isa = isas[i];
                memcpy(c, c0, nc * sizeof *c);
                /* (the prefetch hint: the image itself, or none) */
                tq_gemm_gather_ex_f32(c, a, ri, pi, b, m, n, k, ldb, ldc,
                                      accumulate ? TQ_GEMM_ACCUMULATE : 0u,
                                      threads == 1 ? a : NULL, (size_t)na, &ex);
                expect_model_and_reference(c, cm, cref, m, n, ldc, "gather", isas[i], k,
                                           threads);
                /* the big products split over the tasks */
                assert_true(threads == 1 || (long)m * n * k < (1L << 17) || calls > 0);
            }
#ifdef HAVE_GATHER8X32
        if (n % 32 == 0) {
            memcpy(c, c0, nc * sizeof *c);
            gather8x32_avx2(c, ldc, a, ri, 0, m, pi, k, b, ldb, n, accumulate, NULL, 0);
            assert_memory_equal(c, cm, nc * sizeof *c);
        }
#endif
    }
    free(a), free(b), free(c0), free(c), free(cm), free(cref);
}

/* tq_gemm_gather_ex_f32: A[i][p] = a[ri[i] + pi[p]] (overlapping patches of one image, the
 * convolutions' layout, and the roles swapped as in their weight gradient), one fmaf chain per
 * element over p (check_gather); edge row tiles (m % 6, m % 8), 16..48 columns (48: AVX-512's
 * 32-column and 16-column tiles in one product) */
static void test_fast_gather_match_model(void **state)
{
    (void)state;
    int isas[2];
    const int n_isa = fast_isas(isas);
    if (n_isa == 0)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    /* m, n, k, image width, stride (rows: patch origins, depths: offsets inside a patch; the
     * last two cases swap them, as conv1's weight gradient) */
    const int dims[][5] = {{400, 16, 256, 84, 4}, {81, 32, 256, 20, 2}, {7, 48, 9, 9, 1},
                           {1, 16, 1, 5, 1},      {13, 16, 30, 11, 3},  {256, 16, 400, 84, 4},
                           {50, 32, 81, 20, 2}};
    tq_rng r;
    tq_rng_seed(&r, 44, 0);
    for (size_t d = 0; d < sizeof dims / sizeof dims[0]; d++) {
        const int m = dims[d][0], n = dims[d][1], k = dims[d][2], wid = dims[d][3];
        const int st = dims[d][4], swap = d >= 5;
        int *ri = malloc((size_t)m * sizeof *ri), *pi = malloc((size_t)k * sizeof *pi);
        assert_non_null(ri && pi);
        /* origins on a grid of stride st, offsets a 3-deep stack of rows of 4; the image
         * holds the farthest element */
        int *org = swap ? pi : ri, *in = swap ? ri : pi, norg = swap ? k : m, nin = swap ? m : k;
        for (int q = 0; q < norg; q++)
            org[q] = (q / 7) * st * wid + (q % 7) * st;
        for (int q = 0; q < nin; q++)
            in[q] = (q / 16) * wid * wid + (q % 16 / 4) * wid + q % 4;
        check_gather(ri, pi, m, n, k, isas, n_isa, &r);
        free(ri), free(pi);
    }
}

/* The convolution forward's own layout (rows: an output grid's patch origins, depths: the
 * kernel's (c, ki, kj) offsets), kernel 8, stride 4 as conv1, where AVX-512 runs its strided
 * tile on 10 neighbours of an output row: conv1 itself (rows of 20: two such tiles), rows of
 * 10 (one), of 11 (tiles across output rows: the general tile), of 6 (never), 16 and 48
 * columns (the strided tile after the 32-column one), depths in kernel-row blocks of 128 as
 * the batch-1 forward takes them; and each with the roles of the weight gradient */
static void test_fast_gather_conv_layout(void **state)
{
    (void)state;
    int isas[2];
    const int n_isa = fast_isas(isas);
    if (n_isa == 0)
        tqt_skip("no fast kernel (AVX2 or AVX-512) on this CPU");
    /* C_in, image width (square), columns, depths used (0: all C_in * 64) */
    const int cases[][4] = {{4, 84, 16, 0}, {4, 84, 16, 128}, {1, 44, 48, 0}, {2, 48, 16, 0},
                            {3, 28, 16, 0}};
    tq_rng r;
    tq_rng_seed(&r, 45, 0);
    for (size_t d = 0; d < sizeof cases / sizeof cases[0]; d++) {
        const int cin = cases[d][0], wid = cases[d][1], n = cases[d][2], K = 8, S = 4;
        const int wo = (wid - K) / S + 1, m = wo * wo;
        const int k = cases[d][3] ? cases[d][3] : cin * K * K;
        int *ri = malloc((size_t)m * sizeof *ri), *pi = malloc((size_t)cin * K * K * sizeof *pi);
        assert_non_null(ri && pi);
        for (int oy = 0; oy < wo; oy++)
            for (int ox = 0; ox < wo; ox++)
                ri[oy * wo + ox] = (oy * wid + ox) * S;
        for (int c = 0, q = 0; c < cin; c++)
            for (int ki = 0; ki < K; ki++)
                for (int kj = 0; kj < K; kj++, q++)
                    pi[q] = (c * wid + ki) * wid + kj;
        check_gather(ri, pi + (cin * K * K - k), m, n, k, isas, n_isa, &r);
        /* the weight gradient's roles (rows: the kernel's offsets, AVX-512's tile on 8
         * neighbouring pixels; depths: the positions, moving by S along an output row) */
        check_gather(pi + (cin * K * K - k), ri, k, n, m, isas, n_isa, &r);
        free(ri), free(pi);
    }
}

static void test_exec_init_checks(void **state)
{
    (void)state;
    tq_exec ex;
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_REF, 1, NULL, NULL), TQ_OK);
    assert_int_equal(ex.isa, TQ_ISA_GENERIC);
    assert_int_equal(tq_exec_init(&ex, 7, 1, NULL, NULL), TQ_ERR_ARG);
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 0, NULL, NULL), TQ_ERR_ARG);
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, TQ_MAX_THREADS + 1, tqt_reverse_for, &ex),
                     TQ_ERR_ARG);
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 2, NULL, NULL), TQ_ERR_ARG);
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 1, NULL, NULL), TQ_OK);
    assert_int_equal(ex.isa, tq_exec_detect_isa());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ref_small_by_hand),
        cmocka_unit_test(test_blocked_matches_reference),
        cmocka_unit_test(test_dot_path_needs_no_scratch),
        cmocka_unit_test(test_fast_matches_model_and_reference),
        cmocka_unit_test(test_fast_threads_same_bits),
        cmocka_unit_test(test_fast_taps_match_model),
        cmocka_unit_test(test_fast_gather_match_model),
        cmocka_unit_test(test_fast_gather_conv_layout),
        cmocka_unit_test(test_exec_init_checks),
    };
    return cmocka_run_group_tests_name("gemm", tests, NULL, NULL);
}
