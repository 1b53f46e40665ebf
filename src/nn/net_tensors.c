/* tinyq — the table of the network's parameter tensors (names and PyTorch layouts). */
#include "tinyq/net.h"

#define C1W (16 * 4 * 8 * 8)
#define C2W (32 * 16 * 4 * 4)
#define F1W (256 * 2592)
#define F2W (5 * 256)

static const tq_net_tensor net_tensors[TQ_NET_N_TENSORS] = {
    {"conv1.weight", 4, {16, 4, 8, 8}, 0, C1W},
    {"conv1.bias", 1, {16, 0, 0, 0}, C1W, 16},
    {"conv2.weight", 4, {32, 16, 4, 4}, C1W + 16, C2W},
    {"conv2.bias", 1, {32, 0, 0, 0}, C1W + 16 + C2W, 32},
    {"fc1.weight", 2, {256, 2592, 0, 0}, C1W + 16 + C2W + 32, F1W},
    {"fc1.bias", 1, {256, 0, 0, 0}, C1W + 16 + C2W + 32 + F1W, 256},
    {"fc2.weight", 2, {5, 256, 0, 0}, C1W + 16 + C2W + 32 + F1W + 256, F2W},
    {"fc2.bias", 1, {5, 0, 0, 0}, C1W + 16 + C2W + 32 + F1W + 256 + F2W, 5},
};

/* the last tensor must end exactly at the parameter count */
typedef char net_tensors_cover_block[(C1W + 16 + C2W + 32 + F1W + 256 + F2W + 5 ==
                                      TQ_NET_N_PARAMS) ? 1 : -1];

const tq_net_tensor *tq_net_tensors(size_t *n)
{
    if (n)
        *n = TQ_NET_N_TENSORS;
    return net_tensors;
}
