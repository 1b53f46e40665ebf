/* tinyq — int8 dense layer (integer only): four output rows per pass share each input word. */
#include "tinyq/config.h"
#include "tinyq/s8.h"

#include <string.h>

#include "s8_dot.h"

#if TQ_S8_DSP
/* 4 taps of rows w0..w3 at tap t against the input pairs x02 = (x0, x2), x13 = (x1, x3) */
#define TQ_S8_4ROWS(x02_in, x13_in, t)                                                        \
    do {                                                                                      \
        uint32_t x02 = (x02_in), x13 = (x13_in), u = tq_s8_ld4(w0 + (t));                    \
        s0 = __smlad(x02, __sxtb16(u), s0);                                                   \
        s0 = __smlad(x13, tq_s8_sxtb16_ror8(u), s0);                                          \
        u = tq_s8_ld4(w1 + (t));                                                              \
        s1 = __smlad(x02, __sxtb16(u), s1);                                                   \
        s1 = __smlad(x13, tq_s8_sxtb16_ror8(u), s1);                                          \
        u = tq_s8_ld4(w2 + (t));                                                              \
        s2 = __smlad(x02, __sxtb16(u), s2);                                                   \
        s2 = __smlad(x13, tq_s8_sxtb16_ror8(u), s2);                                          \
        u = tq_s8_ld4(w3 + (t));                                                              \
        s3 = __smlad(x02, __sxtb16(u), s3);                                                   \
        s3 = __smlad(x13, tq_s8_sxtb16_ror8(u), s3);                                          \
    } while (0)

#if defined(__GNUC__) && defined(__thumb2__)
/* fc1's written-out loop (2592 taps, 4 rows): GCC's schedule of the C loop is 30
 * instructions per 16 MACs; with post-indexed loads (rows 1 and 3 at +2592 from rows 0 and 2,
 * i.e. +2588 after the increment) it is 24: per 4 taps 3 instructions that leave the input
 * pairs (x0, x2), (x1, x3) in xe, xo (XIN), per row LDR + 2 SXTB16 + 2 SMLAD; 8 taps a round */
#define TQ_S8_ASM_FC_ROW(P, OFF, S)                                                            \
    "ldr    %[v], [%[" P "]" OFF "\n\t"                                                         \
    "sxtb16 %[we], %[v]\n\t"                                                                  \
    "sxtb16 %[v], %[v], ror #8\n\t"                                                           \
    "smlad  %[" S "], %[xe], %[we], %[" S "]\n\t"                                               \
    "smlad  %[" S "], %[xo], %[v], %[" S "]\n\t"
#define TQ_S8_ASM_FC_4TAPS(XIN)                                                                \
    XIN TQ_S8_ASM_FC_ROW("pa", "], #4", "s0") TQ_S8_ASM_FC_ROW("pa", ", #2588]", "s1")         \
        TQ_S8_ASM_FC_ROW("pb", "], #4", "s2") TQ_S8_ASM_FC_ROW("pb", ", #2588]", "s3")
/* int8 input: LDR + 2 SXTB16 */
#define TQ_S8_ASM_X8                                                                           \
    "ldr    %[v], [%[px]], #4\n\t"                                                            \
    "sxtb16 %[xe], %[v]\n\t"                                                                  \
    "sxtb16 %[xo], %[v], ror #8\n\t"
/* int16 input (4-byte aligned): LDRD of (x0, x1), (x2, x3), then PKHBT / PKHTB */
#define TQ_S8_ASM_X16                                                                          \
    "ldrd   %[v], %[we], [%[px]], #8\n\t"                                                     \
    "pkhbt  %[xe], %[v], %[we], lsl #16\n\t"                                                  \
    "pkhtb  %[xo], %[we], %[v], asr #16\n\t"
#define TQ_S8_ASM_FC_LOOP(XIN)                                                                 \
    do {                                                                                       \
        const int8_t *pa = w0, *pb = w2;                                                       \
        uint32_t v, xe, xo, we;                                                                \
        do {                                                                                   \
            __asm(TQ_S8_ASM_FC_4TAPS(XIN) TQ_S8_ASM_FC_4TAPS(XIN)                              \
                  : [s0] "+r"(s0), [s1] "+r"(s1), [s2] "+r"(s2), [s3] "+r"(s3),                \
                    [px] "+r"(px), [pa] "+r"(pa), [pb] "+r"(pb), [v] "=&r"(v),                 \
                    [xe] "=&r"(xe), [xo] "=&r"(xo), [we] "=&r"(we)                             \
                  :                                                                            \
                  : "memory");                                                                 \
        } while (px != end);                                                                   \
    } while (0)
#endif
#endif

/* int8 input: one word is 4 taps, SXTB16 and SXTB16 ROR 8 give the pairs */
#define DENSE_ACC_NAME dense_acc
#define DENSE_ACC_XT int8_t
#define DENSE_ACC_ASM_X TQ_S8_ASM_X8
#define DENSE_ACC_PAIRS(x, t, x02, x13)                                                        \
    do {                                                                                       \
        uint32_t v_ = tq_s8_ld4((x) + (t));                                                    \
        (x02) = __sxtb16(v_), (x13) = tq_s8_sxtb16_ror8(v_);                                   \
    } while (0)
#define DENSE_ACC_X1(x, t) ((int32_t)(x)[t])
#define DENSE_ACC_ROW(s, x, wr, in) tq_s8_dot_1((s), (x), (wr), (in))
#include "dense_s8_acc.h"

void tq_dense_acc_s8(int32_t *y, const int8_t *x, const int8_t *w, const int32_t *kbias,
                     int in, int out)
{
    TQ_ASSERT(y && x && w && kbias && in >= 1 && out >= 1);
    dense_acc(y, x, w, kbias, in, out);
}

