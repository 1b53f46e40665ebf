/* tinyq tests — TD targets and TD loss (eq. 8): MSE and Huber values by hand, gradients by
 * finite differences (only the chosen action's Q gets one), argument errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/loss.h"
#include "util/nn_check.h"

static void test_td_target(void **state)
{
    (void)state;
    const float qn[6] = {1, 5, 2, -3, -1, -2};
    const float r[2] = {0.5f, 2.0f};
    const uint8_t done[2] = {0, 1};
    float t[2];
    tq_td_target_f32(t, qn, r, done, 0.9f, 2, 3);
    assert_true(t[0] == 0.5f + 0.9f * 5.0f);
    assert_true(t[1] == 2.0f); /* terminal: no bootstrap */
    const uint8_t live[2] = {0, 0};
    tq_td_target_f32(t, qn, r, live, 0.9f, 2, 3);
    assert_true(t[1] == 2.0f + 0.9f * -1.0f); /* max of all-negative row */
}

static void test_loss_by_hand(void **state)
{
    (void)state;
    /* d = (1.5 - 1, -2 - 1, 0.25 - 0) = (0.5, -3, 0.25) */
    const uint8_t a[3] = {0, 0, 1};
    const float q3[9] = {1.5f, 9, 9, -2, 9, 9, 9, 0.25f, 9};
    const float t[3] = {1, 1, 0};
    float loss, dq[9];
    assert_int_equal(tq_td_loss_f32(&loss, dq, q3, a, t, 3, 3, TQ_LOSS_MSE, 0), TQ_OK);
    assert_float_equal(loss, (0.25 + 9 + 0.0625) / 3, 1e-6);
    const float want_mse[9] = {2 * 0.5f / 3, 0, 0, 2 * -3.0f / 3, 0, 0, 0, 2 * 0.25f / 3, 0};
    for (int i = 0; i < 9; i++)
        assert_float_equal(dq[i], want_mse[i], 1e-7);
    assert_int_equal(tq_td_loss_f32(&loss, dq, q3, a, t, 3, 3, TQ_LOSS_HUBER, 1.0f), TQ_OK);
    assert_float_equal(loss, (0.125 + (3 - 0.5) + 0.03125) / 3, 1e-6);
    const float want_h[9] = {0.5f / 3, 0, 0, -1.0f / 3, 0, 0, 0, 0.25f / 3, 0};
    for (int i = 0; i < 9; i++)
        assert_float_equal(dq[i], want_h[i], 1e-7);
    /* delta 2: |d| = 3 -> 2 (3 - 1) = 4 */
    assert_int_equal(tq_td_loss_f32(&loss, NULL, q3, a, t, 3, 3, TQ_LOSS_HUBER, 2.0f), TQ_OK);
    assert_float_equal(loss, (0.125 + 4 + 0.03125) / 3, 1e-6);
}

static void test_loss_errors(void **state)
{
    (void)state;
    const float q[4] = {0, 0, 0, 0}, t[2] = {0, 0};
    const uint8_t bad[2] = {0, 2}, ok[2] = {0, 1};
    float loss;
    assert_int_equal(tq_td_loss_f32(&loss, NULL, q, bad, t, 2, 2, TQ_LOSS_MSE, 0), TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_f32(&loss, NULL, q, ok, t, 0, 2, TQ_LOSS_MSE, 0), TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_f32(&loss, NULL, q, ok, t, 2, 2, TQ_LOSS_HUBER, 0), TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_f32(&loss, NULL, q, ok, t, 2, 2, (tq_loss_kind)7, 1),
                     TQ_ERR_ARG);
    assert_int_equal(tq_td_loss_f32(NULL, NULL, q, ok, t, 2, 2, TQ_LOSS_MSE, 0), TQ_ERR_ARG);
}

typedef struct fd_ctx {
    float *q, *t;
    uint8_t *a;
    int n;
    tq_loss_kind kind;
} fd_ctx;

static double fd_loss(void *p)
{
    fd_ctx *c = p;
    float l;
    assert_int_equal(tq_td_loss_f32(&l, NULL, c->q, c->a, c->t, c->n, 5, c->kind, 1.0f), TQ_OK);
    return l;
}

static void test_loss_finite_differences(void **state)
{
    (void)state;
    enum { N = 16 };
    float q[N * 5], t[N], dq[N * 5];
    uint8_t a[N];
    tq_rng r;
    tq_rng_seed(&r, 41, 0);
    tqt_fill_uniform(q, N * 5, &r, -3, 3);
    tqt_fill_uniform(t, N, &r, -3, 3);
    for (int i = 0; i < N; i++) {
        a[i] = (uint8_t)tq_rng_below(&r, 5);
        /* Huber: keep |d| away from the delta = 1 switch point */
        float d = q[i * 5 + a[i]] - t[i];
        if (fabsf(fabsf(d) - 1.0f) < 0.05f)
            t[i] += 0.2f;
    }
    for (int k = 0; k < 2; k++) {
        fd_ctx c = {q, t, a, N, k ? TQ_LOSS_HUBER : TQ_LOSS_MSE};
        float l;
        assert_int_equal(tq_td_loss_f32(&l, dq, q, a, t, N, 5, c.kind, 1.0f), TQ_OK);
        assert_true(tqt_fd_check(q, N * 5, dq, fd_loss, &c, 1e-2f, N * 5, &r) < 1e-3);
        int nonzero = 0;
        for (int i = 0; i < N * 5; i++)
            nonzero += dq[i] != 0.0f;
        assert_int_equal(nonzero, N);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_td_target),
        cmocka_unit_test(test_loss_by_hand),
        cmocka_unit_test(test_loss_errors),
        cmocka_unit_test(test_loss_finite_differences),
    };
    return cmocka_run_group_tests_name("loss", tests, NULL, NULL);
}
