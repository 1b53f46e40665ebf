/* tinyq — float <-> int8 conversion and calibration for the int8 network (net_s8.h).
 *
 * Scales (real = scale * (q - zero_point)):
 *  - input: scale 1/255, zero point -128, q = round(255 x) - 128: a gray level g/255 becomes
 *    exactly g - 128;
 *  - weights: symmetric, scale max|w| / 127 per output channel (conv1, conv2, fc1); fc2
 *    int16, scale max|w| / 32767 for the whole tensor; round half away from zero;
 *  - h1 (after ReLU): zero point -128, scale r / 255 where r is the calibrated range:
 *    the `percentile` quantile of the layer's positive activations over the calibration
 *    stacks (float forward, two passes: maxima, then a histogram of TQ_QUANT_BINS bins);
 *  - h2 (after ReLU): int16 with 12 bits, zero point 0, scale r / TQ_NET_S8_H2_MAX (4095)
 *    with r calibrated as h1's;
 *  - h3 (after ReLU): int16, zero point 0, scale max / 32767 with max the largest activation
 *    seen in calibration (16 bits need no clipping);
 *  - bias: int32, scale s_in * s_w[c]; multipliers s_in * s_w[c] / s_out as TFLite's
 *    QuantizeMultiplier (Q31 + shift);
 *  - Q-values: fc2's accumulators q (tq_dense_acc16_s8), Q = q * q_scale, q_scale =
 *    s_h3 * s_w(fc2) * 2^TQ_S8_ACC16_SHIFT.
 * Calibration data must be real observation stacks (tinyq rollout --stacks), not noise. */
#ifndef TINYQ_QUANT_H
#define TINYQ_QUANT_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net.h"
#include "tinyq/net_s8.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_QUANT_BINS 2048 /* histogram bins per activation, over [0, layer maximum] */
#define TQ_QUANT_H3_MAX 32767  /* h3 (int16) of the largest calibrated activation */
#define TQ_QUANT_FC2_MAX 32767 /* fc2's int16 weight of max|w| */

typedef struct tq_quant_config {
    /* Fraction of h1's and h2's positive activations that their range covers unclipped
     * (the rest saturate at 127, h2's at 4095). Range (0.5, 1]; 1 = the maximum. Default 0.9999. */
    double percentile;
} tq_quant_config;

tq_quant_config tq_quant_default_config(void);

/* The float scales of an int8 network (the integer parameters are in tq_net_s8). */
typedef struct tq_net_s8_scales {
    float in, h1, h2, h3;    /* activation scales (zero points in tq_net_s8) */
    float conv1_w[16], conv2_w[32], fc1_w[256];
    float fc2_w;             /* one scale for fc2's (int16) weights */
    float q;                 /* Q-value of one accumulator step: h3 * fc2_w * 2^8 */
} tq_net_s8_scales;

/* Calibration state: activation ranges of h1, h2, h3 from observation stacks, and optionally
 * the input second moments GPTQ rounding needs (tq_quant_calib_use_hessian). */
typedef struct tq_quant_calib {
    int pass;                          /* 0: maxima, 1: histograms */
    float max[3];                      /* largest activation of h1, h2, h3 (pass 0) */
    uint32_t hist[3][TQ_QUANT_BINS];   /* positive activations per bin of [0, max] (pass 1) */
    uint64_t positive[3];              /* positive activations counted in pass 1 */
    uint64_t stacks[2];                /* stacks seen in each pass */
    double *hess;                      /* NULL, or (tq_quant_hessian_size_f64()): pass 1 adds
                                          sum x x^T of conv1's and conv2's patches and of fc1's
                                          input (lower triangles of 256^2, 256^2, 2592^2) */
} tq_quant_calib;

void tq_quant_calib_init(tq_quant_calib *c);

/* ---- GPTQ weight rounding (Frantar et al. 2022, "GPTQ: accurate post-training quantization
 * for generative pre-trained transformers", Algorithm 1 without lazy batches) ---------------
 * Rounds the int8 weights of conv1, conv2 and fc1 one input column at a time (in index
 * order; GPTQ's "act order", largest Hessian diagonal first, measured no better here), each
 * time moving the rounding error onto the columns not yet rounded so that the layer's output on
 * the calibration inputs changes least (error weighted by H = sum x x^T, damped by 1 % of its
 * mean diagonal). The per-channel scales, biases and multipliers stay those of
 * tq_quant_net_s8, so the int8 network's format and kernels are unchanged. */

