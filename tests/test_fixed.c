/* tinyq tests — fixed-point primitives (fixed.h): rounding of shifts and divisions against an
 * exact 128-bit reference, stochastic rounding's bias, the integer square root, saturation,
 * requantization's exponent rule and the float conversion. Run under UBSan by `make asan`. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/fixed.h"

__extension__ typedef __int128 i128;
__extension__ typedef unsigned __int128 u128;

static u128 u128_abs(i128 x) { return x < 0 ? (u128)(-x) : (u128)x; }

/* round(n / d) ties away from zero, exact in 128 bits (d > 0) */
static i128 ref_div_nearest(i128 n, i128 d)
{
    /* (a + floor(d/2)) / d: for even d a tie k + 1/2 goes up (away from zero); odd d has
     * no ties and floor(d/2) = (d-1)/2 gives the nearest */
    u128 a = u128_abs(n);
    u128 q = (a + (u128)d / 2) / (u128)d;
    return n < 0 ? -(i128)q : (i128)q;
}

static uint64_t rnd64(tq_rng *r)
{
    return ((uint64_t)tq_rng_u32(r) << 32) | tq_rng_u32(r);
}

/* a random int64 with a random number of significant bits */
static int64_t rnd_bits(tq_rng *r, int maxbits)
{
    int b = (int)tq_rng_below(r, (uint32_t)maxbits + 1);
    uint64_t m = b == 0 ? 0 : rnd64(r) >> (64 - b);
    if (m > INT64_MAX)
        m = INT64_MAX;
    return (tq_rng_u32(r) & 1) ? -(int64_t)m : (int64_t)m;
}

static void test_saturation(void **state)
{
    (void)state;
    assert_int_equal(tq_fx_sat16(40000), 32767);
    assert_int_equal(tq_fx_sat16(-40000), -32767); /* symmetric: never -32768 */
    assert_int_equal(tq_fx_sat16(-32768), -32767);
    assert_int_equal(tq_fx_sat16(123), 123);
    assert_int_equal(tq_fx_sat32(INT64_MAX), 2147483647);
    assert_int_equal(tq_fx_sat32(INT64_MIN), -2147483647);
    assert_int_equal(tq_fx_add_sat16(32767, 1), 32767);
    assert_int_equal(tq_fx_add_sat16(-32767, -32767), -32767);
    assert_int_equal(tq_fx_add_sat16(100, -300), -200);
    assert_true(tq_fx_add_sat64(INT64_MAX, 5) == INT64_MAX);
    assert_true(tq_fx_add_sat64(-INT64_MAX, -5) == -INT64_MAX);
    assert_true(tq_fx_add_sat64(7, -9) == -2);
    /* products: 0.5 * 0.5 in Q15 = 0.25 */
    assert_int_equal(tq_fx_mul_sat16(16384, 16384, 15, TQ_FX_ROUND_NEAREST, NULL), 8192);
    assert_int_equal(tq_fx_mul_sat16(32767, 32767, 0, TQ_FX_ROUND_NEAREST, NULL), 32767);
    assert_int_equal(tq_fx_mul_sat16(-3, 5, 1, TQ_FX_ROUND_NEAREST, NULL), -8); /* -7.5 away */
    assert_int_equal(tq_fx_mul_sat16(3, 5, 1, TQ_FX_ROUND_NEAREST, NULL), 8);
}

