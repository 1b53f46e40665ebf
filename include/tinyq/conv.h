/* tinyq — 2-D convolution as im2col (eq. 24-26) + GEMM (eq. 27), and its backward
 * (eq. 42-43) as GEMMs + col2im. Layouts are PyTorch's: activations (N, C, H, W), weights
 * (C_out, C_in, K, K), so the weight tensor read as (C_out, C_in*K*K) is W_row of eq. 26.
 * Square kernels, the same stride and zero padding in both directions (nn.Conv2d with
 * kernel_size=K, stride=S, padding=P, dilation 1, groups 1). */
#ifndef TINYQ_CONV_H
#define TINYQ_CONV_H

#include <stddef.h>

#include "tinyq/gemm.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Geometry of one convolution layer. */
typedef struct tq_conv_shape {
    int c_in, h_in, w_in; /* input channels and size, >= 1 */
    int c_out;            /* output channels (filters), >= 1 */
    int k;                /* kernel size K (K x K), 1 <= K <= h_in + 2*pad and w_in + 2*pad */
    int stride;           /* S >= 1 */
    int pad;              /* zero padding on every side, >= 0 */
} tq_conv_shape;

/* 1 if every field of g is in the range given above and the sizes derived from it
 * ((H + 2P) x (W + 2P), C_in*K*K, H_out*W_out) fit an int, else 0. The functions below require a valid
 * shape (checked with TQ_ASSERT); a caller with shapes from outside checks them here. */
int tq_conv_shape_valid(const tq_conv_shape *g);

/* Output size floor((H + 2P - K) / S) + 1 (eq. 24 with padding). */
int tq_conv_h_out(const tq_conv_shape *g);
int tq_conv_w_out(const tq_conv_shape *g);
/* Rows of the column matrix: C_in * K * K. */
int tq_conv_col_rows(const tq_conv_shape *g);

/* im2col of patches p0 .. p0+n_cols-1 (patch p = oh * W_out + ow) of one sample: column j of
 * col is patch p0 + j flattened in (c, ki, kj) order; taps in the padding are 0.
 * With p0 = 0, n_cols = H_out*W_out this is X_col of eq. 25. */
void tq_im2col_f32(float *col,     /* (C_in*K*K, n_cols) */
                   const float *x, /* (C_in, H, W) */
                   int p0, int n_cols, const tq_conv_shape *g);

/* The same column matrix for patches p0 .. p0+n_cols-1 written straight into the GEMM's
 * packed-B layout (gemm.h, TQ_GEMM_B_PACKED) as op(B) (C_in*K*K, n_cols): the operand of
 * the forward product W_row * X_col without a separate packing copy. */
void tq_im2col_packed_f32(float *colp,   /* (tq_gemm_packed_b_size_f32(n_cols, C_in*K*K)) */
                          const float *x, /* (C_in, H, W) */
                          int p0, int n_cols, const tq_conv_shape *g);

/* Its transpose X_col^T (n_cols, C_in*K*K) in the packed-B layout: op(B) of the weight
 * gradient dW = dY * X_col^T (depth = patches, columns = C_in*K*K). */
void tq_im2col_packed_t_f32(float *colpt,  /* (tq_gemm_packed_b_size_f32(C_in*K*K, n_cols)) */
                            const float *x, /* (C_in, H, W) */
                            int p0, int n_cols, const tq_conv_shape *g);

/* col2im, the adjoint of im2col: the taps of patches p0 .. p0+n_cols-1 (column j of col =
 * patch p0 + j) are ADDED into x at the pixels they came from (overlapping taps add up,
 * taps in the padding are dropped). Zero x first for the plain col2im. */
void tq_col2im_f32(float *x,         /* (C_in, H, W), accumulated into */
                   const float *col, /* (C_in*K*K, n_cols) */
                   int p0, int n_cols, const tq_conv_shape *g);

/* Output positions the layer kernels put through im2col + GEMM at a time: the column
 * block (C_in*K*K, TQ_CONV_CHUNK) stays in cache instead of the sample's whole X_col. */
#define TQ_CONV_CHUNK 240 /* a multiple of TQ_GEMM_NR */

/* Floats of scratch tq_conv_forward_f32 / tq_conv_backward_f32 need (one column block plus
 * GEMM packing space; independent of the batch size). */
size_t tq_conv_scratch_size_f32(const tq_conv_shape *g);

/* y = conv(x, w) + b. Two paths with the same results up to rounding:
 *  - general: per sample, im2col + GEMM on TQ_CONV_CHUNK positions at a time;
 *  - stride S > 1, no padding, K, H, W multiples of S (both layers of the network):
 *    space-to-depth to a stride-1 convolution with kernel K/S, computed as one GEMM per
 *    kernel tap that reads the shifted image in place (no im2col). */
void tq_conv_forward_f32(float *y,       /* (N, C_out, H_out, W_out) */
                         float *scratch, /* (tq_conv_scratch_size_f32(g)) */
                         const float *x, /* (N, C_in, H, W) */
                         const float *w, /* (C_out, C_in, K, K) */
                         const float *b, /* (C_out) */
                         int n, const tq_conv_shape *g);

/* Backward of tq_conv_forward_f32 for upstream gradient dy (dL/dy):
 *   dw = sum_n dY_n X_col,n^T  (eq. 42)   db = sum over n and positions of dy
 *   dx = col2im(W_row^T dY_n)  (eq. 43, the full correlation with the rotated kernel)
 * with the same two paths as the forward (the space-to-depth one as GEMMs that read the
 * image in place: dW one per kernel row, dX one per tap).
 * dw and db are overwritten (not accumulated). dx may be NULL (the input layer needs none). */
void tq_conv_backward_f32(float *dx,       /* (N, C_in, H, W) or NULL */
                          float *dw,       /* (C_out, C_in, K, K) */
                          float *db,       /* (C_out) */
                          float *scratch,  /* (tq_conv_scratch_size_f32(g)) */
                          const float *dy, /* (N, C_out, H_out, W_out) */
                          const float *x,  /* (N, C_in, H, W), the forward input */
                          const float *w,  /* (C_out, C_in, K, K) */
                          int n, const tq_conv_shape *g);

/* The same two calls with the kernels and threads of an execution context (exec.h; NULL =
 * the calls above). Same scratch. With fast kernels, the space-to-depth shapes with C_out a
 * multiple of 16 (both network layers) take a third path: the forward and the weight
 * gradient read the patches where they lie (tq_gemm_gather_ex_f32: output positions x
 * patch, no rearranged copy of the input), the input gradient stays on the tap chain. */
void tq_conv_forward_ex_f32(float *y,       /* (N, C_out, H_out, W_out) */
                            float *scratch, /* (tq_conv_scratch_size_f32(g)) */
                            const float *x, /* (N, C_in, H, W) */
                            const float *w, /* (C_out, C_in, K, K) */
                            const float *b, /* (C_out) */
                            int n, const tq_conv_shape *g, const tq_exec *ex);
void tq_conv_backward_ex_f32(float *dx,       /* (N, C_in, H, W) or NULL */
                             float *dw,       /* (C_out, C_in, K, K) */
                             float *db,       /* (C_out) */
                             float *scratch,  /* (tq_conv_scratch_size_f32(g)) */
                             const float *dy, /* (N, C_out, H_out, W_out) */
                             const float *x,  /* (N, C_in, H, W), the forward input */
                             const float *w,  /* (C_out, C_in, K, K) */
                             int n, const tq_conv_shape *g, const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_CONV_H */
