/* tinyq tests — RNGs: numpy check values for SeedSequence+PCG64, PCG32 reproducibility. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "tinyq/rng.h"

/* numpy: np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed))).random() */
static void test_pcg64_numpy_check_values(void **state)
{
    (void)state;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 0);
    assert_true(tq_pcg64_double(&g) == 0.6369616873214543);
    assert_true(tq_pcg64_double(&g) == 0.2697867137638703);
    assert_true(tq_pcg64_double(&g) == 0.04097352393619469);
    tq_pcg64_seed(&g, 42);
    assert_true(tq_pcg64_double(&g) == 0.7739560485559633);
    assert_true(tq_pcg64_double(&g) == 0.4388784397520523);
}

/* spec §14: seed 0 first track draws noise0 = U(0, 2pi/12), rad0 = U(50, 150) */
static void test_pcg64_uniform_track_draws(void **state)
{
    (void)state;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 0);
    double noise = tq_pcg64_uniform(&g, 0.0, 2.0 * 3.14159265358979323846 / 12.0);
    double rad = tq_pcg64_uniform(&g, 150.0 / 3.0, 150.0);
    assert_float_equal(noise, 0.333512359585, 1e-12);
    assert_float_equal(rad, 76.978671376387, 1e-11);
}

/* next32 hands out the low half first, then the buffered high half */
static void test_pcg64_next32_buffering(void **state)
{
    (void)state;
    tq_pcg64 a, b;
    tq_pcg64_seed(&a, 7);
    tq_pcg64_seed(&b, 7);
    uint64_t v = tq_pcg64_next64(&a);
    assert_int_equal(tq_pcg64_next32(&b), (uint32_t)v);
    assert_int_equal(tq_pcg64_next32(&b), (uint32_t)(v >> 32));
    assert_true(tq_pcg64_next64(&a) == tq_pcg64_next64(&b));
}

static void test_pcg64_integers_in_range(void **state)
{
    (void)state;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 3);
    int seen[3] = {0, 0, 0};
    for (int i = 0; i < 3000; i++) {
        uint32_t v = tq_pcg64_integers(&g, 3);
        assert_true(v < 3);
        seen[v]++;
    }
    for (int k = 0; k < 3; k++)
        assert_in_range(seen[k], 850, 1150);
    assert_int_equal(tq_pcg64_integers(&g, 1), 0);
}

/* large seeds use two 32-bit entropy words: numpy 2.4.6's values (
 * SeedSequence(s).generate_state(4); Generator(PCG64(2**40 + 3)).random(), .integers(0, 1000,
 * size=5)) */
static void test_seedseq_two_words(void **state)
{
    (void)state;
    uint32_t a[4], b[4];
    tq_seedseq_generate_u32(a, 4, 5);
    tq_seedseq_generate_u32(b, 4, 5 + (1ULL << 32));
    assert_memory_not_equal(a, b, sizeof a);
    const uint32_t want_b[4] = {3796490668u, 4190198742u, 909250263u, 2986482496u};
    assert_memory_equal(b, want_b, sizeof want_b);
    tq_seedseq_generate_u32(a, 4, 12345);
    const uint32_t want_a[4] = {2688385916u, 3048105090u, 4196366895u, 3152189807u};
    assert_memory_equal(a, want_a, sizeof want_a);
    tq_pcg64 g;
    tq_pcg64_seed(&g, (1ULL << 40) + 3);
    assert_true(tq_pcg64_double(&g) == 0.7736560850714245);
    const uint32_t want_i[5] = {444, 995, 380, 473, 336};
    for (int k = 0; k < 5; k++)
        assert_int_equal(tq_pcg64_integers(&g, 1000), want_i[k]);
}

/* PCG32 is O'Neill's pcg32_srandom_r / pcg32_random_r: pcg32-demo's first outputs for
 * initstate 42, initseq 54 (what another implementation reproduces, tools/golden) */
static void test_pcg32_reference_values(void **state)
{
    (void)state;
    static const uint32_t want[6] = {0xa15c02b7u, 0x7b47f409u, 0xba1d3330u,
                                     0x83d2f293u, 0xbfa4784bu, 0xcbed606eu};
    tq_rng r;
    tq_rng_seed(&r, 42, 54);
    for (int k = 0; k < 6; k++)
        assert_int_equal(tq_rng_u32(&r), want[k]);
}

static void test_pcg32_reproducible_and_uniform(void **state)
{
    (void)state;
    tq_rng r1, r2, r3;
    tq_rng_seed(&r1, 123, 1);
    tq_rng_seed(&r2, 123, 1);
    tq_rng_seed(&r3, 123, 2);
    int same_stream_differs = 0;
    double sum = 0.0;
    for (int i = 0; i < 10000; i++) {
        uint32_t x = tq_rng_u32(&r1);
        assert_int_equal(x, tq_rng_u32(&r2));
        if (x != tq_rng_u32(&r3))
            same_stream_differs++;
        float f = tq_rng_f32(&r1);
        (void)tq_rng_f32(&r2);
        (void)tq_rng_f32(&r3);
        assert_true(f >= 0.0f && f < 1.0f);
        sum += (double)f;
        assert_true(tq_rng_below(&r1, 5) < 5);
        (void)tq_rng_below(&r2, 5);
        (void)tq_rng_below(&r3, 5);
    }
    assert_true(same_stream_differs > 9900);
    assert_float_equal(sum / 10000.0, 0.5, 0.01);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pcg64_numpy_check_values),
        cmocka_unit_test(test_pcg64_uniform_track_draws),
        cmocka_unit_test(test_pcg64_next32_buffering),
        cmocka_unit_test(test_pcg64_integers_in_range),
        cmocka_unit_test(test_seedseq_two_words),
        cmocka_unit_test(test_pcg32_reference_values),
        cmocka_unit_test(test_pcg32_reproducible_and_uniform),
    };
    return cmocka_run_group_tests_name("rng", tests, NULL, NULL);
}
