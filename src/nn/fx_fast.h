/* tinyq — private: the fast host kernels of the fx path (x86-64 AVX2, chosen at run time by
 * the execution context, exec.h) and the test that picks them. Every one gives the SAME bits
 * as the plain-C reference it replaces (integer results: exact sums, the same roundings and
 * the same draws of the caller's RNG); tests/test_nn_fx.c checks it bit for bit. */
#ifndef TINYQ_FX_FAST_H
#define TINYQ_FX_FAST_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/exec.h"
#include "tinyq/nn_fx.h"

#include "gemm_fast.h"

/* 1 if ex asks for the fast kernels and this build and CPU have the fx AVX2 ones (an
 * AVX-512 CPU runs AVX2, exec.h) */
static inline int tq_fx_fast(const tq_exec *ex)
{
#ifdef TQ_HAVE_X86_KERNELS
    return ex && ex->kernels == TQ_KERNELS_FAST && ex->isa >= TQ_ISA_AVX2;
#else
    (void)ex;
    return 0;
#endif
}

#ifdef TQ_HAVE_X86_KERNELS
/* tq_gemm_fx's contract (nn_fx.h), flags without TRANS_A | TRANS_B together (the caller
 * runs that case on the reference), gemm_avx2_fx.c */
void tq_gemm_avx2_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k,
                     int lda, int ldb, int ldc, unsigned flags);
/* tq_im2col_fx for k = 8 and pad = 0 (the network's conv1), the same values */
void tq_im2col_k8_avx2_fx(int16_t *col, const int16_t *x, const tq_conv_shape *g);
/* the same for k = 4 and pad = 0 (conv2) */
void tq_im2col_k4_avx2_fx(int16_t *col, const int16_t *x, const tq_conv_shape *g);
#endif

/* x * b 2^-30 rounded down, b <= 2^30, x < 2^63 (Adam's beta products) */
static inline uint64_t tq_fx_mul_q30(uint64_t x, uint64_t b)
{
    return (x >> 30) * b + (((x & 0x3fffffffu) * b) >> 30);
}

/* Adam's per-element constants of one tensor (adam_fx.c computes them; the names are its
 * working shifts): m_i = sat32(near(near(b1 M_i, s_m) + near(w1 g_i, s_g), sm)),
 * r_i = sat32(near(isqrt_round(near(q30(R_i^2 b2), s_r) + near(w2 g_i^2, s_g2)), sr)),
 * p_i -= clamp(div_round(K m_i, r_i + eps_u, sh, mode), +-dmax) (when m_i != 0). */
typedef struct tq_adam_fx_k {
    int64_t b1, w1;         /* beta1, 1 - beta1 in Q30 */
    uint64_t b2, w2;        /* beta2, 1 - beta2 in Q30 */
    int s_m, s_g, s_r, s_g2, sm, sr, sh;
    int64_t eps_u, K, dmax;
    tq_fx_round mode;       /* rounding of the update */
} tq_adam_fx_k;

#ifdef TQ_HAVE_X86_KERNELS
/* The update of one tensor's cnt elements as adam_fx.c's loop does it, bit for bit and with
 * the same draws from rng (adam_fast_fx.c); 0 (nothing done) when the constants are outside
 * the range it handles, else 1. */
int tq_adam_elems_fast_fx(const tq_adam_fx_k *k, int16_t *P, int32_t *M, int32_t *R,
                          const int16_t *G, size_t cnt, tq_rng *rng);
#else
static inline int tq_adam_elems_fast_fx(const tq_adam_fx_k *k, int16_t *P, int32_t *M,
                                        int32_t *R, const int16_t *G, size_t cnt, tq_rng *rng)
{
    (void)k, (void)P, (void)M, (void)R, (void)G, (void)cnt, (void)rng;
    return 0;
}
#endif

#endif /* TINYQ_FX_FAST_H */
