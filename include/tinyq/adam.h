/* tinyq — Adam with bias correction (eq. 45-49) and global gradient-norm clipping.
 * The state is two caller-owned blocks the size of the parameters (first moment m, second
 * moment v, both zero at the start) plus a step counter. Same arithmetic order as PyTorch's
 * torch.optim.Adam (single-tensor path) so results track it to rounding. */
#ifndef TINYQ_ADAM_H
#define TINYQ_ADAM_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/exec.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tq_adam_config {
    float lr;    /* learning rate alpha, > 0; default 1e-4 (paper §V-A) */
    float beta1; /* first-moment decay in [0, 1); default 0.9 */
    float beta2; /* second-moment decay in [0, 1); default 0.999 */
    float eps;   /* added to sqrt(v_hat), > 0; default 1e-8 */
} tq_adam_config;

/* The paper's values: lr 1e-4, beta1 0.9, beta2 0.999, eps 1e-8. */
tq_adam_config tq_adam_default_config(void);

/* One Adam step over count parameters: ++*step, then eq. 45-49 with t = *step:
 *   m = beta1 m + (1 - beta1) g;   v = beta2 v + (1 - beta2) g^2
 *   p -= lr / (1 - beta1^t) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
 * Returns TQ_ERR_ARG for a config outside its ranges, TQ_ERR_RANGE if *step would wrap. */
tq_status tq_adam_step_f32(float *params,     /* (count) */
                           float *m,          /* (count) */
                           float *v,          /* (count) */
                           uint32_t *step,    /* scalar, 0 before the first step */
                           const float *grad, /* (count) */
                           size_t count, const tq_adam_config *cfg);

/* The same step split into ex->threads tasks of the host's parallel-for (exec.h) when ex
 * asks for the fast kernels with threads, else tq_adam_step_f32. Each element's update is
 * the one above, so the results are identical whatever the split. */
tq_status tq_adam_step_ex_f32(float *params,     /* (count) */
                              float *m,          /* (count) */
                              float *v,          /* (count) */
                              uint32_t *step,    /* scalar, 0 before the first step */
                              const float *grad, /* (count) */
                              size_t count, const tq_adam_config *cfg, const tq_exec *ex);

/* L2 norm of grad (all parameters as one vector), in float with blocked partial sums. */
float tq_grad_norm_f32(const float *grad, /* (count) */
                       size_t count);

/* Global norm clipping as torch.nn.utils.clip_grad_norm_: with norm = ||grad||_2, scales
 * grad by max_norm / (norm + 1e-6) when that is below 1. Returns the norm before clipping.
 * max_norm > 0. A NaN norm leaves grad as it is (PyTorch would scale it by NaN): check the
 * returned norm before an optimizer step. */
float tq_clip_grad_norm_f32(float *grad, /* (count) */
                            size_t count, float max_norm);

/* The norm and the clipping above split into ex->threads tasks of the host's parallel-for
 * (exec.h) when ex asks for the fast kernels with threads (and count is large enough to
 * pay for it), else serial. The tasks sum whole blocks; their sums are added in block
 * order, so the results are the bits of the serial calls whatever the split. */
float tq_grad_norm_ex_f32(const float *grad, /* (count) */
                          size_t count, const tq_exec *ex);
float tq_clip_grad_norm_ex_f32(float *grad, /* (count) */
                               size_t count, float max_norm, const tq_exec *ex);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_ADAM_H */
