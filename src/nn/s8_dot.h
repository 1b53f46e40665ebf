/* tinyq — private: the int8 dot-product blocks shared by conv_s8.c and dense_s8.c (integer
 * only). Plain C, or SXTB16 + SMLAD where the target has the DSP extension: four int8 pairs
 * per two SMLADs. Both give the same sums (integer addition is exact). */
#ifndef TINYQ_S8_DOT_H
#define TINYQ_S8_DOT_H

#include <stdint.h>
#include <string.h>

#include "tinyq/s8.h"

#if defined(__ARM_FEATURE_DSP) && __ARM_FEATURE_DSP && !defined(TQ_S8_NO_DSP)
#include <arm_acle.h>
#define TQ_S8_DSP 1
#else
#define TQ_S8_DSP 0
#endif

#if TQ_S8_DSP
/* 4 bytes from any address (the M4 does unaligned LDR) */
static inline uint32_t tq_s8_ld4(const int8_t *p)
{
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}
#endif

/* acc[j][i] += sum_t a_j[t] * w_i[t] for patches a0, a1 and filters w0, w1, t < n */
static inline void tq_s8_dot_2x2(int32_t acc[2][2], const int8_t *a0, const int8_t *a1,
                                 const int8_t *w0, const int8_t *w1, int n)
{
    int32_t s00 = acc[0][0], s01 = acc[0][1], s10 = acc[1][0], s11 = acc[1][1];
    int t = 0;
#if TQ_S8_DSP
    for (; t + 4 <= n; t += 4) {
        uint32_t wa = tq_s8_ld4(w0 + t), wb = tq_s8_ld4(w1 + t);
        int32_t wa02 = (int32_t)__sxtb16(wa), wa13 = (int32_t)__sxtb16(__ror(wa, 8));
        int32_t wb02 = (int32_t)__sxtb16(wb), wb13 = (int32_t)__sxtb16(__ror(wb, 8));
        uint32_t x = tq_s8_ld4(a0 + t);
        int32_t x02 = (int32_t)__sxtb16(x), x13 = (int32_t)__sxtb16(__ror(x, 8));
        s00 = __smlad(x02, wa02, s00);
        s00 = __smlad(x13, wa13, s00);
        s01 = __smlad(x02, wb02, s01);
        s01 = __smlad(x13, wb13, s01);
        x = tq_s8_ld4(a1 + t);
        x02 = (int32_t)__sxtb16(x);
        x13 = (int32_t)__sxtb16(__ror(x, 8));
        s10 = __smlad(x02, wa02, s10);
        s10 = __smlad(x13, wa13, s10);
        s11 = __smlad(x02, wb02, s11);
        s11 = __smlad(x13, wb13, s11);
    }
#endif
    for (; t < n; t++) {
        int32_t x0 = a0[t], x1 = a1[t], u = w0[t], v = w1[t];
        s00 += x0 * u;
        s01 += x0 * v;
        s10 += x1 * u;
        s11 += x1 * v;
    }
    acc[0][0] = s00, acc[0][1] = s01, acc[1][0] = s10, acc[1][1] = s11;
}

/* sum_t a[t] * w[t], t < n */
static inline int32_t tq_s8_dot_1(int32_t s, const int8_t *a, const int8_t *w, int n)
{
    int t = 0;
#if TQ_S8_DSP
    for (; t + 4 <= n; t += 4) {
        uint32_t x = tq_s8_ld4(a + t), u = tq_s8_ld4(w + t);
        s = __smlad((int32_t)__sxtb16(x), (int32_t)__sxtb16(u), s);
        s = __smlad((int32_t)__sxtb16(__ror(x, 8)), (int32_t)__sxtb16(__ror(u, 8)), s);
    }
#endif
    for (; t < n; t++)
        s += (int32_t)a[t] * (int32_t)w[t];
    return s;
}

/* requant + zero point + clamp of output channel c */
static inline int8_t tq_s8_out(int32_t acc, const tq_s8_requant *rq, int c)
{
    int32_t v = tq_requant_s8(acc, rq->mult[c], rq->shift[c]) + rq->out_zp;
    v = v < rq->act_min ? rq->act_min : v;
    v = v > rq->act_max ? rq->act_max : v;
    return (int8_t)v;
}

#endif /* TINYQ_S8_DOT_H */
