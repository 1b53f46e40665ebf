/* tinyq program — FMA-chain microbenchmark: one core's float32 peak per instruction mix.
 * 12 independent accumulator chains (more than FMA latency x throughput, 4 x 2, so the chains
 * never wait on each other), each step one vector FMA (or multiply + add) per chain. */
#include "peak.h"

#include <time.h>

/* this thread's CPU time: on a shared machine the wall clock counts the time other work held
 * the core (a loaded 2-core machine read half its AVX2 peak) */
static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

const char *tq_peak_name(int mix)
{
    static const char *const names[TQ_PEAK_COUNT] = {"avx512_fma", "avx2_fma", "sse_fma",
                                                     "sse_mul_add"};
    return mix >= 0 && mix < TQ_PEAK_COUNT ? names[mix] : "?";
}

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>

#define CHAINS(T, ZERO, OP, X, Y)                                                                  \
    T a0 = ZERO, a1 = ZERO, a2 = ZERO, a3 = ZERO, a4 = ZERO, a5 = ZERO;                            \
    T a6 = ZERO, a7 = ZERO, a8 = ZERO, a9 = ZERO, a10 = ZERO, a11 = ZERO;                          \
    for (long i = 0; i < iters; i++) {                                                             \
        a0 = OP(a0, X, Y), a1 = OP(a1, X, Y), a2 = OP(a2, X, Y), a3 = OP(a3, X, Y);                \
        a4 = OP(a4, X, Y), a5 = OP(a5, X, Y), a6 = OP(a6, X, Y), a7 = OP(a7, X, Y);                \
        a8 = OP(a8, X, Y), a9 = OP(a9, X, Y), a10 = OP(a10, X, Y), a11 = OP(a11, X, Y);            \
        __asm__ volatile("" : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5));         \
        __asm__ volatile("" : "+x"(a6), "+x"(a7), "+x"(a8), "+x"(a9), "+x"(a10), "+x"(a11));       \
    }                                                                                              \
    T s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11;                             \
    float out[sizeof(T) / sizeof(float)];                                                          \
    __builtin_memcpy(out, &s, sizeof out);                                                         \
    return out[0];

#define FMA512(a, x, y) _mm512_fmadd_ps(a, x, y)
#define FMA256(a, x, y) _mm256_fmadd_ps(a, x, y)
#define FMA128(a, x, y) _mm_fmadd_ps(a, x, y)
#define MULADD128(a, x, y) _mm_add_ps(_mm_mul_ps(a, x), y)

__attribute__((target("avx512f"))) static float run512(long iters, float v)
{
    const __m512 x = _mm512_set1_ps(v), y = _mm512_set1_ps(1e-7f);
    CHAINS(__m512, _mm512_set1_ps(1.0f), FMA512, x, y)
}
__attribute__((target("avx2,fma"))) static float run256(long iters, float v)
{
    const __m256 x = _mm256_set1_ps(v), y = _mm256_set1_ps(1e-7f);
    CHAINS(__m256, _mm256_set1_ps(1.0f), FMA256, x, y)
}
__attribute__((target("fma"))) static float run128(long iters, float v)
{
    const __m128 x = _mm_set1_ps(v), y = _mm_set1_ps(1e-7f);
    CHAINS(__m128, _mm_set1_ps(1.0f), FMA128, x, y)
}
static float run128ma(long iters, float v)
{
    const __m128 x = _mm_set1_ps(v), y = _mm_set1_ps(1e-7f);
    CHAINS(__m128, _mm_set1_ps(1.0f), MULADD128, x, y)
}

double tq_peak_gflops(int mix)
{
    __builtin_cpu_init();
    int lanes;
    float (*run)(long, float);
    switch (mix) {
    case TQ_PEAK_AVX512_FMA:
        if (!__builtin_cpu_supports("avx512f"))
            return 0.0;
        run = run512, lanes = 16;
        break;
    case TQ_PEAK_AVX2_FMA:
        if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma"))
            return 0.0;
        run = run256, lanes = 8;
        break;
    case TQ_PEAK_SSE_FMA:
        if (!__builtin_cpu_supports("fma"))
            return 0.0;
        run = run128, lanes = 4;
        break;
    case TQ_PEAK_SSE_MULADD:
        run = run128ma, lanes = 4;
        break;
    default:
        return 0.0;
    }
    const long iters = 2000000; /* 24 M vector operations: ~10-40 ms */
    double best = 0.0;
    volatile float sink = 0.0f;
    sink += run(iters / 10, 0.999f); /* warm-up: clocks and the wider units up */
    for (int r = 0; r < 3; r++) {
        double t0 = now_s();
        sink += run(iters, 0.999f);
        double g = 12.0 * 2.0 * lanes * (double)iters / (now_s() - t0) / 1e9;
        if (g > best)
            best = g;
    }
    (void)sink;
    return best;
}
#else
double tq_peak_gflops(int mix)
{
    (void)mix;
    return 0.0;
}
#endif
