/* tinyq — private: the int8 dot-product blocks and requantization shared by conv_s8.c,
 * dense_s8.c and net_s8.c (integer only). Plain C, or SXTB16 + SMLAD where the target has the
 * DSP extension (Cortex-M4/M7/M33), unless TQ_S8_NO_DSP is defined. Both give the same sums
 * (integer addition is exact in any order). */
#ifndef TINYQ_S8_DOT_H
#define TINYQ_S8_DOT_H

#include <stdint.h>
#include <string.h>

#include "tinyq/config.h"
#include "tinyq/s8.h"

#if defined(__ARM_FEATURE_DSP) && __ARM_FEATURE_DSP && !defined(TQ_S8_NO_DSP)
#include <arm_acle.h>
#define TQ_S8_DSP 1
#else
#define TQ_S8_DSP 0
#endif

/* Bytes per tap of a gathered conv patch: the DSP path widens patches to int16 once so the
 * inner loop feeds SMLAD without sign-extending the input (pairs (x0, x2), (x1, x3) of every
 * 4 taps, matching SXTB16 of the weights and SXTB16 ROR 8); plain C keeps int8. */
#define TQ_S8_PATCH_BYTES (TQ_S8_DSP ? 2 : 1)

/* TFLite requantization (see tq_requant_s8), inline for the kernels' output loops; shift in
 * TQ_S8_SHIFT_MIN..TQ_S8_SHIFT_MAX (tq_net_s8_check / the public entry checks it) */
static inline int32_t tq_s8_requant_inline(int32_t acc, int32_t mult, int32_t shift)
{
    if (shift > 0) {
        int64_t v = (int64_t)acc * ((int64_t)1 << shift);
        acc = v > INT32_MAX ? INT32_MAX : v < INT32_MIN ? INT32_MIN : (int32_t)v;
    }
    /* SaturatingRoundingDoublingHighMul: gemmlowp's (ab + nudge) / 2^31 with the nudge
     * 2^30 or 1 - 2^30 by sign and C's truncating division equals floor((ab + 2^30) / 2^31)
     * for every ab (for ab < 0 the truncation is a ceiling, and ceil((ab + 1 - 2^30) / 2^31)
     * = floor((ab + 2^30) / 2^31)), i.e. one add and an arithmetic shift */
    int32_t r;
    if (acc == INT32_MIN && mult == INT32_MIN)
        r = INT32_MAX;
    else
        r = (int32_t)(((int64_t)acc * (int64_t)mult + ((int64_t)1 << 30)) >> 31);
    if (shift >= 0)
        return r;
    /* RoundingDivideByPOT; >> of a negative value is arithmetic on every compiler the
     * project targets (GCC, Clang) */
    int e = (int)-shift;
    int32_t mask = (int32_t)(((uint32_t)1 << e) - 1u);
    int32_t remainder = r & mask;
    int32_t threshold = (mask >> 1) + (r < 0 ? 1 : 0);
    return (r >> e) + (remainder > threshold ? 1 : 0);
}

/* requant + zero point + clamp of output channel c; clamped before the zero point is added
 * (to act_min - out_zp .. act_max - out_zp, both within +-65535), so a saturated requant
 * result plus the zero point cannot overflow int32 */
static inline int32_t tq_s8_out32(int32_t acc, const tq_s8_requant *rq, int c)
{
    int32_t v = tq_s8_requant_inline(acc, rq->mult[c], rq->shift[c]);
    int32_t lo = rq->act_min - rq->out_zp, hi = rq->act_max - rq->out_zp;
    v = v < lo ? lo : v;
    v = v > hi ? hi : v;
    return v + rq->out_zp;
}

static inline int8_t tq_s8_out(int32_t acc, const tq_s8_requant *rq, int c)
{
    return (int8_t)tq_s8_out32(acc, rq, c);
}

/* an int16 result into a workspace of any declared type */
static inline void tq_s8_put16(int16_t *y, size_t i, int32_t v)
{
    int16_t h = (int16_t)v;
    memcpy(y + i, &h, sizeof h);
}

#if TQ_S8_DSP
/* 4 bytes from any address (the M4 does unaligned LDR) */
static inline uint32_t tq_s8_ld4(const void *p)
{
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}

static inline void tq_s8_st4(void *p, uint32_t v)
{
    memcpy(p, &v, 4);
}

/* SXTB16 of v rotated right by 8: bytes 1 and 3 sign-extended (one instruction) */
static inline uint32_t tq_s8_sxtb16_ror8(uint32_t v)
{
    uint32_t r;
    __asm("sxtb16 %0, %1, ror #8" : "=r"(r) : "r"(v));
    return r;
}