static void test_shift_round_nearest(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 1, 2);
    for (int it = 0; it < 200000; it++) {
        int64_t x = rnd_bits(&r, 63);
        int s = (int)tq_rng_below(&r, 140) - 70;
        int64_t got = tq_fx_shift_round(x, s, TQ_FX_ROUND_NEAREST, NULL);
        i128 want;
        if (s <= 0) {
            want = x == 0 ? 0 : s < -63 ? (x < 0 ? -(i128)INT64_MAX : (i128)INT64_MAX)
                                        : (i128)x * ((i128)1 << -s);
            if (want > INT64_MAX)
                want = INT64_MAX;
            if (want < -INT64_MAX)
                want = -INT64_MAX;
        } else {
            want = s >= 100 ? 0 : ref_div_nearest(x, (i128)1 << s);
        }
        if ((i128)got != want)
            fail_msg("shift_round(%lld, %d) = %lld", (long long)x, s, (long long)got);
    }
    /* ties away from zero, symmetric */
    assert_true(tq_fx_shift_round(5, 1, TQ_FX_ROUND_NEAREST, NULL) == 3);
    assert_true(tq_fx_shift_round(-5, 1, TQ_FX_ROUND_NEAREST, NULL) == -3);
    assert_true(tq_fx_shift_round(INT64_MIN, 1, TQ_FX_ROUND_NEAREST, NULL) == -(INT64_C(1) << 62));
    assert_true(tq_fx_shift_round(INT64_MIN, 0, TQ_FX_ROUND_NEAREST, NULL) == -INT64_MAX);
    assert_true(tq_fx_shift_round(1, -63, TQ_FX_ROUND_NEAREST, NULL) == INT64_MAX);
    assert_true(tq_fx_shift_round(-1, 1000, TQ_FX_ROUND_NEAREST, NULL) == 0);
    assert_true(tq_fx_shift_round(1, -1000, TQ_FX_ROUND_NEAREST, NULL) == INT64_MAX);
    assert_true(tq_fx_align(3, -4, -2, TQ_FX_ROUND_NEAREST, NULL) == 1); /* 3/16 = 0.1875 -> 0.75 -> 1 */
}

/* stochastic rounding returns floor or ceil and is unbiased */
static void test_shift_round_stochastic(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 3, 4);
    const int64_t xs[] = {5, -5, 1, -1, 1000003, -77777, 3};
    const int ss[] = {1, 1, 4, 4, 7, 5, 40};
    for (size_t c = 0; c < sizeof xs / sizeof xs[0]; c++) {
        const double exact = xs[c] / ldexp(1.0, ss[c]);
        const int N = 40000;
        double sum = 0;
        for (int i = 0; i < N; i++) {
            int64_t q = tq_fx_shift_round(xs[c], ss[c], TQ_FX_ROUND_STOCHASTIC, &r);
            assert_true((double)q == floor(exact) || (double)q == ceil(exact));
            sum += (double)q;
        }
        /* mean within 5 standard errors (p(1-p) <= 1/4) */
        double tol = 5 * 0.5 / sqrt(N);
        if (!(fabs(sum / N - exact) <= tol))
            fail_msg("stochastic %lld>>%d: mean %.6f want %.6f", (long long)xs[c], ss[c],
                     sum / N, exact);
    }
    /* exact values never draw */
    tq_rng a = r;
    assert_true(tq_fx_shift_round(64, 3, TQ_FX_ROUND_STOCHASTIC, &r) == 8);
    assert_true(a.state == r.state);
}

static void test_isqrt(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 5, 6);
    const uint64_t edge[] = {0, 1, 2, 3, 4, 15, 16, 17, UINT64_MAX, UINT64_MAX - 1,
                             (uint64_t)4294967295u * 4294967295u,
                             (uint64_t)4294967295u * 4294967295u - 1, UINT64_C(1) << 62};
    for (int it = 0; it < 200000 + 13; it++) {
        uint64_t x = it < 13 ? edge[it] : rnd64(&r) >> tq_rng_below(&r, 64);
        u128 s = tq_fx_isqrt64(x);
        assert_true(s * s <= x && (s + 1) * (s + 1) > x);
        u128 sr = tq_fx_isqrt64_round(x);
        /* |sr - sqrt(x)| <= 1/2  <=>  (2 sr - 1)^2 <= 4x <= (2 sr + 1)^2 */
        u128 x4 = (u128)x * 4;
        assert_true((sr == 0 || (2 * sr - 1) * (2 * sr - 1) <= x4) &&
                    x4 <= (2 * sr + 1) * (2 * sr + 1));
    }
}

