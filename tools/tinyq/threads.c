/* tinyq program — pthreads pool for exec.h's parallel-for. */
#include "threads.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>

#define SPIN 20000 /* polls before a worker or the caller sleeps (tens of microseconds) */

struct tq_pool {
    int n; /* workers */
    pthread_t *th;
    pthread_mutex_t mu;
    pthread_cond_t work, done;
    atomic_uint gen;     /* incremented per job */
    atomic_int pending;  /* workers that have not finished the current job */
    atomic_int stop;
    tq_task_fn fn;
    void *arg;
    int ntasks;
};

typedef struct worker_arg {
    tq_pool *p;
    int index;
} worker_arg;

static void *worker(void *wa)
{
    tq_pool *p = ((worker_arg *)wa)->p;
    const int task = ((worker_arg *)wa)->index + 1;
    free(wa);
    unsigned seen = 0;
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
        if (task < p->ntasks)
            p->fn(p->arg, task);
        if (atomic_fetch_sub(&p->pending, 1) == 1) {
            pthread_mutex_lock(&p->mu);
            pthread_cond_signal(&p->done);
            pthread_mutex_unlock(&p->mu);
        }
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
    atomic_init(&p->pending, 0);
    atomic_init(&p->stop, 0);
    for (int i = 0; i < threads - 1; i++) {
        worker_arg *wa = malloc(sizeof *wa);
        if (!wa || (wa->p = p, wa->index = i, pthread_create(&p->th[i], NULL, worker, wa))) {
            free(wa);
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
    if (ntasks <= 1 || p->n == 0) {
        for (int t = 0; t < ntasks; t++)
            fn(arg, t);
        return;
    }
    p->fn = fn, p->arg = arg, p->ntasks = ntasks;
    atomic_store(&p->pending, p->n);
    pthread_mutex_lock(&p->mu);
    atomic_fetch_add(&p->gen, 1u);
    pthread_cond_broadcast(&p->work);
    pthread_mutex_unlock(&p->mu);
    fn(arg, 0);
    for (int t = p->n + 1; t < ntasks; t++) /* more tasks than threads: the rest here */
        fn(arg, t);
    int spins = 0;
    while (atomic_load(&p->pending) > 0 && spins < SPIN)
        spins++;
    if (atomic_load(&p->pending) > 0) {
        pthread_mutex_lock(&p->mu);
        while (atomic_load(&p->pending) > 0)
            pthread_cond_wait(&p->done, &p->mu);
        pthread_mutex_unlock(&p->mu);
    }
}
