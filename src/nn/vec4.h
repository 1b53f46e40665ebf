/* tinyq — private: 4-float GCC generic vectors and a 4 x 4 transpose through registers, shared
 * by the GEMM's packing (gemm_f32.c) and the convolution's space-to-depth (conv_f32.c). Only
 * moves floats: the same bits as a scalar copy. */
#ifndef TINYQ_VEC4_H
#define TINYQ_VEC4_H

#if defined(__GNUC__)
#include <stddef.h>
#include <string.h>

typedef float tq_v4f __attribute__((vector_size(16)));
typedef int tq_v4i __attribute__((vector_size(16)));

/* dst[r * lddst + i] = lane r of row i, for r, i < 4 (rows already in registers) */
static inline void tq_transpose4_v(float *dst, size_t lddst, tq_v4f r0, tq_v4f r1, tq_v4f r2,
                                   tq_v4f r3)
{
    const tq_v4i lo = {0, 4, 1, 5}, hi = {2, 6, 3, 7};
    const tq_v4i even = {0, 1, 4, 5}, odd = {2, 3, 6, 7};
    tq_v4f t0 = __builtin_shuffle(r0, r1, lo), t1 = __builtin_shuffle(r2, r3, lo);
    tq_v4f t2 = __builtin_shuffle(r0, r1, hi), t3 = __builtin_shuffle(r2, r3, hi);
    tq_v4f o0 = __builtin_shuffle(t0, t1, even), o1 = __builtin_shuffle(t0, t1, odd);
    tq_v4f o2 = __builtin_shuffle(t2, t3, even), o3 = __builtin_shuffle(t2, t3, odd);
    memcpy(dst, &o0, sizeof o0);
    memcpy(dst + lddst, &o1, sizeof o1);
    memcpy(dst + 2 * lddst, &o2, sizeof o2);
    memcpy(dst + 3 * lddst, &o3, sizeof o3);
}

/* dst[r * lddst + i] = src[i * ldsrc + r] for r, i < 4 */
static inline void tq_transpose4(float *restrict dst, size_t lddst, const float *restrict src,
                                 size_t ldsrc)
{
    tq_v4f r0, r1, r2, r3;
    memcpy(&r0, src, sizeof r0);
    memcpy(&r1, src + ldsrc, sizeof r1);
    memcpy(&r2, src + 2 * ldsrc, sizeof r2);
    memcpy(&r3, src + 3 * ldsrc, sizeof r3);
    tq_transpose4_v(dst, lddst, r0, r1, r2, r3);
}
#endif

#endif /* TINYQ_VEC4_H */
