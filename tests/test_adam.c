/* tinyq tests — Adam (eq. 45-49) against the formulas evaluated in double, and global
 * gradient-norm clipping against torch.nn.utils.clip_grad_norm_'s rule. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/adam.h"
#include "util/nn_check.h"
#include "util/tasks.h"

static void test_defaults(void **state)
{
    (void)state;
    tq_adam_config c = tq_adam_default_config();
    assert_true(c.lr == 1e-4f && c.beta1 == 0.9f && c.beta2 == 0.999f && c.eps == 1e-8f);
}

/* five steps with changing gradients, in float, against the same recursion in double */
static void test_adam_matches_double_formula(void **state)
{
    (void)state;
    enum { N = 257 };
    float p[N], m[N], v[N], g[N];
    double pd[N], md[N], vd[N], sd[N]; /* sd: same average of |g|, the scale of m */
    tq_rng r;
    tq_rng_seed(&r, 51, 0);
    tqt_fill_uniform(p, N, &r, -1, 1);
    for (int i = 0; i < N; i++)
        pd[i] = p[i], m[i] = v[i] = 0, md[i] = vd[i] = sd[i] = 0;
    tq_adam_config cfg = tq_adam_default_config();
    cfg.lr = 1e-2f; /* large enough that the parameter changes are well above rounding */
    uint32_t step = 0;
    for (int t = 1; t <= 5; t++) {
        tqt_fill_uniform(g, N, &r, -1, 1);
        for (int i = 0; i < N; i++) /* spread gradient magnitudes over 1e-6 .. 1 */
            g[i] *= powf(10.0f, -(float)(i % 7));
        assert_int_equal(tq_adam_step_f32(p, m, v, &step, g, N, &cfg), TQ_OK);
        assert_int_equal(step, (uint32_t)t);
        /* the formulas with the config's float betas, in double */
        double b1 = cfg.beta1, b2 = cfg.beta2;
        for (int i = 0; i < N; i++) {
            md[i] = b1 * md[i] + (1 - b1) * g[i];
            sd[i] = b1 * sd[i] + (1 - b1) * fabs(g[i]);
            vd[i] = b2 * vd[i] + (1 - b2) * (double)g[i] * g[i];
            double mh = md[i] / (1 - pow(b1, t)), vh = vd[i] / (1 - pow(b2, t));
            pd[i] -= (double)cfg.lr * mh / (sqrt(vh) + (double)cfg.eps);
        }
        for (int i = 0; i < N; i++) {
            /* m can cancel to near 0: its error is relative to the gradients averaged in */
            assert_true(fabs(m[i] - md[i]) <= 1e-5 * sd[i]);
            assert_true(fabs(v[i] - vd[i]) <= 1e-5 * fabs(vd[i]) + 1e-20);
            /* parameter error relative to the learning rate (the size of one update) */
            assert_true(fabs(p[i] - pd[i]) <= 1e-4 * 1e-2 * t);
        }
    }
}

static void test_adam_first_step_is_lr_sign(void **state)
{
    (void)state;
    float p[3] = {1, 1, 1}, m[3] = {0}, v[3] = {0};
    const float g[3] = {0.3f, -2.0f, 1e-3f};
    uint32_t step = 0;
    tq_adam_config cfg = tq_adam_default_config();
    assert_int_equal(tq_adam_step_f32(p, m, v, &step, g, 3, &cfg), TQ_OK);
    assert_float_equal(p[0], 1 - 1e-4, 1e-7);
    assert_float_equal(p[1], 1 + 1e-4, 1e-7);
    assert_float_equal(p[2], 1 - 1e-4 * (1e-3 / (1e-3 + 1e-8)), 1e-7);
    cfg.beta1 = 1.0f;
    assert_int_equal(tq_adam_step_f32(p, m, v, &step, g, 3, &cfg), TQ_ERR_ARG);
    cfg = tq_adam_default_config();
    cfg.eps = 0;
    assert_int_equal(tq_adam_step_f32(p, m, v, &step, g, 3, &cfg), TQ_ERR_ARG);
    assert_int_equal(step, 1);
    /* the step counter would wrap: refused, nothing changes */
    cfg = tq_adam_default_config();
    step = UINT32_MAX;
    const float p_before[3] = {p[0], p[1], p[2]};
    assert_int_equal(tq_adam_step_f32(p, m, v, &step, g, 3, &cfg), TQ_ERR_RANGE);
    assert_true(step == UINT32_MAX);
    assert_memory_equal(p, p_before, sizeof p_before);
    assert_int_equal(tq_adam_step_f32(NULL, m, v, &step, g, 3, &cfg), TQ_ERR_ARG);
}