/* doubles of the Hessian buffer: 2 * 256^2 + 2592^2 */
size_t tq_quant_hessian_size_f64(void);

/* Makes pass 1 of c accumulate the Hessians into h (zeroed here); call before pass 1. */
void tq_quant_calib_use_hessian(tq_quant_calib *c, double *h /* (tq_quant_hessian_size_f64()) */);

/* doubles of tq_quant_gptq_s8's workspace: 2592^2 + 256 * 2592 + 2592 */
size_t tq_quant_gptq_ws_size_f64(void);

/* Replaces m's conv1, conv2 and fc1 weights (quantized by tq_quant_net_s8 from the same
 * params and c) by GPTQ's; consumes c's Hessians (overwritten). TQ_ERR_STATE if c has no
 * Hessians or its passes are not done; TQ_ERR_RANGE if a damped Hessian is not positive
 * definite (non-finite inputs). */
tq_status tq_quant_gptq_s8(tq_net_s8 *m,
                           double *ws,            /* (tq_quant_gptq_ws_size_f64()) */
                           const float *params,   /* (TQ_NET_N_PARAMS) */
                           const tq_net_s8_scales *s, /* tq_quant_net_s8's */
                           tq_quant_calib *c);

/* GPTQ of one layer, exposed for the tests: w (rows, n) row-major is rounded to q with row
 * scales scale[] (q = clamp(round(w' / scale), -127, 127) for the error-corrected w'); h is the
 * lower triangle of sum x x^T (n, n) (overwritten); ws holds n^2 + rows * n + n doubles.
 * Column i's weights do not move the others when h[i][i] is 0 (an input never seen). */
tq_status tq_quant_gptq_layer(int8_t *q,             /* (rows, n) */
                              double *ws,            /* (n * n + rows * n + n) */
                              double *h,             /* (n, n) */
                              const float *w,        /* (rows, n) */
                              const float *scale,    /* (rows) */
                              int rows, int n);

/* Floats of workspace tq_quant_calib_observe needs. */
size_t tq_quant_calib_ws_size_f32(void);

/* Runs the float network on one stack and records its activations in the current pass.
 * TQ_ERR_ARG on NULL. */
tq_status tq_quant_calib_observe(tq_quant_calib *c,
                                 float *ws,           /* (tq_quant_calib_ws_size_f32()) */
                                 const float *params, /* (TQ_NET_N_PARAMS) */
                                 const float *x);     /* (4, 84, 84), gray / 255 */

/* Ends pass 0; observe the same stacks again afterwards. TQ_ERR_STATE if pass 0 saw no
 * stack or pass 1 already began. */
tq_status tq_quant_calib_next_pass(tq_quant_calib *c);

/* Quantizes params with the calibrated ranges (both passes done with the same number of
 * stacks, else TQ_ERR_STATE). TQ_ERR_RANGE if a bias or multiplier does not fit. */
tq_status tq_quant_net_s8(tq_net_s8 *m,             /* out */
                          tq_net_s8_scales *s,      /* out */
                          const float *params,      /* (TQ_NET_N_PARAMS) */
                          const tq_quant_calib *c,
                          const tq_quant_config *cfg);

/* TFLite QuantizeMultiplier: real ~= mult * 2^(shift - 31), mult in [2^30, 2^31) (0 for
 * real == 0 or below 2^-32). TQ_ERR_RANGE for a negative or non-finite real or one needing a
 * shift above TQ_S8_SHIFT_MAX. */
tq_status tq_quant_multiplier(int32_t *mult, int32_t *shift, double real);

/* Input stack to int8: q = round(255 x) - 128. TQ_ERR_RANGE (nothing promised about xq) if
 * a value is not within [0, 1] (observations are gray / 255). */
tq_status tq_quant_input_s8(int8_t *xq,       /* (n) */
                            const float *x,   /* (n) */
                            size_t n);

/* Q-values from the accumulators: q_f[a] = (float)q[a] * s->q. */
void tq_quant_q_f32(float *qf,                /* (5) */
                    const int32_t *q,         /* (5) */
                    const tq_net_s8_scales *s);

/* Checks that the integer parameters agree with the scales (each multiplier within 1e-6
 * relative of s_in * s_w / s_out, scales positive and finite, q == h3 * fc2_w * 2^8) and passes
 * tq_net_s8_check. TQ_ERR_RANGE with *what and *index naming the first problem. */
tq_status tq_quant_check(const tq_net_s8 *m, const tq_net_s8_scales *s, const char **what,
                         size_t *index);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_QUANT_H */
