/* tinyq — the paper's network (§IV-A) as a static plan.
 *
 *   input (N,4,84,84) -> conv1 16@8x8/4 -> ReLU -> (N,16,20,20)
 *                     -> conv2 32@4x4/2 -> ReLU -> (N,32,9,9) -> flatten (C,H,W) -> (N,2592)
 *                     -> fc1 2592->256 -> ReLU -> fc2 256->5 -> Q (N,5)
 *
 * Parameters live in ONE contiguous float block, tensors in the order of the table below, each
 * in its PyTorch layout, so the target-network sync is one copy and safetensors import/export
 * is a table walk. Gradients and Adam's two moments are blocks of the same size and layout.
 *
 * Memory (the caller owns all of it; sizes are fixed at compile time by TQ_MAX_BATCH):
 *   parameters  TQ_NET_N_PARAMS floats per network (online, target)
 *   gradients   TQ_NET_N_PARAMS floats; Adam m, v: TQ_NET_N_PARAMS floats each
 *   workspace   tq_net_train_ws_size_f32(): activations saved by the batch forward for the backward,
 *               activation gradients and kernel scratch, for batches up to TQ_MAX_BATCH
 *   infer ws    tq_net_infer_ws_size_f32(): the batch-1 forward (acting), much smaller
 * tq_net_mem_map() reports them in bytes (tinyq report prints it; a test pins it).
 *
 * One training step of a DQN agent with these calls:
 *   tq_net_forward_f32(q_next, ws_target, target_params, s_next, n)  (eq. 8 theta^-; its own ws)
 *   tq_td_target_f32(y, q_next, r, done, gamma, n, A)
 *   tq_net_forward_f32(q, ws, params, s, n)        (overwrites the activations in ws)
 *   tq_td_loss_f32(&loss, dq, q, a, y, n, A, kind, delta)
 *   tq_net_backward_f32(grads, ws, params, s, dq, n)
 *   tq_clip_grad_norm_f32(grads, TQ_NET_N_PARAMS, max_norm)
 *   tq_adam_step_f32(params, m, v, &t, grads, TQ_NET_N_PARAMS, &cfg)
 * Flatten is free: conv2's (N, 32, 9, 9) output is fc1's (N, 2592) input in (C, H, W) order. */
#ifndef TINYQ_NET_H
#define TINYQ_NET_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/config.h"
#include "tinyq/exec.h"
#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_NET_IN_C 4
#define TQ_NET_IN_H 84
#define TQ_NET_IN_W 84
#define TQ_NET_IN_SIZE (TQ_NET_IN_C * TQ_NET_IN_H * TQ_NET_IN_W) /* 28224 floats per sample */
#define TQ_NET_N_ACTIONS 5
#define TQ_NET_N_PARAMS 677429
#define TQ_NET_N_TENSORS 8

/* activation sizes per sample, in floats */
#define TQ_NET_H1_SIZE (16 * 20 * 20) /* conv1 + ReLU output (16, 20, 20) */
#define TQ_NET_H2_SIZE (32 * 9 * 9)   /* conv2 + ReLU output (32, 9, 9) = fc1 input 2592 */
#define TQ_NET_H3_SIZE 256            /* fc1 + ReLU output */

/* One parameter tensor of the network: its exchange name, PyTorch shape and place in the
 * parameter block. */
typedef struct tq_net_tensor {
    const char *name;   /* safetensors name, e.g. "conv1.weight" */
    int ndim;           /* 1, 2 or 4 */
    int32_t shape[4];   /* PyTorch shape; unused trailing entries are 0 */
    size_t offset;      /* first float of the tensor in the parameter block */
    size_t count;       /* number of floats (product of shape) */
} tq_net_tensor;

/* The parameter tensors in block order (conv1.weight, conv1.bias, conv2.weight, conv2.bias,
 * fc1.weight, fc1.bias, fc2.weight, fc2.bias); *n receives TQ_NET_N_TENSORS. The table is
 * constant data. */
const tq_net_tensor *tq_net_tensors(size_t *n);

/* ---- memory --------------------------------------------------------------------------- */

/* Floats of the training workspace (batch forward + backward at n <= TQ_MAX_BATCH). */
size_t tq_net_train_ws_size_f32(void);
/* Floats of the batch-1 forward workspace. */
size_t tq_net_infer_ws_size_f32(void);

/* The memory map of the network, in bytes. */
typedef struct tq_net_mem_map {
    int max_batch;          /* TQ_MAX_BATCH */
    size_t params;          /* one parameter block */
    size_t grads;           /* gradient block */
    size_t adam;            /* Adam m + v */
    size_t activations;     /* saved for backward at max_batch: h1, h2, h3 */
    size_t scratch;         /* activation gradients + kernel scratch at max_batch */
    size_t infer_activations;    /* batch-1 forward: h1, h2, h3 of one sample */
    size_t infer_scratch;        /* batch-1 forward: im2col chunk + GEMM packing */
} tq_net_mem_map;
void tq_net_mem_map_get(tq_net_mem_map *map);