/* int8 x[0..n) -> the int16 patch layout: per 4 taps (x0, x2), (x1, x3); a tail of n % 4
 * taps in plain order. dst may start kk bytes before src (the in-place widening of
 * conv_s8.c): every write stays behind the reads still to come. */
static inline void tq_s8_widen(int16_t *dst, const int8_t *src, int n)
{
    int t = 0;
    for (; t + 4 <= n; t += 4) {
        uint32_t v = tq_s8_ld4(src + t);
        uint32_t lo = __sxtb16(v), hi = tq_s8_sxtb16_ror8(v);
        tq_s8_st4(dst + t, lo);
        tq_s8_st4(dst + t + 2, hi);
    }
    for (; t < n; t++)
        dst[t] = src[t];
}
#endif

#if TQ_S8_DSP
typedef int16_t tq_s8_patch; /* a gathered tap */
#else
typedef int8_t tq_s8_patch;
#endif

#if TQ_S8_DSP
/* a word of a gathered patch (4-byte aligned int16 pairs; may alias the int8 scratch) */
typedef uint32_t __attribute__((may_alias, aligned(4))) tq_s8_word;
/* two such words at once (one LDRD, which needs 4-byte alignment only) */
typedef uint64_t __attribute__((may_alias, aligned(4))) tq_s8_dword;

/* 4 taps of the patch words a (patch 0) and a + pitch/2 (patch 1) against weights w
 * (filter 0) and w + n (filter 1) */
#define TQ_S8_STEP_2X2(a, pitch, w, n)                                                       \
    do {                                                                                     \
        uint32_t wa = tq_s8_ld4(w), wb = tq_s8_ld4((w) + (n));                               \
        uint32_t wa02 = __sxtb16(wa), wa13 = tq_s8_sxtb16_ror8(wa);                          \
        uint32_t wb02 = __sxtb16(wb), wb13 = tq_s8_sxtb16_ror8(wb);                          \
        uint64_t xx = *(const tq_s8_dword *)(const void *)(a);                               \
        uint32_t x0 = (uint32_t)xx, x1 = (uint32_t)(xx >> 32);                               \
        s00 = __smlad(x0, wa02, s00);                                                        \
        s01 = __smlad(x0, wb02, s01);                                                        \
        s00 = __smlad(x1, wa13, s00);                                                        \
        s01 = __smlad(x1, wb13, s01);                                                        \
        xx = *(const tq_s8_dword *)(const void *)((a) + (pitch) / 2);                        \
        x0 = (uint32_t)xx, x1 = (uint32_t)(xx >> 32);                                        \
        s10 = __smlad(x0, wa02, s10);                                                        \
        s11 = __smlad(x0, wb02, s11);                                                        \
        s10 = __smlad(x1, wa13, s10);                                                        \
        s11 = __smlad(x1, wb13, s11);                                                        \
    } while (0)
#endif

/* Taps between the starts of two gathered patches: n rounded up to a multiple of 4 on DSP
 * targets (so the second patch's words are aligned too), n in plain C. */
static inline int tq_s8_patch_pitch(int n)
{
    return TQ_S8_DSP ? (n + 3) & ~3 : n;
}

/* acc[j][i] += sum_t a_j[t] * w_i[t], t < n, for the two patches a0 and a1 = a0 + pitch
 * (pitch = tq_s8_patch_pitch(n); laid out as TQ_S8_PATCH_BYTES says, 4-byte aligned) and the
 * two filters w0 = w, w1 = w + n. Inlined with a constant n (the network's 256 taps) every
 * offset is an immediate. */
