/* tinyq — the paper's network (§IV-A) as a static plan.
 *
 *   input (N,4,84,84) -> conv1 16@8x8/4 -> ReLU -> (N,16,20,20)
 *                     -> conv2 32@4x4/2 -> ReLU -> (N,32,9,9) -> flatten (C,H,W) -> (N,2592)
 *                     -> fc1 2592->256 -> ReLU -> fc2 256->5 -> Q (N,5)
 *
 * Parameters live in ONE contiguous float block, tensors in the order of the table below, each
 * in its PyTorch layout, so the target-network sync is one copy and safetensors import/export
 * is a table walk. */
#ifndef TINYQ_NET_H
#define TINYQ_NET_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/config.h"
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

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_NET_H */