static void test_grad_norm_and_clip(void **state)
{
    (void)state;
    enum { N = 5000 };
    static float g[N], g0[N];
    tq_rng r;
    tq_rng_seed(&r, 52, 0);
    tqt_fill_uniform(g, N, &r, -1, 1);
    double ss = 0;
    for (int i = 0; i < N; i++)
        ss += (double)g[i] * g[i], g0[i] = g[i];
    double norm = sqrt(ss);
    assert_float_equal(tq_grad_norm_f32(g, N), norm, 1e-6 * norm);
    /* above the limit: scaled by max / (norm + 1e-6) */
    float before = tq_clip_grad_norm_f32(g, N, 10.0f);
    assert_float_equal(before, norm, 1e-6 * norm);
    double coef = 10.0 / (norm + 1e-6);
    for (int i = 0; i < N; i++)
        assert_float_equal(g[i], g0[i] * coef, 1e-6);
    assert_float_equal(tq_grad_norm_f32(g, N), 10.0, 1e-4);
    /* below the limit: untouched */
    for (int i = 0; i < N; i++)
        g[i] = g0[i];
    tq_clip_grad_norm_f32(g, N, 1000.0f);
    assert_memory_equal(g, g0, sizeof g);
    assert_true(tq_grad_norm_f32(g, 0) == 0.0f);
    /* a NaN gradient: the norm says so, grad is left as it is */
    g[7] = NAN;
    for (int i = 0; i < N; i++)
        g0[i] = g[i];
    assert_true(isnan(tq_clip_grad_norm_f32(g, N, 1.0f)));
    assert_memory_equal(g, g0, sizeof g);
}

/* split into 3 tasks: the same bits as the serial step, every element updated */
static void test_adam_split_same_bits(void **state)
{
    (void)state;
    const size_t n = 10007; /* not a multiple of the 16-element task alignment */
    float *p[2], *m[2], *v[2], *g = malloc(n * sizeof *g);
    assert_non_null(g);
    tq_rng r;
    tq_rng_seed(&r, 8, 0);
    for (size_t i = 0; i < n; i++)
        g[i] = tq_rng_f32(&r) - 0.5f;
    uint32_t step[2] = {0, 0};
    int calls = 0;
    tq_exec ex;
    assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 3, tqt_reverse_for, &calls), TQ_OK);
    const tq_adam_config cfg = tq_adam_default_config();
    for (int k = 0; k < 2; k++) {
        p[k] = calloc(n, sizeof *p[k]), m[k] = calloc(n, sizeof *m[k]);
        v[k] = calloc(n, sizeof *v[k]);
        assert_non_null(p[k] && m[k] && v[k]);
        for (int s = 0; s < 3; s++)
            assert_int_equal(tq_adam_step_ex_f32(p[k], m[k], v[k], &step[k], g, n, &cfg,
                                                 k ? &ex : NULL),
                             TQ_OK);
    }
    assert_int_equal(calls, 3);
    assert_memory_equal(p[0], p[1], n * sizeof *g);
    assert_memory_equal(m[0], m[1], n * sizeof *g);
    assert_memory_equal(v[0], v[1], n * sizeof *g);
    for (size_t i = 0; i < n; i++)
        assert_true(p[1][i] != 0.0f); /* every element stepped */
    for (int k = 0; k < 2; k++)
        free(p[k]), free(m[k]), free(v[k]);
    free(g);
}

/* the norm and the clipping on 3 tasks (reverse order): the serial calls' bits, over one
 * and over two rounds of block sums, and serial below the size that pays for tasks */
static void test_clip_split_same_bits(void **state)
{
    (void)state;
    const size_t sizes[3] = {677429, 100003, 5000}; /* the network; one round; serial */
    const int want_calls[3] = {3, 2, 0};            /* 2 norm rounds + scaling; 1 + 1; none */
    float *g = malloc(sizes[0] * sizeof *g), *h = malloc(sizes[0] * sizeof *h);
    assert_non_null(g);
    assert_non_null(h);
    tq_rng r;
    tq_rng_seed(&r, 9, 0);
    for (size_t i = 0; i < sizes[0]; i++)
        g[i] = tq_rng_f32(&r) - 0.5f;
    for (int k = 0; k < 3; k++) {
        const size_t n = sizes[k];
        int calls = 0;
        tq_exec ex;
        assert_int_equal(tq_exec_init(&ex, TQ_KERNELS_FAST, 3, tqt_reverse_for, &calls), TQ_OK);
        float a = tq_grad_norm_f32(g, n), b = tq_grad_norm_ex_f32(g, n, &ex);
        assert_memory_equal(&a, &b, sizeof a);
        memcpy(h, g, n * sizeof *g);
        const float max_norm = 0.5f * a;
        a = tq_clip_grad_norm_f32(g, n, max_norm);
        calls = 0;
        b = tq_clip_grad_norm_ex_f32(h, n, max_norm, &ex);
        assert_int_equal(calls, want_calls[k]);
        assert_memory_equal(&a, &b, sizeof a);
        assert_memory_equal(g, h, n * sizeof *g); /* clipped, and alike */
        assert_float_equal(tq_grad_norm_f32(h, n), max_norm, 1e-4 * max_norm);
    }
    free(g);
    free(h);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_adam_matches_double_formula),
        cmocka_unit_test(test_adam_first_step_is_lr_sign),
        cmocka_unit_test(test_grad_norm_and_clip),
        cmocka_unit_test(test_adam_split_same_bits),
        cmocka_unit_test(test_clip_split_same_bits),
    };
    return cmocka_run_group_tests_name("adam", tests, NULL, NULL);
}
