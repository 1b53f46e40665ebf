/* tinyq program — a pthreads pool implementing exec.h's parallel-for (the core has no threads). */
#ifndef TINYQ_THREADS_H
#define TINYQ_THREADS_H

#include "tinyq/exec.h"

typedef struct tq_pool tq_pool;

/* A pool for `threads` tasks at a time: threads - 1 workers plus the calling thread. NULL when
 * threads is out of 1..TQ_MAX_THREADS or a thread cannot be started. */
tq_pool *tq_pool_create(int threads);
void tq_pool_destroy(tq_pool *pool);

/* exec.h's tq_parallel_for_fn: task 0 runs on the caller, task t on worker t - 1. Workers
 * spin briefly after a job (the fast kernels hand out many small ones) and then sleep. */
void tq_pool_parallel_for(void *pool, tq_task_fn fn, void *arg, int ntasks);

/* The program's execution context: ex gets `kernels` (TQ_KERNELS_*) with `threads` tasks, and
 * *pool a pool when threads > 1 (else NULL; destroy it after the last use of ex). 0 with a
 * message 'tinyq CMD: ...' on stderr for threads out of 1..TQ_MAX_THREADS, threads > 1 with
 * the (serial) reference kernels, or threads that cannot start. */
int tq_exec_make(tq_exec *ex, tq_pool **pool, const char *cmd, int kernels, long threads);

/* The environment's TQ_ISA (generic, avx2 or avx512) lowers ex's instruction set below the
 * best this CPU runs, for the fast kernels only: avx2 on an AVX-512 CPU runs the AVX2 kernels
 * (the same bits), generic no x86 kernel (what a CPU without AVX2 runs: the portable GEMM in
 * the fast layouts, rounding unlike both FMA and kernels ref; memcheck runs it ~8x faster,
 * tests/valgrind-suite.sh). Unset or empty: unchanged. 0 with a
 * message 'tinyq CMD: ...' for an unknown name or one above what the CPU runs.
 * tq_exec_make applies it. */
int tq_exec_isa_env(tq_exec *ex, const char *cmd);

#endif /* TINYQ_THREADS_H */
