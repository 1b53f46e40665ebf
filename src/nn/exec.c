/* tinyq — execution context: run-time choice of the fast kernels' instruction set. */
#include "tinyq/exec.h"

#include <stddef.h>

int tq_exec_detect_isa(void)
{
#if defined(__x86_64__) && defined(__GNUC__) && !defined(TQ_NO_FAST_KERNELS)
    /* reads the CPUID results libgcc keeps; nothing of ours is stored */
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f"))
        return TQ_ISA_AVX512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
        return TQ_ISA_AVX2;
#endif
    return TQ_ISA_GENERIC;
}

const char *tq_exec_isa_name(int isa)
{
    switch (isa) {
    case TQ_ISA_AVX512: return "avx512";
    case TQ_ISA_AVX2: return "avx2";
    default: return "generic";
    }
}

tq_status tq_exec_init(tq_exec *ex, int kernels, int threads, tq_parallel_for_fn parallel_for,
                       void *pool)
{
    if (!ex || (kernels != TQ_KERNELS_REF && kernels != TQ_KERNELS_FAST) || threads < 1 ||
        threads > TQ_MAX_THREADS || (threads > 1 && !parallel_for))
        return TQ_ERR_ARG;
    ex->kernels = kernels;
    ex->isa = kernels == TQ_KERNELS_FAST ? tq_exec_detect_isa() : TQ_ISA_GENERIC;
    ex->threads = threads;
    ex->parallel_for = parallel_for;
    ex->pool = pool;
    return TQ_OK;
}

int tq_exec_tasks(const tq_exec *ex)
{
    return ex && ex->kernels == TQ_KERNELS_FAST && ex->threads > 1 && ex->parallel_for
               ? ex->threads
               : 1;
}

tq_exec tq_exec_serial(const tq_exec *ex)
{
    tq_exec e = {TQ_KERNELS_REF, TQ_ISA_GENERIC, 1, NULL, NULL};
    if (ex)
        e = *ex, e.threads = 1, e.parallel_for = NULL, e.pool = NULL;
    return e;
}
