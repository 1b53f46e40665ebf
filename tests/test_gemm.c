/* tinyq tests — GEMM: the blocked kernel against the reference for all transposes, edge
 * tiles, leading dimensions, accumulation and sizes crossing every blocking boundary; the
 * reference against hand-computed products. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "tinyq/gemm.h"
#include "util/nn_check.h"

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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ref_small_by_hand),
        cmocka_unit_test(test_blocked_matches_reference),
        cmocka_unit_test(test_dot_path_needs_no_scratch),
    };
    return cmocka_run_group_tests_name("gemm", tests, NULL, NULL);
}