static inline void tq_s8_dot_2x2(int32_t acc[2][2], const tq_s8_patch *a0, const int8_t *w,
                                 int n)
{
    int32_t s00 = acc[0][0], s01 = acc[0][1], s10 = acc[1][0], s11 = acc[1][1];
    const int pitch = tq_s8_patch_pitch(n);
    const tq_s8_patch *a1 = a0 + pitch;
    const int8_t *w1 = w + n;
    int t = 0;
#if TQ_S8_DSP
    const tq_s8_word *pa = (const tq_s8_word *)(const void *)a0;
#if defined(__GNUC__) && defined(__thumb2__)
    if (n == 256) {
        /* the network's layers (256 taps, pitch 256: patch 1 at +512 bytes, filter 1 at +256):
         * GCC schedules the C step below with all loads first and spills two accumulators
         * (48 instructions per 32 MACs); written out, 4 taps x 2 patches x 2 filters are 16
         * instructions: LDRD of both patches' words, per filter LDR + 2 SXTB16 + 4 SMLAD,
         * 8 taps a round (36 instructions per 32 MACs with the loop) */
        const int8_t *pw = w, *end = w + 256;
        do {
            uint32_t x0, x1, y0, y1, wv, we;
#define TQ_S8_ASM_4TAPS(PA, PB, WA, WB)                                                        \
    __asm("ldrd   %[x0], %[x1], [%[pa], #" PA "]\n\t"                                         \
          "ldrd   %[y0], %[y1], [%[pa], #" PB "]\n\t"                                         \
          "ldr    %[wv], [%[pw], #" WA "]\n\t"                                                \
          "sxtb16 %[we], %[wv]\n\t"                                                           \
          "sxtb16 %[wv], %[wv], ror #8\n\t"                                                   \
          "smlad  %[s00], %[x0], %[we], %[s00]\n\t"                                           \
          "smlad  %[s10], %[y0], %[we], %[s10]\n\t"                                           \
          "smlad  %[s00], %[x1], %[wv], %[s00]\n\t"                                           \
          "smlad  %[s10], %[y1], %[wv], %[s10]\n\t"                                           \
          "ldr    %[wv], [%[pw], #" WB "]\n\t"                                                \
          "sxtb16 %[we], %[wv]\n\t"                                                           \
          "sxtb16 %[wv], %[wv], ror #8\n\t"                                                   \
          "smlad  %[s01], %[x0], %[we], %[s01]\n\t"                                           \
          "smlad  %[s11], %[y0], %[we], %[s11]\n\t"                                           \
          "smlad  %[s01], %[x1], %[wv], %[s01]\n\t"                                           \
          "smlad  %[s11], %[y1], %[wv], %[s11]"                                                 \
          : [s00] "+r"(s00), [s01] "+r"(s01), [s10] "+r"(s10), [s11] "+r"(s11),                \
            [x0] "=&r"(x0), [x1] "=&r"(x1), [y0] "=&r"(y0), [y1] "=&r"(y1), [wv] "=&r"(wv),    \
            [we] "=&r"(we)                                                                     \
          : [pa] "r"(pa), [pw] "r"(pw)                                                         \
          : "memory")
            TQ_S8_ASM_4TAPS("0", "512", "0", "256");
            TQ_S8_ASM_4TAPS("8", "520", "4", "260");
#undef TQ_S8_ASM_4TAPS
            pa += 4;
            pw += 8;
        } while (pw != end);
        t = 256;
    }
#endif
    for (; t + 8 <= n; t += 8, pa += 4) {
        TQ_S8_STEP_2X2(pa, pitch, w + t, n);
        TQ_S8_STEP_2X2(pa + 2, pitch, w + t + 4, n);
    }
    for (; t + 4 <= n; t += 4, pa += 2)
        TQ_S8_STEP_2X2(pa, pitch, w + t, n);
#endif
    for (; t < n; t++) {
        int32_t x0 = a0[t], x1 = a1[t], u = w[t], v = w1[t];
        s00 += x0 * u;
        s01 += x0 * v;
        s10 += x1 * u;
        s11 += x1 * v;
    }
    acc[0][0] = s00, acc[0][1] = s01, acc[1][0] = s10, acc[1][1] = s11;
}

/* s + sum_t a[t] * w[t], t < n, a one patch */
static inline int32_t tq_s8_dot_patch(int32_t s, const tq_s8_patch *a, const int8_t *w, int n)
{
    int t = 0;
#if TQ_S8_DSP
    for (; t + 4 <= n; t += 4) {
        uint32_t u = tq_s8_ld4(w + t);
        s = __smlad(tq_s8_ld4(a + t), __sxtb16(u), s);
        s = __smlad(tq_s8_ld4(a + t + 2), tq_s8_sxtb16_ror8(u), s);
    }
#endif
    for (; t < n; t++)
        s += (int32_t)a[t] * (int32_t)w[t];
    return s;
}

/* s + sum_t a[t] * w[t], t < n, both int8 */
static inline int32_t tq_s8_dot_1(int32_t s, const int8_t *a, const int8_t *w, int n)
{
    int t = 0;
#if TQ_S8_DSP
    for (; t + 4 <= n; t += 4) {
        uint32_t x = tq_s8_ld4(a + t), u = tq_s8_ld4(w + t);
        s = __smlad(__sxtb16(x), __sxtb16(u), s);
        s = __smlad(tq_s8_sxtb16_ror8(x), tq_s8_sxtb16_ror8(u), s);
    }
#endif
    for (; t < n; t++)
        s += (int32_t)a[t] * (int32_t)w[t];
    return s;
}

#endif /* TINYQ_S8_DOT_H */
