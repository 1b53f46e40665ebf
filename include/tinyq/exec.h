/* tinyq — execution context: which kernels the network calls use and how many threads.
 *
 * The core has no threads and no global state. A host that wants the fast kernels or more
 * than one thread fills a tq_exec and passes it by pointer to the `_ex` calls
 * (tq_net_forward_ex_f32, tq_gemm_ex_f32, ...). NULL means the portable reference kernels,
 * serial: the functions without `_ex` are exactly that.
 *
 *   ref   the portable plain-C / generic-vector kernels, multiply then add, no FMA: the same
 *         bits on every host and on the microcontroller build. Always serial.
 *   fast  FMA micro-kernels chosen for the CPU at hand (AVX-512 or AVX2+FMA on x86-64, picked
 *         at run time by tq_exec_init; on other CPUs the reference kernels), split over up to
 *         `threads` tasks of the host's parallel-for. Results agree with ref to rounding (the
 *         tests state the tolerances). Every output element is summed in one fixed order
 *         whatever the thread count and vector width (threads split the outputs, never a
 *         sum), so the AVX2 and AVX-512 kernels give identical bits, and so do 1 and N
 *         threads.
 *
 * Threads: parallel_for(pool, fn, arg, ntasks) must call fn(arg, t) once for every t in
 * 0..ntasks-1 (in any order, on any threads, ntasks <= threads) and return when all calls
 * have returned. The tasks write disjoint memory. pool is the host's, passed back untouched.
 * tools/tinyq/threads.c is a pthreads implementation. */
#ifndef TINYQ_EXEC_H
#define TINYQ_EXEC_H

#include "tinyq/config.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* kernel families */
#define TQ_KERNELS_REF 0
#define TQ_KERNELS_FAST 1

/* instruction sets of the fast kernels (ordered: a CPU that runs one runs the ones below) */
#define TQ_ISA_GENERIC 0 /* no fast kernel: the reference kernels run */
#define TQ_ISA_AVX2 1    /* x86-64 AVX2 + FMA, 256-bit */
#define TQ_ISA_AVX512 2  /* x86-64 AVX-512F, 512-bit */

typedef void (*tq_task_fn)(void *arg, int task);
typedef void (*tq_parallel_for_fn)(void *pool, tq_task_fn fn, void *arg, int ntasks);

typedef struct tq_exec {
    int kernels;       /* TQ_KERNELS_REF or TQ_KERNELS_FAST */
    int isa;           /* TQ_ISA_*: what the fast kernels use; tq_exec_init sets the best the
                          CPU runs, a caller may lower it (tests run every path) */
    int threads;       /* tasks the fast kernels split work into, 1..TQ_MAX_THREADS */
    tq_parallel_for_fn parallel_for; /* required when threads > 1, else unused (may be NULL) */
    void *pool;        /* passed to parallel_for */
} tq_exec;

/* The best TQ_ISA_* this CPU runs (TQ_ISA_GENERIC off x86-64 or in a build without the fast
 * kernels). */
int tq_exec_detect_isa(void);

/* Name of an ISA ("generic", "avx2", "avx512"). */
const char *tq_exec_isa_name(int isa);

/* ex = kernels (TQ_KERNELS_*), the best ISA of this CPU, threads tasks through parallel_for.
 * TQ_ERR_ARG for an unknown kernel family, threads outside 1..TQ_MAX_THREADS, or threads > 1
 * without parallel_for. */
tq_status tq_exec_init(tq_exec *ex, int kernels, int threads, tq_parallel_for_fn parallel_for,
                       void *pool);

/* Tasks a split of work into parallel-for calls may use: ex->threads when ex asks for the
 * fast kernels with more than one thread (and a parallel_for), else 1 (NULL included). */
int tq_exec_tasks(const tq_exec *ex);

/* ex's kernels on one thread (no parallel_for): what a task of a parallel-for passes to the
 * kernels it calls. NULL gives the reference kernels. */
tq_exec tq_exec_serial(const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_EXEC_H */
