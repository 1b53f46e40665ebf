/* tinyq program — one core's float32 peak, measured: independent FMA chains (bench nn). */
#ifndef TINYQ_PEAK_H
#define TINYQ_PEAK_H

/* instruction mixes whose peak can be measured */
enum { TQ_PEAK_AVX512_FMA, TQ_PEAK_AVX2_FMA, TQ_PEAK_SSE_FMA, TQ_PEAK_SSE_MULADD, TQ_PEAK_COUNT };

/* name of a mix, e.g. "avx512_fma" */
const char *tq_peak_name(int mix);

/* GFLOP/s of one thread running 12 independent chains of the mix (an FMA = 2 FLOPs, a
 * multiply then add = 2 FLOPs in 2 instructions), the best of a few runs of ~20 ms each;
 * 0 when this CPU (or build) cannot run the mix. */
double tq_peak_gflops(int mix);

#endif /* TINYQ_PEAK_H */
