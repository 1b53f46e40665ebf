/* tinyq tests — the program's pthreads pool (tools/tinyq/threads.c), the parallel-for of
 * exec.h: every task of every job runs exactly once, more tasks than threads included, and
 * the network's fast kernels on real threads give the bits of the serial run. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "../tools/tinyq/threads.h"
#include "tinyq/net.h"

typedef struct count_job {
    atomic_int hits[16];
    atomic_int total;
} count_job;

static void count_task(void *arg, int t)
{
    count_job *j = arg;
    atomic_fetch_add(&j->hits[t], 1);
    atomic_fetch_add(&j->total, 1);
}

static void test_each_task_once(void **state)
{
    (void)state;
    for (int threads = 1; threads <= 4; threads++) {
        tq_pool *p = tq_pool_create(threads);
        assert_non_null(p);
        for (int job = 0; job < 3000; job++) {
            count_job j;
            const int ntasks = 1 + job % 9; /* up to 9 tasks, more than the threads */
            for (int t = 0; t < 16; t++)
                atomic_init(&j.hits[t], 0);
            atomic_init(&j.total, 0);
            tq_pool_parallel_for(p, count_task, &j, ntasks);
            /* all done on return, each once */
            assert_int_equal(atomic_load(&j.total), ntasks);
            for (int t = 0; t < 16; t++)
                assert_int_equal(atomic_load(&j.hits[t]), t < ntasks ? 1 : 0);
        }
        tq_pool_destroy(p);
    }
    assert_null(tq_pool_create(0));
    assert_null(tq_pool_create(TQ_MAX_THREADS + 1));
}

/* forward, backward and the batch-1 forward with the fast kernels: 2 real threads = serial */
static void test_net_threads_same_bits(void **state)
{
    (void)state;
    const int n = 8;
    float *params = malloc(TQ_NET_N_PARAMS * sizeof *params);
    float *g1 = malloc(TQ_NET_N_PARAMS * sizeof *g1), *g2 = malloc(TQ_NET_N_PARAMS * sizeof *g2);
    float *ws = malloc(tq_net_train_ws_size_f32() * sizeof *ws);
    float *iws = malloc(tq_net_infer_ws_size_f32() * sizeof *iws);
    float *x = malloc((size_t)n * TQ_NET_IN_SIZE * sizeof *x);
    assert_non_null(params && g1 && g2 && ws && iws && x);
    tq_rng r;
    tq_rng_seed(&r, 3, 1);
    tq_net_init_f32(params, &r);
    for (size_t i = 0; i < (size_t)n * TQ_NET_IN_SIZE; i++)
        x[i] = (float)tq_rng_below(&r, 256) / 255.0f;
    float dq[8 * 5], q1[8 * 5], q2[8 * 5], a1[5], a2[5];
    for (int i = 0; i < n * 5; i++)
        dq[i] = tq_rng_f32(&r) - 0.5f;
    tq_pool *p = tq_pool_create(2);
    assert_non_null(p);
    tq_exec serial, par;
    assert_int_equal(tq_exec_init(&serial, TQ_KERNELS_FAST, 1, NULL, NULL), TQ_OK);
    assert_int_equal(tq_exec_init(&par, TQ_KERNELS_FAST, 2, tq_pool_parallel_for, p), TQ_OK);
    const tq_exec *ex[2] = {&serial, &par};
    float *q[2] = {q1, q2}, *g[2] = {g1, g2}, *a[2] = {a1, a2};
    for (int k = 0; k < 2; k++) {
        assert_int_equal(tq_net_forward_ex_f32(q[k], ws, params, x, n, ex[k]), TQ_OK);
        assert_int_equal(tq_net_backward_ex_f32(g[k], ws, params, x, dq, n, ex[k]), TQ_OK);
        assert_int_equal(tq_net_infer_ex_f32(a[k], iws, params, x, ex[k]), TQ_OK);
    }
    assert_memory_equal(q1, q2, sizeof q1);
    assert_memory_equal(g1, g2, TQ_NET_N_PARAMS * sizeof *g1);
    assert_memory_equal(a1, a2, sizeof a1);
    tq_pool_destroy(p);
    free(params), free(g1), free(g2), free(ws), free(iws), free(x);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_each_task_once),
        cmocka_unit_test(test_net_threads_same_bits),
    };
    return cmocka_run_group_tests_name("threads", tests, NULL, NULL);
}
