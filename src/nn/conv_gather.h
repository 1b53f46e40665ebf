/* tinyq — private: the offset tables of a convolution's gathered products (conv_f32.c's batch
 * forward and weight gradient, net_f32.c's batch-1 forward), for tq_gemm_gather_ex_f32. */
#ifndef TINYQ_CONV_GATHER_H
#define TINYQ_CONV_GATHER_H

#include "tinyq/conv.h"

/* ri (H_out W_out): each output position's patch origin in a sample, (S oh) W + S ow;
 * pi (C_in K K): each (c, ki, kj) of the patch in W's column order, (c H + ki) W + kj. No
 * padding (g->pad == 0). Compiled where the fast kernels are (TQ_HAVE_X86_KERNELS). */
void tq_conv_gather_offsets(int *ri, int *pi, const tq_conv_shape *g);

#endif
