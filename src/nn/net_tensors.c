/* tinyq — the table of the network's parameter tensors (names and PyTorch layouts); places
 * and sizes come from the block layout (net_layout.h), which net_f32.c addresses too. */
#include "tinyq/net.h"

#include "net_layout.h"

static const tq_net_tensor net_tensors[TQ_NET_N_TENSORS] = {
    {"conv1.weight", 4, {16, 4, 8, 8}, OFF_C1W, SZ_C1W},
    {"conv1.bias", 1, {16, 0, 0, 0}, OFF_C1B, SZ_C1B},
    {"conv2.weight", 4, {32, 16, 4, 4}, OFF_C2W, SZ_C2W},
    {"conv2.bias", 1, {32, 0, 0, 0}, OFF_C2B, SZ_C2B},
    {"fc1.weight", 2, {256, 2592, 0, 0}, OFF_F1W, SZ_F1W},
    {"fc1.bias", 1, {256, 0, 0, 0}, OFF_F1B, SZ_F1B},
    {"fc2.weight", 2, {5, 256, 0, 0}, OFF_F2W, SZ_F2W},
    {"fc2.bias", 1, {5, 0, 0, 0}, OFF_F2B, SZ_F2B},
};

const tq_net_tensor *tq_net_tensors(size_t *n)
{
    if (n)
        *n = TQ_NET_N_TENSORS;
    return net_tensors;
}
