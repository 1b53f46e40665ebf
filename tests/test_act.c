/* tinyq tests — ReLU forward/backward (eq. 11, 44): values at and around the kink, in-place
 * use, and a finite-difference check away from the kink. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>

#include "tinyq/act.h"
#include "util/nn_check.h"

static void test_relu_values(void **state)
{
    (void)state;
    const float x[6] = {-2.0f, -0.0f, 0.0f, 1e-30f, 3.5f, -1e-30f};
    const float want[6] = {0.0f, 0.0f, 0.0f, 1e-30f, 3.5f, 0.0f};
    float y[6], dx[6];
    tq_relu_forward_f32(y, x, 6);
    assert_memory_equal(y, want, sizeof want);
    const float dy[6] = {1, 2, 3, 4, 5, 6};
    tq_relu_backward_f32(dx, dy, y, 6);
    const float wantd[6] = {0, 0, 0, 4, 5, 0}; /* derivative 0 at x = 0, as PyTorch */
    assert_memory_equal(dx, wantd, sizeof wantd);
    /* in place */
    float z[6] = {-2.0f, -0.0f, 0.0f, 1e-30f, 3.5f, -1e-30f};
    tq_relu_forward_f32(z, z, 6);
    assert_memory_equal(z, want, sizeof want);
    float d[6] = {1, 2, 3, 4, 5, 6};
    tq_relu_backward_f32(d, d, z, 6);
    assert_memory_equal(d, wantd, sizeof wantd);
    /* over the forward output, as tq_net_backward_f32 does */
    tq_relu_backward_f32(z, dy, z, 6);
    assert_memory_equal(z, wantd, sizeof wantd);
}

typedef struct fd_ctx {
    float *x, *y, *probe;
    size_t n;
} fd_ctx;

static double fd_loss(void *p)
{
    fd_ctx *c = p;
    tq_relu_forward_f32(c->y, c->x, c->n);
    double l = 0;
    for (size_t i = 0; i < c->n; i++)
        l += (double)c->y[i] * c->probe[i];
    return l;
}

static void test_relu_finite_differences(void **state)
{
    (void)state;
    enum { N = 301 };
    float x[N], y[N], probe[N], dx[N];
    tq_rng r;
    tq_rng_seed(&r, 31, 0);
    tqt_fill_uniform(x, N, &r, -1, 1);
    tqt_fill_uniform(probe, N, &r, -1, 1);
    for (size_t i = 0; i < N; i++) /* keep every input 0.05 away from the kink */
        x[i] = x[i] < 0 ? x[i] - 0.05f : x[i] + 0.05f;
    fd_ctx c = {x, y, probe, N};
    tq_relu_forward_f32(y, x, N);
    tq_relu_backward_f32(dx, probe, y, N);
    assert_true(tqt_fd_check(x, N, dx, fd_loss, &c, 1e-2f, N, &r) < 1e-4);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_relu_values),
        cmocka_unit_test(test_relu_finite_differences),
    };
    return cmocka_run_group_tests_name("act", tests, NULL, NULL);
}