/* requantized rows, stored as int8 (y8) or int16 (y16) */
static void dense_requant(int8_t *y8, int16_t *y16, const int8_t *x, const int8_t *w,
                          const int32_t *kbias, const tq_s8_requant *rq, int in, int out)
{
    for (int o0 = 0; o0 < out; o0 += 4) {
        int32_t acc[4];
        int n = out - o0 < 4 ? out - o0 : 4;
        dense_acc(acc, x, w + (size_t)o0 * (size_t)in, kbias + o0, in, n);
        for (int j = 0; j < n; j++) {
            if (y8) {
                y8[o0 + j] = tq_s8_out(acc[j], rq, o0 + j);
                continue;
            }
            tq_s8_put16(y16, (size_t)(o0 + j), tq_s8_out32(acc[j], rq, o0 + j));
        }
    }
}

void tq_dense_forward_s8(int8_t *y, const int8_t *x, const int8_t *w, const int32_t *kbias,
                         const tq_s8_requant *rq, int in, int out)
{
    TQ_ASSERT(y && x && w && kbias && rq && in >= 1 && out >= 1);
    dense_requant(y, NULL, x, w, kbias, rq, in, out);
}

void tq_dense_forward16_s8(int16_t *y, const int8_t *x, const int8_t *w, const int32_t *kbias,
                           const tq_s8_requant *rq, int in, int out)
{
    TQ_ASSERT(y && x && w && kbias && rq && in >= 1 && out >= 1);
    TQ_ASSERT(rq->act_min >= INT16_MIN && rq->act_max <= INT16_MAX &&
              rq->act_min <= rq->act_max && rq->out_zp >= INT16_MIN && rq->out_zp <= INT16_MAX);
    dense_requant(NULL, y, x, w, kbias, rq, in, out);
}

/* x[t] of an int16 vector in a workspace of any declared type */
static inline int32_t ld16(const int16_t *x, int t)
{
    int16_t v;
    memcpy(&v, x + t, sizeof v);
    return v;
}

/* int16 input: the words (x0, x1), (x2, x3) repacked to the pairs (x0, x2), (x1, x3) by
 * PKHBT / PKHTB on DSP targets: the same 3 instructions per 4 taps of input as the int8
 * path's LDR + 2 SXTB16 (LDRD + 2 PKH), shared by 4 rows */
static int32_t dense_row_x16(int32_t s, const int16_t *x, const int8_t *wr, int in)
{
    for (int t = 0; t < in; t++)
        s += ld16(x, t) * (int32_t)wr[t];
    return s;
}
#define DENSE_ACC_NAME dense_acc_x16
#define DENSE_ACC_XT int16_t
#define DENSE_ACC_ASM_X TQ_S8_ASM_X16
#define DENSE_ACC_PAIRS(x, t, x02, x13)                                                        \
    do {                                                                                       \
        uint32_t a_ = tq_s8_ld4((x) + (t)), b_ = tq_s8_ld4((x) + (t) + 2);                     \
        (x02) = (a_ & 0xFFFFu) | (b_ << 16), (x13) = (a_ >> 16) | (b_ & 0xFFFF0000u);          \
    } while (0)
#define DENSE_ACC_X1(x, t) ld16((x), (t))
#define DENSE_ACC_ROW(s, x, wr, in) dense_row_x16((s), (x), (wr), (in))
#include "dense_s8_acc.h"

void tq_dense_forward16x16_s8(int16_t *y, const int16_t *x, const int8_t *w,
                              const int32_t *kbias, const tq_s8_requant *rq, int in, int out)
{
    TQ_ASSERT(y && x && w && kbias && rq && in >= 1 && out >= 1);
    TQ_ASSERT(((uintptr_t)(const void *)x & 3u) == 0);
    TQ_ASSERT(rq->act_min >= INT16_MIN && rq->act_max <= INT16_MAX &&
              rq->act_min <= rq->act_max && rq->out_zp >= INT16_MIN && rq->out_zp <= INT16_MAX);
    const tq_s8_requant rql = *rq; /* the int16 stores (may alias) cannot change it */
    for (int o0 = 0; o0 < out; o0 += 4) {
        int32_t acc[4];
        int n = out - o0 < 4 ? out - o0 : 4;
        dense_acc_x16(acc, x, w + (size_t)o0 * (size_t)in, kbias + o0, in, n);
        for (int j = 0; j < n; j++)
            tq_s8_put16(y, (size_t)(o0 + j), tq_s8_out32(acc[j], &rql, o0 + j));
    }
}

void tq_dense_acc16_s8(int32_t *y, const int16_t *x, const int16_t *w, const int32_t *bias,
                       int in, int out)
{
    TQ_ASSERT(y && x && w && bias && in >= 1 && in <= TQ_S8_ACC16_MAX_IN && out >= 1);
    for (int o = 0; o < out; o++) {
        const int16_t *wr = w + (size_t)o * (size_t)in;
        int64_t s = 0;
        for (int k = 0; k < in; k++) {
            int16_t xv;
            memcpy(&xv, &x[k], sizeof xv); /* x may sit in an int8 workspace */
            s += (int32_t)xv * (int32_t)wr[k];
        }
        s += bias[o];
        /* floor division by 2^SHIFT of s + 2^(SHIFT-1) (an arithmetic shift on the targets
         * the project builds for, as in s8_dot.h) */
        y[o] = (int32_t)((s + ((int64_t)1 << (TQ_S8_ACC16_SHIFT - 1))) >> TQ_S8_ACC16_SHIFT);
    }
}
