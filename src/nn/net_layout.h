/* tinyq — private: offsets of the parameter tensors in the network's parameter block, the
 * same order as the tensor table (net_tensors.c); shared by the f32 and fx network plans. */
#ifndef TINYQ_NET_LAYOUT_H
#define TINYQ_NET_LAYOUT_H

#include "tinyq/net.h"

#define OFF_C1W 0
#define OFF_C1B (OFF_C1W + 16 * 4 * 8 * 8)
#define OFF_C2W (OFF_C1B + 16)
#define OFF_C2B (OFF_C2W + 32 * 16 * 4 * 4)
#define OFF_F1W (OFF_C2B + 32)
#define OFF_F1B (OFF_F1W + 256 * 2592)
#define OFF_F2W (OFF_F1B + 256)
#define OFF_F2B (OFF_F2W + 5 * 256)
typedef char net_offsets_cover_block[(OFF_F2B + 5 == TQ_NET_N_PARAMS) ? 1 : -1];

#endif /* TINYQ_NET_LAYOUT_H */
