/* tinyq — int8 inference kernels in the TFLite / CMSIS-NN convention (integer only).
 *
 * Quantization: real = scale * (q - zero_point).
 *  - weights int8, symmetric (zero point 0), one scale per output channel, values -127..127;
 *  - activations int8 with a zero point; bias int32 with scale s_in * s_w[c] and zero point 0;
 *  - an output channel's int32 accumulator acc = kbias[c] + sum_k w[c][k] * x[k] is turned into
 *    int8 by tq_requant_s8 (TFLite's MultiplyByQuantizedMultiplier: SaturatingRoundingDoubling-
 *    HighMul by a Q31 multiplier, then RoundingDivideByPOT), plus the output zero point, then
 *    clamped to [act_min, act_max]; ReLU is folded into that range (act_min = zero point).
 *  - The input offset is folded into the bias once (tq_s8_fold_bias): kbias = bias -
 *    in_zp * sum_k w[c][k], so the kernels multiply raw int8 values; padding taps hold in_zp,
 *    i.e. real 0. Integer sums are exact, so every summation order gives the same bits: the
 *    portable C loops are the reference, and the __ARM_FEATURE_DSP paths (SXTB16 + SMLAD, built
 *    for Cortex-M4/M7/M33 unless TQ_S8_NO_DSP is defined) must and do agree bit for bit.
 *
 * Layouts are PyTorch's, batch 1: activations (C, H, W), conv weights (C_out, C_in, K, K), dense
 * weights (out, in). No call allocates, prints or keeps state; scratch is the caller's, sized by
 * the *_scratch_size_s8() queries (int8 elements = bytes). No float or double anywhere. */
#ifndef TINYQ_S8_H
#define TINYQ_S8_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/conv.h"

