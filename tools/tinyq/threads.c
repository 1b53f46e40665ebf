/* tinyq program — pthreads pool for exec.h's parallel-for.
 *
 * Tasks are claimed, not assigned: the caller and the workers take task indices from one
 * atomic counter until none is left, so a worker the OS has not scheduled yet costs nothing
 * (the caller runs its share) and a loaded machine is never slower than serial. Which task
 * runs where does not change any result: the fast kernels give each task fixed outputs. The
 * counter word holds the job number and task count with the index, so a worker that wakes
 * late and claims from a newer job runs a task of that job, with that job's function. */
#include "threads.h"

#include <pthread.h>
#include <stdio.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define SPIN 20000 /* polls before a worker or the caller sleeps (tens of microseconds) */

struct tq_pool {
    int n; /* workers */
    pthread_t *th;
    pthread_mutex_t mu;
    pthread_cond_t work, done;
    atomic_uint gen;            /* job number, 16 bits used */
    atomic_uint_fast64_t slot;  /* gen << 48 | ntasks << 32 | next task index */
    atomic_int remaining;       /* tasks of the current job not finished */
    atomic_int stop;
    tq_task_fn fn;
    void *arg;
};

/* claims and runs tasks until the counter is past the task count; returns how many ran */
static void run_tasks(tq_pool *p)
{
    for (;;) {
        const uint64_t c = atomic_fetch_add(&p->slot, 1);
        const unsigned ntasks = (unsigned)(c >> 32) & 0xFFFFu, t = (unsigned)c;
        if (t >= ntasks)
            return;
        p->fn(p->arg, (int)t); /* fn and arg are this job's: it is not finished */
        if (atomic_fetch_sub(&p->remaining, 1) == 1) {
            pthread_mutex_lock(&p->mu);
            pthread_cond_signal(&p->done);
            pthread_mutex_unlock(&p->mu);
        }
    }
}

static void *worker(void *arg)
{
    tq_pool *p = arg;
    unsigned seen = atomic_load(&p->gen);
    for (;;) {
        int spins = 0;
        while (atomic_load(&p->gen) == seen && !atomic_load(&p->stop) && spins < SPIN)
            spins++;
        if (atomic_load(&p->gen) == seen && !atomic_load(&p->stop)) {
            pthread_mutex_lock(&p->mu);
            while (atomic_load(&p->gen) == seen && !atomic_load(&p->stop))
                pthread_cond_wait(&p->work, &p->mu);
            pthread_mutex_unlock(&p->mu);
        }
        if (atomic_load(&p->stop))
            return NULL;
        seen = atomic_load(&p->gen);
        run_tasks(p);
    }
}

tq_pool *tq_pool_create(int threads)
{
    if (threads < 1 || threads > TQ_MAX_THREADS)
        return NULL;
    tq_pool *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->th = calloc((size_t)threads, sizeof *p->th);
    if (!p->th) {
        free(p);
        return NULL;
    }
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->work, NULL);
    pthread_cond_init(&p->done, NULL);
    atomic_init(&p->gen, 0u);
    atomic_init(&p->slot, 0u); /* no tasks */
    atomic_init(&p->remaining, 0);
    atomic_init(&p->stop, 0);
    for (int i = 0; i < threads - 1; i++) {
        if (pthread_create(&p->th[i], NULL, worker, p)) {
            tq_pool_destroy(p);
            return NULL;
        }
        p->n++;
    }
    return p;
}

void tq_pool_destroy(tq_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    atomic_store(&p->stop, 1);
    pthread_cond_broadcast(&p->work);
    pthread_mutex_unlock(&p->mu);
    for (int i = 0; i < p->n; i++)
        pthread_join(p->th[i], NULL);
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->work);
    pthread_cond_destroy(&p->done);
    free(p->th);
    free(p);
}

void tq_pool_parallel_for(void *pool, tq_task_fn fn, void *arg, int ntasks)
{
    tq_pool *p = pool;
    if (ntasks <= 1 || p->n == 0 || ntasks > 0xFFFF) {
        for (int t = 0; t < ntasks; t++)
            fn(arg, t);
        return;
    }
    p->fn = fn, p->arg = arg;
    atomic_store(&p->remaining, ntasks);
    const unsigned g = (atomic_load(&p->gen) + 1u) & 0xFFFFu;
    atomic_store(&p->slot, (uint64_t)g << 48 | (uint64_t)ntasks << 32);
    pthread_mutex_lock(&p->mu);
    atomic_store(&p->gen, g);
    pthread_cond_broadcast(&p->work);
    pthread_mutex_unlock(&p->mu);
    run_tasks(p);
    int spins = 0;
    while (atomic_load(&p->remaining) > 0 && spins < SPIN)
        spins++;
    if (atomic_load(&p->remaining) > 0) {
        pthread_mutex_lock(&p->mu);
        while (atomic_load(&p->remaining) > 0)
            pthread_cond_wait(&p->done, &p->mu);
        pthread_mutex_unlock(&p->mu);
    }
}

int tq_exec_make(tq_exec *ex, tq_pool **pool, const char *cmd, int kernels, long threads)
{
    *pool = NULL;
    if (threads < 1 || threads > TQ_MAX_THREADS) {
        fprintf(stderr, "tinyq %s: --threads %ld is outside 1..%d\n", cmd, threads,
                TQ_MAX_THREADS);
        return 0;
    }
    if (kernels == TQ_KERNELS_REF && threads > 1) {
        fprintf(stderr, "tinyq %s: --threads %ld needs --kernels fast (the reference "
                        "kernels are serial)\n", cmd, threads);
        return 0;
    }
    if (threads > 1 && !(*pool = tq_pool_create((int)threads))) {
        fprintf(stderr, "tinyq %s: cannot start %ld threads\n", cmd, threads);
        return 0;
    }
    tq_status st = tq_exec_init(ex, kernels, (int)threads, tq_pool_parallel_for, *pool);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq %s: execution context: %s\n", cmd, tq_status_str(st));
        tq_pool_destroy(*pool);
        *pool = NULL;
        return 0;
    }
    if (!tq_exec_isa_env(ex, cmd)) {
        tq_pool_destroy(*pool);
        *pool = NULL;
        return 0;
    }
    return 1;
}

int tq_exec_isa_env(tq_exec *ex, const char *cmd)
{
    const char *v = getenv("TQ_ISA");
    if (!v || !*v || ex->kernels != TQ_KERNELS_FAST)
        return 1;
    int want = -1;
    for (int isa = TQ_ISA_GENERIC; isa <= TQ_ISA_AVX512; isa++)
        if (strcmp(v, tq_exec_isa_name(isa)) == 0)
            want = isa;
    if (want < 0) {
        fprintf(stderr, "tinyq %s: invalid value for TQ_ISA: '%s' (expected generic, avx2 or "
                        "avx512)\n", cmd, v);
        return 0;
    }
    if (want > ex->isa) {
        fprintf(stderr, "tinyq %s: TQ_ISA=%s: this CPU runs at most %s\n", cmd, v,
                tq_exec_isa_name(ex->isa));
        return 0;
    }
    ex->isa = want;
    return 1;
}
