/* tinyq — the network's parameter-block layout, the one definition: each tensor's size (the
 * product of its PyTorch shape) and its first float in the block, in block order. net_f32.c
 * and net_fx.c address the block with these offsets; net_tensors.c's exchange table (names, shapes) is
 * built from them. Private to src/nn. */
#ifndef TINYQ_NN_NET_LAYOUT_H
#define TINYQ_NN_NET_LAYOUT_H

#include "tinyq/net.h"

/* sizes, in floats (shapes in net_tensors.c) */
#define SZ_C1W (16 * 4 * 8 * 8)   /* conv1.weight (16, 4, 8, 8) */
#define SZ_C1B 16                 /* conv1.bias (16) */
#define SZ_C2W (32 * 16 * 4 * 4)  /* conv2.weight (32, 16, 4, 4) */
#define SZ_C2B 32                 /* conv2.bias (32) */
#define SZ_F1W (256 * 2592)       /* fc1.weight (256, 2592) */
#define SZ_F1B 256                /* fc1.bias (256) */
#define SZ_F2W (5 * 256)          /* fc2.weight (5, 256) */
#define SZ_F2B 5                  /* fc2.bias (5) */

/* offsets: each tensor follows the previous one */
#define OFF_C1W 0
#define OFF_C1B (OFF_C1W + SZ_C1W)
#define OFF_C2W (OFF_C1B + SZ_C1B)
#define OFF_C2B (OFF_C2W + SZ_C2W)
#define OFF_F1W (OFF_C2B + SZ_C2B)
#define OFF_F1B (OFF_F1W + SZ_F1W)
#define OFF_F2W (OFF_F1B + SZ_F1B)
#define OFF_F2B (OFF_F2W + SZ_F2W)

/* the last tensor ends exactly at the parameter count */
_Static_assert(OFF_F2B + SZ_F2B == TQ_NET_N_PARAMS, "parameter layout does not cover the block");

#endif /* TINYQ_NN_NET_LAYOUT_H */