#ifdef __cplusplus
extern "C" {
#endif

/* TFLite requantization of one accumulator, about acc * mult * 2^(shift - 31): for shift > 0
 * acc << shift (saturated to int32), SaturatingRoundingDoublingHighMul by mult (acc * mult / 2^31
 * rounded half up, INT32_MIN * INT32_MIN saturating), then for shift < 0 RoundingDivideByPOT by -shift (half away from zero).
 * mult is a Q31 multiplier in [2^30, 2^31) (or 0), shift in
 * TQ_S8_SHIFT_MIN..TQ_S8_SHIFT_MAX (> 0: left shift, saturating at int32; < 0: right). */
#define TQ_S8_SHIFT_MIN (-31)
#define TQ_S8_SHIFT_MAX 7
int32_t tq_requant_s8(int32_t acc, int32_t mult, int32_t shift);

/* Requantization of a layer's output channels. */
typedef struct tq_s8_requant {
    const int32_t *mult;  /* (C_out) Q31 multipliers, 2^30..2^31-1, or 0 */
    const int32_t *shift; /* (C_out) TQ_S8_SHIFT_MIN..TQ_S8_SHIFT_MAX */
    int32_t out_zp;       /* output zero point, -128..127 */
    int32_t act_min;      /* clamp, -128 <= act_min <= act_max <= 127 (ReLU: out_zp) */
    int32_t act_max;
} tq_s8_requant;

/* kbias[c] = bias[c] - in_zp * sum_k w[c][k]: the accumulator start the kernels use. Computed
 * in 64 bits; a value outside int32 (a bad file) wraps, with no undefined behaviour, and
 * tq_net_s8_check refuses it. */
void tq_s8_fold_bias(int32_t *kbias,      /* (m) out */
                     const int32_t *bias, /* (m) TFLite int32 bias */
                     const int8_t *w,     /* (m, k) */
                     int32_t in_zp,       /* -128..127 */
                     int m, int k);

/* ---- convolution ------------------------------------------------------------------------ */

/* Output positions gathered per im2col step (partial im2col: the scratch holds this many
 * patches, so it stays small whatever the image size). */
#define TQ_CONV_S8_COLS 2

/* int8 elements (bytes) of scratch tq_conv_forward_s8 needs: TQ_CONV_S8_COLS patches of
 * C_in*K*K taps, one byte per tap, or on DSP targets two (patches widened to int16 there) with
 * each patch's taps rounded up to a multiple of 4.
 * The scratch must be 4-byte aligned. */
size_t tq_conv_scratch_size_s8(const tq_conv_shape *g);

/* y = requant(conv(x - in_zp, w) + bias): strided, zero-padded convolution (padding taps are
 * in_zp) of one sample. g must be valid (tq_conv_shape_valid; checked with TQ_ASSERT). The kernel gathers
 * TQ_CONV_S8_COLS patches at a time into scratch (contiguous, C_in*K*K taps each, (c, ki, kj)
 * order) and runs 2 patches x 2 filters per pass. */
void tq_conv_forward_s8(int8_t *y,               /* (C_out, H_out, W_out) */
                        int8_t *scratch,         /* (tq_conv_scratch_size_s8(g)) */
                        const int8_t *x,         /* (C_in, H, W) */
                        const int8_t *w,         /* (C_out, C_in, K, K) */
                        const int32_t *kbias,    /* (C_out) tq_s8_fold_bias(.., in_zp, ..) */
                        int32_t in_zp,           /* -128..127: the value of a padding tap */
                        const tq_s8_requant *rq, /* C_out channels */
                        const tq_conv_shape *g);

/* ---- dense ------------------------------------------------------------------------------ */

/* The same convolution with the output stored as int16 (the network's conv2 -> h2): rq's
 * out_zp, act_min and act_max lie in -32768..32767 here. Same scratch. */
void tq_conv_forward16_s8(int16_t *y,              /* (C_out, H_out, W_out) */
                          int8_t *scratch,         /* (tq_conv_scratch_size_s8(g)) */
                          const int8_t *x,         /* (C_in, H, W) */
                          const int8_t *w,         /* (C_out, C_in, K, K) */
                          const int32_t *kbias,    /* (C_out) tq_s8_fold_bias(.., in_zp, ..) */
                          int32_t in_zp,           /* -128..127: the value of a padding tap */
                          const tq_s8_requant *rq, /* C_out channels, int16 range */
                          const tq_conv_shape *g);

/* y = requant(W x + bias) (nn.Linear layout); no scratch. */
void tq_dense_forward_s8(int8_t *y,               /* (out) */
                         const int8_t *x,         /* (in) */
                         const int8_t *w,         /* (out, in) */
                         const int32_t *kbias,    /* (out) tq_s8_fold_bias */
                         const tq_s8_requant *rq, /* out channels */
                         int in, int out);

/* The raw int32 accumulators kbias + W x, not requantized (the network's last layer: the
 * Q-values keep 32 bits, so no greedy action is lost to int8 ties). */
void tq_dense_acc_s8(int32_t *y,            /* (out) */
                     const int8_t *x,       /* (in) */
                     const int8_t *w,       /* (out, in) */
                     const int32_t *kbias,  /* (out) */
                     int in, int out);

/* ---- wider last layers (the network's h3 and Q-values) ---------------------------------- */

/* y = requant(W x + bias) as tq_dense_forward_s8 but stored as int16: rq's out_zp, act_min
 * and act_max lie in -32768..32767 here. */
void tq_dense_forward16_s8(int16_t *y,               /* (out) */
                           const int8_t *x,          /* (in) */
                           const int8_t *w,          /* (out, in) */
                           const int32_t *kbias,     /* (out) tq_s8_fold_bias */
                           const tq_s8_requant *rq,  /* out channels */
                           int in, int out);

/* y = requant(W x + kbias) with int16 input (zero point 0: nothing to fold, kbias is the
 * TFLite bias), int8 weights and int16 output (rq as for tq_dense_forward16_s8): the
 * network's fc1 on int16 h2. The int32 sums are exact only if every row satisfies
 * |kbias[o]| + sum_k |w[o][k]| * |x[k]| <= INT32_MAX (the caller's bound: for the network,
 * x in 0..TQ_NET_S8_H2_MAX and tq_net_s8_check's per-row test; 2592 taps of 4095 * 127 are
 * 1,348,008,480). x must be 4-byte aligned (read in pairs on DSP targets). */
void tq_dense_forward16x16_s8(int16_t *y,              /* (out) */
                              const int16_t *x,        /* (in) */
                              const int8_t *w,         /* (out, in) */
                              const int32_t *kbias,    /* (out) */
                              const tq_s8_requant *rq, /* out channels, int16 range */
                              int in, int out);

/* Accumulators of int16 inputs and int16 weights scaled down by TQ_S8_ACC16_SHIFT bits:
 * y[o] = floor((bias[o] + sum_k w[o][k] x[k] + 2^(TQ_S8_ACC16_SHIFT-1)) / 2^TQ_S8_ACC16_SHIFT),
 * the exact int64 sum rounded half up to units of 2^TQ_S8_ACC16_SHIFT products. Weights in
 * -32767..32767 and in <= TQ_S8_ACC16_MAX_IN keep y inside int32 for any bias. */
#define TQ_S8_ACC16_SHIFT 8
#define TQ_S8_ACC16_MAX_IN 256
void tq_dense_acc16_s8(int32_t *y,           /* (out) */
                       const int16_t *x,     /* (in) */
                       const int16_t *w,     /* (out, in) */
                       const int32_t *bias,  /* (out) in units of one product w * x */
                       int in, int out);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_S8_H */