/* ---- float32 network ------------------------------------------------------------------ */

/* Xavier-uniform weights (eq. 50, see tq_xavier_uniform_f32), zero biases; the weights
 * draw from rng in block order (conv1, conv2, fc1, fc2), one draw per weight. */
void tq_net_init_f32(float *params, /* (TQ_NET_N_PARAMS) */
                     tq_rng *rng);

/* Q-values of a batch (eq. 28-34), keeping the activations in ws for tq_net_backward_f32.
 * n in 1..TQ_MAX_BATCH, else TQ_ERR_ARG. */
tq_status tq_net_forward_f32(float *q,            /* (N, 5) */
                             float *ws,           /* (tq_net_train_ws_size_f32()) */
                             const float *params, /* (TQ_NET_N_PARAMS) */
                             const float *x,      /* (N, 4, 84, 84), gray / 255 */
                             int n);

/* Gradient of the loss w.r.t. every parameter, given dq = dL/dq, from the activations the
 * last tq_net_forward_f32 left in ws. grads is overwritten. No gradient is formed for the
 * input x. ws's activations are used up (overwritten). TQ_ERR_STATE, with nothing computed,
 * unless the last call on ws was a tq_net_forward_f32 with the same params, x and n (ws
 * carries a stamp of them): a target-network forward in between, or a second backward,
 * is refused. Run the target network in a workspace of its own. */
tq_status tq_net_backward_f32(float *grads,        /* (TQ_NET_N_PARAMS) */
                              float *ws,           /* (tq_net_train_ws_size_f32()) */
                              const float *params, /* (TQ_NET_N_PARAMS) */
                              const float *x,      /* (N, 4, 84, 84), as given to forward */
                              const float *dq,     /* (N, 5) */
                              int n);

/* Q-values of one observation with little memory: the convolutions run im2col + GEMM on
 * TQ_GEMM_NR (12) output positions at a time and fc1 as dot products. Same results as
 * tq_net_forward_f32 up to rounding. */
tq_status tq_net_infer_f32(float *q,            /* (5) */
                              float *infer_ws,          /* (tq_net_infer_ws_size_f32()) */
                              const float *params, /* (TQ_NET_N_PARAMS) */
                              const float *x);     /* (4, 84, 84) */

/* The three calls with the kernels and threads of an execution context (exec.h): ex NULL =
 * the calls above (portable reference kernels, serial), which are exactly these with NULL.
 * Same workspaces. With fast kernels the results agree with the reference to rounding and
 * are bit-identical for the same build, CPU and ex->threads (tests/test_net.c). A backward
 * must use the ex its forward used for the gradients to belong to that forward's rounding. */
tq_status tq_net_forward_ex_f32(float *q,            /* (N, 5) */
                                float *ws,           /* (tq_net_train_ws_size_f32()) */
                                const float *params, /* (TQ_NET_N_PARAMS) */
                                const float *x,      /* (N, 4, 84, 84), gray / 255 */
                                int n, const tq_exec *ex);
tq_status tq_net_backward_ex_f32(float *grads,        /* (TQ_NET_N_PARAMS) */
                                 float *ws,           /* (tq_net_train_ws_size_f32()) */
                                 const float *params, /* (TQ_NET_N_PARAMS) */
                                 const float *x,      /* (N, 4, 84, 84), as given to forward */
                                 const float *dq,     /* (N, 5) */
                                 int n, const tq_exec *ex);
tq_status tq_net_infer_ex_f32(float *q,            /* (5) */
                              float *infer_ws,     /* (tq_net_infer_ws_size_f32()) */
                              const float *params, /* (TQ_NET_N_PARAMS) */
                              const float *x,      /* (4, 84, 84) */
                              const tq_exec *ex);

/* Two batch forwards of one learn step (the target network on s' into ws_a, the online
 * network into ws_b): with ex's fast kernels on exactly two threads, side by side on the two
 * tasks of the host's parallel-for, each with the kernels on one thread; otherwise one after
 * the other, each with ex. Either way each is tq_net_forward_ex_f32(q, ws, params, x, n, ex),
 * bit for bit. ws_a and ws_b must differ. Returns the first error (a's before b's). */
tq_status tq_net_forward2_ex_f32(float *q_a, float *ws_a, const float *params_a,
                                 const float *x_a, float *q_b, float *ws_b,
                                 const float *params_b, const float *x_b, int n,
                                 const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_NET_H */