static void test_div_round(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 7, 8);
    for (int it = 0; it < 200000; it++) {
        int64_t num = rnd_bits(&r, 63);
        uint64_t den = rnd64(&r) >> (24 + tq_rng_below(&r, 40)); /* den < 2^40 */
        if (den == 0)
            den = 1;
        int sh = (int)tq_rng_below(&r, 120) - 60;
        int64_t got = tq_fx_div_round(num, den, sh, TQ_FX_ROUND_NEAREST, NULL);
        /* exact: round(num 2^sh / den), saturated to 2^62 */
        i128 want;
        u128 a = u128_abs(num);
        int sat = 0;
        if (sh >= 0) {
            if (sh > 60 && a)
                sat = 1;
            else {
                u128 nn = a << sh; /* a < 2^63, sh <= 60: < 2^123 */
                u128 q = (nn + den / 2) / den; /* nearest, ties away (see ref_div_nearest) */
                sat = q > ((u128)1 << 62);
                want = (i128)q;
            }
        } else {
            u128 dd = (u128)den << -sh; /* < 2^100 */
            u128 q = (a + dd / 2) / dd;
            want = (i128)q;
        }
        if (sat)
            want = (i128)1 << 62;
        if (num < 0)
            want = -want;
        if ((i128)got != want)
            fail_msg("div_round(%lld, %llu, %d) = %lld", (long long)num,
                     (unsigned long long)den, sh, (long long)got);
    }
    /* stochastic: floor or ceil, unbiased */
    const int N = 40000;
    double sum = 0;
    for (int i = 0; i < N; i++) {
        int64_t q = tq_fx_div_round(10, 3, 0, TQ_FX_ROUND_STOCHASTIC, &r);
        assert_true(q == 3 || q == 4);
        sum += (double)q;
    }
    assert_true(fabs(sum / N - 10.0 / 3.0) < 5 * 0.5 / sqrt(N));
    sum = 0;
    for (int i = 0; i < N; i++)
        sum += (double)tq_fx_div_round(-7, 3, -2, TQ_FX_ROUND_STOCHASTIC, &r); /* -7/12 */
    assert_true(fabs(sum / N + 7.0 / 12.0) < 5 * 0.5 / sqrt(N));
    sum = 0;
    for (int i = 0; i < N; i++)
        sum += (double)tq_fx_div_round(7, 3, 3, TQ_FX_ROUND_STOCHASTIC, &r); /* 56/3 */
    assert_true(fabs(sum / N - 56.0 / 3.0) < 5 * 0.5 / sqrt(N));
}

static void test_requant_auto(void **state)
{
    (void)state;
    tq_rng r;
    tq_rng_seed(&r, 9, 10);
    int64_t src[64];
    int16_t dst[64];
    for (int it = 0; it < 2000; it++) {
        int bits = 1 + (int)tq_rng_below(&r, 62);
        for (int i = 0; i < 64; i++)
            src[i] = rnd_bits(&r, bits);
        int e_src = (int)tq_rng_below(&r, 100) - 50;
        uint64_t m = tq_fx_maxabs64(src, 64);
        int e = tq_fx_requant16_auto(dst, src, 64, e_src, TQ_FX_ROUND_NEAREST, NULL);
        int32_t mq = tq_fx_maxabs16(dst, 64);
        if (m == 0) {
            assert_int_equal(e, e_src);
            continue;
        }
        /* full use of 15 bits: max in [2^14, 2^15) unless exact small values were shifted up */
        assert_true(mq >= 16384 && mq <= 32767);
        for (int i = 0; i < 64; i++) {
            /* each value is the nearest at the new exponent */
            double want = ldexp((double)src[i], e_src - e);
            assert_true(fabs(dst[i] - want) <= 0.5 + 1e-9 * fabs(want));
        }
        /* and no smaller exponent would fit */
        assert_true(ceil(ldexp((double)m, e_src - (e - 1))) > 32767);
    }
    /* exponent clamping */
    int64_t one = 1;
    int16_t d1;
    assert_int_equal(tq_fx_requant16_auto(&d1, &one, 1, -200, TQ_FX_ROUND_NEAREST, NULL),
                     TQ_FX_EXP_MIN);
    assert_int_equal(d1, 0); /* 2^-200 underflows at 2^-126 */
    int32_t d32;
    int64_t big = INT64_C(3) << 40;
    int e32 = tq_fx_requant32_auto(&d32, &big, 1, 0, TQ_FX_ROUND_NEAREST, NULL);
    assert_true(ldexp((double)d32, e32) == ldexp(3.0, 40) && d32 >= (1 << 30));
    /* fit_shift */
    assert_int_equal(tq_fx_fit_shift(32767, 32767), 0);
    assert_int_equal(tq_fx_fit_shift(32768, 32767), 1);
    assert_int_equal(tq_fx_fit_shift(65534, 32767), 1);
    assert_int_equal(tq_fx_fit_shift(65535, 32767), 2); /* ceil(65535/2) = 32768 */
    assert_int_equal(tq_fx_fit_shift(1, 32767), -14);
    assert_int_equal(tq_fx_fit_shift(0, 32767), INT32_MIN);
}

