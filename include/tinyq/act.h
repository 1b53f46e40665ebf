/* tinyq — activations: ReLU (eq. 11) and its derivative (eq. 44). Flatten needs no code:
 * a contiguous (N, C, H, W) tensor already is the (N, C*H*W) matrix in PyTorch's
 * nn.Flatten order (index c*H*W + h*W + w), so the network hands conv2's output to fc1 as is. */
#ifndef TINYQ_ACT_H
#define TINYQ_ACT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* y = max(0, x) elementwise; y == x (in place) is allowed. */
void tq_relu_forward_f32(float *y,       /* (count) */
                         const float *x, /* (count) */
                         size_t count);

/* dx = dy where y > 0, else 0 (eq. 44, derivative 0 at x = 0 as PyTorch). Uses the forward
 * OUTPUT y, so the pre-activation need not be kept; dx == dy or dx == y (in place) is
 * allowed (the network turns each saved activation into its gradient this way). */
void tq_relu_backward_f32(float *dx,       /* (count) */
                          const float *dy, /* (count) */
                          const float *y,  /* (count), forward output */
                          size_t count);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_ACT_H */
