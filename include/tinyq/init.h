/* tinyq — weight initialisation from the core RNG (state passed in). */
#ifndef TINYQ_INIT_H
#define TINYQ_INIT_H

#include <stddef.h>

#include "tinyq/rng.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Xavier/Glorot uniform (eq. 50): w ~ U(-a, a) with a = sqrt(6 / (fan_in + fan_out)),
 * fan_in/fan_out as torch.nn.init.xavier_uniform_ (C_in*K*K and C_out*K*K for a conv).
 * Exactly one tq_rng_f32 draw per element, in order: w[i] = (2u - 1) * a, all in float, so
 * another implementation of PCG32 reproduces the weights bit for bit. */
void tq_xavier_uniform_f32(float *w, /* (count) */
                           size_t count, int fan_in, int fan_out, tq_rng *rng);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_INIT_H */