static void test_convert(void **state)
{
    (void)state;
    const float x[6] = {0.5f, -0.25f, 1e-3f, 0.0f, -0.999f, 0.3f};
    int16_t q[6];
    int e;
    assert_int_equal(tq_fx16_from_f32(q, &e, x, 6, 15), TQ_OK);
    assert_int_equal(e, -15); /* 0.999 * 2^15 = 32735 fits; 2^16 would not */
    float back[6];
    tq_fx16_to_f32(back, q, 6, e);
    for (int i = 0; i < 6; i++)
        assert_true(fabsf(back[i] - x[i]) <= ldexpf(0.5f, e));
    assert_int_equal(tq_fx16_from_f32(q, &e, x, 6, 14), TQ_OK);
    assert_int_equal(e, -14);
    const float one = 1.0f;
    assert_int_equal(tq_fx16_from_f32(q, &e, &one, 1, 15), TQ_OK);
    assert_true(e == -14 && q[0] == 16384); /* 1.0 * 2^15 = 32768 does not fit */
    const float bad[2] = {1.0f, NAN};
    q[0] = 7;
    assert_int_equal(tq_fx16_from_f32(q, &e, bad, 2, 15), TQ_ERR_RANGE);
    assert_int_equal(q[0], 7);
    const float inf = INFINITY;
    assert_int_equal(tq_fx16_from_f32_at(q, &inf, 1, 0), TQ_ERR_RANGE);
    assert_int_equal(tq_fx16_from_f32_at(q, x, 1, 500), TQ_ERR_RANGE);
    const float huge = 3e38f;
    assert_int_equal(tq_fx16_from_f32(q, &e, &huge, 1, 15), TQ_OK); /* e = 113 */
    assert_true(e == 113);
    assert_true(tq_fx_const_from_f32(0.99f, 30, 1u << 30) ==
                (uint64_t)llround(ldexp((double)0.99f, 30)));
    assert_true(tq_fx_const_from_f32(0.5f, 30, 1u << 30) == 1u << 29);
    assert_true(tq_fx_const_from_f32(2.0f, 30, 1u << 30) == 1u << 30);
    assert_true(tq_fx_const_from_f32(-1.0f, 30, 1u << 30) == 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_saturation),
        cmocka_unit_test(test_shift_round_nearest),
        cmocka_unit_test(test_shift_round_stochastic),
        cmocka_unit_test(test_isqrt),
        cmocka_unit_test(test_div_round),
        cmocka_unit_test(test_requant_auto),
        cmocka_unit_test(test_convert),
    };
    return cmocka_run_group_tests_name("fixed", tests, NULL, NULL);
}
