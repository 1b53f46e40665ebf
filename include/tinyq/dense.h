/* tinyq — fully connected (dense) layer, nn.Linear layout: y = x W^T + b with W (out, in). */
#ifndef TINYQ_DENSE_H
#define TINYQ_DENSE_H

#include <stddef.h>

#include "tinyq/exec.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Floats of scratch forward and backward need for a batch of n (GEMM packing space; never 0,
 * as the backward always packs). */
size_t tq_dense_scratch_size_f32(int n, int in, int out);

/* y = x W^T + b. For n < 4 the forward runs as dot products and needs no scratch: it may be
 * NULL then (the batch-1 network forward does so). */
void tq_dense_forward_f32(float *y,       /* (N, out) */
                          float *scratch, /* (tq_dense_scratch_size_f32(n, in, out)) */
                          const float *x, /* (N, in) */
                          const float *w, /* (out, in) */
                          const float *b, /* (out) */
                          int n, int in, int out);

/* Backward for dy = dL/dy: dw = dy^T x, db = column sums of dy, dx = dy W.
 * dw and db are overwritten; dx may be NULL. */
void tq_dense_backward_f32(float *dx,       /* (N, in) or NULL */
                           float *dw,       /* (out, in) */
                           float *db,       /* (out) */
                           float *scratch,  /* (tq_dense_scratch_size_f32(n, in, out)) */
                           const float *dy, /* (N, out) */
                           const float *x,  /* (N, in), the forward input */
                           const float *w,  /* (out, in) */
                           int n, int in, int out);

/* The same two calls with the kernels and threads of an execution context (exec.h; NULL =
 * the calls above). Same scratch (the fast forward needs none for n < 8, the batch-1
 * forward's dot products; from 8 samples on it computes Y^T = W X^T with W read in place). */
void tq_dense_forward_ex_f32(float *y,       /* (N, out) */
                             float *scratch, /* (tq_dense_scratch_size_f32(n, in, out)) */
                             const float *x, /* (N, in) */
                             const float *w, /* (out, in) */
                             const float *b, /* (out) */
                             int n, int in, int out, const tq_exec *ex);
void tq_dense_backward_ex_f32(float *dx,       /* (N, in) or NULL */
                              float *dw,       /* (out, in) */
                              float *db,       /* (out) */
                              float *scratch,  /* (tq_dense_scratch_size_f32(n, in, out)) */
                              const float *dy, /* (N, out) */
                              const float *x,  /* (N, in), the forward input */
                              const float *w,  /* (out, in) */
                              int n, int in, int out, const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_DENSE_H */
