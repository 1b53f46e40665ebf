/* tinyq — the network kernels in fixed point (fx, integer only): GEMM, convolution, dense,
 * ReLU, TD target and loss, gradient-norm clipping and Adam. Formats and rounding: fixed.h.
 *
 * Layer kernels are EXACT: they read fx16 tensors and write "wide" int64 results at the
 * exponent of the product of their inputs (no rounding, no overflow: every output is a sum of
 * fewer than 2^32 products below 2^30). The caller turns each wide result into the next fx16
 * tensor with tq_fx_requant16_auto (one rounding per tensor, exponent chosen from the data).
 * Layouts and shapes are those of the float32 kernels (gemm.h, conv.h, dense.h): same
 * argument order, the same tq_conv_shape. Every pointer comment gives the shape and, for fx
 * tensors, the exponent.
 *
 * Each tensor's exponent is an int argument next to it (e_x for x); outputs' exponents are
 * returned or written through an int pointer. */
#ifndef TINYQ_NN_FX_H
#define TINYQ_NN_FX_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/conv.h"
#include "tinyq/exec.h"
#include "tinyq/fixed.h"
#include "tinyq/gemm.h"
#include "tinyq/loss.h"
#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- GEMM -------------------------------------------------------------------------------------
 * C (m, n) = op(A) op(B) [+ C with TQ_GEMM_ACCUMULATE], A and B fx16, C wide (exponent
 * e_a + e_b), flags TQ_GEMM_TRANS_A / TRANS_B / ACCUMULATE of gemm.h (the packed flags are
 * not supported). Sums are exact int64, so every loop order gives the same bits:
 *   tq_gemm_ref_fx  the textbook triple loop (reference);
 *   tq_gemm_fx      loop orders that read both operands contiguously (dot products when op(B)
 *                   is stored (n, k), row updates c[i,:] += a[i,p] b[p,:] otherwise); tested
 *                   bit-exact against the reference. No scratch.
 * At most 2^32 products may be summed into one element over ACCUMULATE calls (caller's duty).
 * Operands must be fx16 (-32767..32767): tq_gemm_fx adds products in pairs in int32, which
 * -32768 * -32768 twice would overflow (every fx producer saturates symmetrically). */
void tq_gemm_ref_fx(int64_t *c,       /* (m, ldc), wide */
                    const int16_t *a, /* (m, lda) or with TRANS_A (k, lda) */
                    const int16_t *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                    int m, int n, int k, int lda, int ldb, int ldc, unsigned flags);
void tq_gemm_fx(int64_t *c,       /* (m, ldc), wide */
                const int16_t *a, /* (m, lda) or with TRANS_A (k, lda) */
                const int16_t *b, /* (k, ldb) or with TRANS_B (n, ldb) */
                int m, int n, int k, int lda, int ldb, int ldc, unsigned flags);
/* The same with the kernels of an execution context (exec.h): NULL or ref -> tq_gemm_fx; fast
 * -> the AVX2 kernels where the CPU has them (src/nn/gemm_avx2_fx.c: int16 pair products by
 * madd, exact int64 sums, so the same bits as tq_gemm_fx; tested bit-exact). Serial (the
 * context's threads are not used). */
void tq_gemm_ex_fx(int64_t *c, const int16_t *a, const int16_t *b, int m, int n, int k,
                   int lda, int ldb, int ldc, unsigned flags, const tq_exec *ex);

/* ---- convolution (im2col + GEMM) ---------------------------------------------------------------- */

/* X_col of one sample (eq. 25): (C_in*K*K, H_out*W_out), padding taps 0. */
void tq_im2col_fx(int16_t *col,     /* (C_in*K*K, H_out*W_out) */
                  const int16_t *x, /* (C_in, H, W) */
                  const tq_conv_shape *g);
/* Adjoint: the taps of col are ADDED into x (wide) at their pixels; padding taps dropped. */
void tq_col2im_fx(int64_t *x,         /* (C_in, H, W), accumulated into */
                  const int64_t *col, /* (C_in*K*K, H_out*W_out) */
                  const tq_conv_shape *g);
/* Scratch of forward and backward: int16 elements of col, int64 elements of dcol (the
 * backward's W^T dY of one sample; not needed when dx is NULL). */
size_t tq_conv_col_size_fx(const tq_conv_shape *g);
size_t tq_conv_dcol_size_fx(const tq_conv_shape *g);

/* y = conv(x, w) + b, exact; returns y's exponent e_x + e_w. b is aligned to it (rounded to
 * nearest when e_b < e_x + e_w, exact otherwise). */
int tq_conv_forward_fx(int64_t *y,       /* (N, C_out, H_out, W_out), wide at e_x + e_w */
                       int16_t *col,     /* (tq_conv_col_size_fx(g)) scratch */
                       const int16_t *x, /* (N, C_in, H, W) at e_x */
                       int e_x,
                       const int16_t *w, /* (C_out, C_in, K, K) at e_w */
                       int e_w,
                       const int16_t *b, /* (C_out) at e_b */
                       int e_b, int n, const tq_conv_shape *g);
/* The same with an execution context's kernels (tq_gemm_ex_fx): the same bits. */
int tq_conv_forward_ex_fx(int64_t *y, int16_t *col, const int16_t *x, int e_x, const int16_t *w,
                          int e_w, const int16_t *b, int e_b, int n, const tq_conv_shape *g,
                          const tq_exec *ex);
/* Backward (eq. 42-43), exact: dw = sum_n dY_n X_col,n^T at e_dy + e_x, db = sums of dy at
 * e_dy, dx = col2im(W^T dY_n) at e_dy + e_w (dx and dcol may be NULL). Overwrites dw, db, dx. */
void tq_conv_backward_fx(int64_t *dx,       /* (N, C_in, H, W) wide, or NULL */
                         int64_t *dw,       /* (C_out, C_in*K*K) wide */
                         int64_t *db,       /* (C_out) wide */
                         int16_t *col,      /* (tq_conv_col_size_fx(g)) scratch */
                         int64_t *dcol,     /* (tq_conv_dcol_size_fx(g)) scratch, or NULL */
                         const int16_t *dy, /* (N, C_out, H_out, W_out) */
                         const int16_t *x,  /* (N, C_in, H, W), the forward input */
                         const int16_t *w,  /* (C_out, C_in, K, K) */
                         int n, const tq_conv_shape *g);
void tq_conv_backward_ex_fx(int64_t *dx, int64_t *dw, int64_t *db, int16_t *col, int64_t *dcol,
                            const int16_t *dy, const int16_t *x, const int16_t *w, int n,
                            const tq_conv_shape *g, const tq_exec *ex);

/* ---- dense ------------------------------------------------------------------------------------------ */

/* y = x W^T + b, exact; returns e_x + e_w (b aligned as in the convolution). */
int tq_dense_forward_fx(int64_t *y,       /* (N, out) wide at e_x + e_w */
                        const int16_t *x, /* (N, in) at e_x */
                        int e_x,
                        const int16_t *w, /* (out, in) at e_w */
                        int e_w,
                        const int16_t *b, /* (out) at e_b */
                        int e_b, int n, int in, int out);
int tq_dense_forward_ex_fx(int64_t *y, const int16_t *x, int e_x, const int16_t *w, int e_w,
                           const int16_t *b, int e_b, int n, int in, int out, const tq_exec *ex);
/* dw = dy^T x (e_dy + e_x), db = column sums of dy (e_dy), dx = dy W (e_dy + e_w), exact;
 * dx may be NULL. */
void tq_dense_backward_fx(int64_t *dx,       /* (N, in) wide, or NULL */
                          int64_t *dw,       /* (out, in) wide */
                          int64_t *db,       /* (out) wide */
                          const int16_t *dy, /* (N, out) */
                          const int16_t *x,  /* (N, in) */
                          const int16_t *w,  /* (out, in) */
                          int n, int in, int out);
void tq_dense_backward_ex_fx(int64_t *dx, int64_t *dw, int64_t *db, const int16_t *dy,
                             const int16_t *x, const int16_t *w, int n, int in, int out,
                             const tq_exec *ex);

/* ---- ReLU -------------------------------------------------------------------------------------------- */

/* y = max(0, x) (same exponent); in place allowed. */
void tq_relu_forward_fx(int16_t *y,       /* (count) */
                        const int16_t *x, /* (count) */
                        size_t count);
/* The same on a wide result before it is requantized (so the exponent is chosen from the
 * values that survive). */
void tq_relu_wide_fx(int64_t *x, /* (count), in place */
                     size_t count);
/* dx = dy where y > 0, else 0 (exponent of dy); in place allowed. */
void tq_relu_backward_fx(int16_t *dx,       /* (count) */
                         const int16_t *dy, /* (count) */
                         const int16_t *y,  /* (count), forward output */
                         size_t count);

/* ---- TD target and loss ---------------------------------------------------------------------------- */

/* y_i = r_i + gamma (1 - done_i) max_a q_next[i, a], computed exactly at a common exponent
 * (gamma's product rounded to nearest when it must be shifted right), requantized to fx16
 * (nearest); *e_target gets its exponent. gamma_q30 = gamma * 2^30 in 0..2^30.
 * TQ_ERR_ARG for n outside 1..TQ_MAX_BATCH, n_actions < 1 or gamma above 1. */
tq_status tq_td_target_fx(int16_t *target,      /* (N) */
                          int *e_target,        /* scalar out */
                          const int16_t *q_next,/* (N, A) at e_qnext */
                          int e_qnext,
                          const int16_t *reward,/* (N) at e_reward */
                          int e_reward,
                          const uint8_t *done,  /* (N) */
                          uint32_t gamma_q30, int n, int n_actions);

/* loss = mean_i l(d_i), d_i = q[i, a_i] - target_i, l as in loss.h (MSE: d^2; Huber(delta):
 * 0.5 d^2 for |d| < delta, else delta (|d| - delta/2)); dq = dloss/dq, zero but at the chosen
 * actions. The d_i are formed exactly and rounded once (nearest) to 24 significant bits of
 * their largest magnitude; the loss (fx32) and dq (fx16) are rounded to nearest from exact
 * sums. huber_delta_q16 = delta * 2^16 >= 1 (Huber only). dq and e_dq may be NULL.
 * TQ_ERR_ARG for an action outside 0..A-1, n outside 1..TQ_MAX_BATCH, a bad kind/delta. */
tq_status tq_td_loss_fx(int32_t *loss,         /* scalar */
                        int *e_loss,           /* scalar out */
                        int16_t *dq,           /* (N, A) or NULL */
                        int *e_dq,             /* scalar out, or NULL */
                        const int16_t *q,      /* (N, A) at e_q */
                        int e_q,
                        const uint8_t *action, /* (N) */
                        const int16_t *target, /* (N) at e_target */
                        int e_target, int n, int n_actions, tq_loss_kind kind,
                        uint32_t huber_delta_q16);

/* ---- gradient norm and clipping ---------------------------------------------------------------------
 * A parameter or gradient block is a list of tensors: tensor t is elements
 * bounds[t] .. bounds[t+1]-1 of the block, with exponent e[t]; n_tensors in 1..64, each
 * tensor under 2^32 elements. */

/* ||grad||_2 over all tensors: exact per-tensor int64 sums of squares, added at a common
 * exponent (the smaller tensors' sums rounded to nearest to it), integer square root rounded
 * to nearest: norm = *norm * 2^*e_norm with *norm < 2^32, relative error below 2^-30. */
void tq_grad_norm_fx(uint64_t *norm,       /* scalar out */
                     int *e_norm,          /* scalar out */
                     const int16_t *grad,  /* (bounds[n_tensors]) */
                     const int *e,         /* (n_tensors) */
                     const size_t *bounds, /* (n_tensors + 1) */
                     int n_tensors);
/* torch.nn.utils.clip_grad_norm_ in fx: with coef = max_norm / (norm + 1e-6) < 1, every
 * tensor becomes q' = round(q c 2^-31) at exponent e + k + 31, where coef = c 2^k and
 * c in [2^30, 2^31] (so |q'| <= |q| and at most one bit of a value is lost), rounded by mode.
 * max_norm_q16 = max_norm * 2^16 >= 1. The norm before clipping is returned through
 * norm / e_norm (may be NULL). */
void tq_clip_grad_norm_fx(int16_t *grad,        /* (bounds[n_tensors]) */
                          int *e,               /* (n_tensors), updated */
                          uint64_t *norm,       /* scalar out, or NULL */
                          int *e_norm,          /* scalar out, or NULL */
                          const size_t *bounds, /* (n_tensors + 1) */
                          int n_tensors, uint32_t max_norm_q16, tq_fx_round mode,
                          tq_rng *rng);

/* ---- Adam ------------------------------------------------------------------------------------------- */

typedef struct tq_adam_fx_config {
    uint32_t lr_q32;    /* learning rate * 2^32, 1..2^32-1 (lr in [2^-32, 1)); default 1e-4 */
    uint32_t beta1_q32; /* beta1 * 2^32, 0..2^32-1 (beta1 in [0, 1)); default 0.9 */
    uint32_t beta2_q32; /* beta2 * 2^32, 0..2^32-1; default 0.999 */
    uint64_t eps_q60;   /* eps * 2^60, 1..2^50; default 1e-8 (11529215046) */
    tq_fx_round rounding; /* rounding of the parameter update and of parameter rescaling;
                             default TQ_FX_ROUND_STOCHASTIC (unbiased for updates below one
                             unit); NEAREST is allowed */
} tq_adam_fx_config;

/* The paper's values (lr 1e-4, betas 0.9 / 0.999, eps 1e-8) in these formats. */
tq_adam_fx_config tq_adam_fx_default_config(void);

/* Optimizer state besides the moment blocks: the step and the powers beta^t. */
typedef struct tq_adam_fx_state {
    uint32_t step;          /* steps taken, 0 at the start */
    uint64_t beta1_pow_q32; /* beta1^step * 2^32 (2^32 at step 0), rounded to nearest each step */
    uint64_t beta2_pow_q32; /* beta2^step * 2^32 */
} tq_adam_fx_state;
void tq_adam_fx_state_init(tq_adam_fx_state *st);

/* One Adam step (eq. 45-49) over a block of tensors, all in integers. State per tensor:
 * m (fx32) and r = sqrt(v) (fx32): keeping the square root rather than v gives the second
 * moment the same 31 bits of gradient range as m (v itself would need 62), at no extra cost
 * (the update needs sqrt(v) anyway: v is rebuilt exactly as r^2 in 64 bits each step).
 *   m = beta1 m + (1 - beta1) g;   r = sqrt(beta2 r^2 + (1 - beta2) g^2)   (betas as Q30)
 *   p -= lr sqrt(bc2) / bc1 * m / (r + eps sqrt(bc2)),  bc_i = 1 - beta_i^t
 * Method: m and r^2 are formed exactly at a common exponent (or rounded to nearest where one
 * term is far below the other) and rounded to nearest into the exponent that a bound of the
 * new maximum needs (beta1 max|m| + (1 - beta1) max|g|, sqrt of the same for r), so they
 * never saturate; r by tq_fx_isqrt64_round of a 62-63-bit v (error 1/2 unit of ~31 bits);
 * the quotient by tq_fx_div_round (exactly rounded, cfg->rounding) in units of the parameter,
 * clamped to 8 (lr sqrt(bc2)/bc1) (|m| / sqrt(v) <= 7.3 for the default betas by
 * Cauchy-Schwarz; the clamp only acts where r has underflowed); lr sqrt(bc2)/bc1 itself is
 * clamped to 0.5.
 * Parameter exponents (the scale-update rule for parameters): before the update a tensor's
 * exponent is raised, if needed, to floor(log2 lr) - 10 (an all-zero tensor is set to it), so
 * no single update can reach 2^14 units; after it, a tensor whose max |p| reached 2^14 is
 * shifted right, one whose max fell below 2^12 shifted left, into [2^13, 2^14) (rounded by
 * cfg->rounding). So parameters keep 13-14 significant bits and one bit of headroom.
 * m, r start at zero (any exponents). TQ_ERR_ARG for a bad config, TQ_ERR_RANGE if the step
 * would wrap. */
tq_status tq_adam_step_fx(int16_t *params,      /* (bounds[n_tensors]) */
                          int *e_p,             /* (n_tensors), updated */
                          int32_t *m,           /* (bounds[n_tensors]) */
                          int *e_m,             /* (n_tensors), updated */
                          int32_t *r,           /* (bounds[n_tensors]), sqrt of v, >= 0 */
                          int *e_r,             /* (n_tensors), updated */
                          tq_adam_fx_state *st, /* updated */
                          const int16_t *grad,  /* (bounds[n_tensors]) */
                          const int *e_g,       /* (n_tensors) */
                          const size_t *bounds, /* (n_tensors + 1) */
                          int n_tensors, const tq_adam_fx_config *cfg, tq_rng *rng);
/* The same with an execution context's kernels: fast -> the per-element work in a host
 * path that gives the same bits and draws the same random numbers (src/nn/adam_fast_fx.c). */
tq_status tq_adam_step_ex_fx(int16_t *params, int *e_p, int32_t *m, int *e_m, int32_t *r,
                             int *e_r, tq_adam_fx_state *st, const int16_t *grad,
                             const int *e_g, const size_t *bounds, int n_tensors,
                             const tq_adam_fx_config *cfg, tq_rng *rng, const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_NN_FX_H */
