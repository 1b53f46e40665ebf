/* tinyq — Adam (eq. 45-49) and gradient-norm clipping in float32. */
#include "tinyq/adam.h"

#include <math.h>

#include "tinyq/config.h"

tq_adam_config tq_adam_default_config(void)
{
    tq_adam_config c;
    c.lr = 1e-4f;
    c.beta1 = 0.9f;
    c.beta2 = 0.999f;
    c.eps = 1e-8f;
    return c;
}

tq_status tq_adam_step_f32(float *params, float *m, float *v, uint32_t *step,
                           const float *grad, size_t count, const tq_adam_config *cfg)
{
    if (!params || !m || !v || !step || !grad || !cfg)
        return TQ_ERR_ARG;
    if (!(cfg->lr > 0.0f) || !(cfg->beta1 >= 0.0f && cfg->beta1 < 1.0f) ||
        !(cfg->beta2 >= 0.0f && cfg->beta2 < 1.0f) || !(cfg->eps > 0.0f))
        return TQ_ERR_ARG;
    if (*step == UINT32_MAX)
        return TQ_ERR_RANGE;
    uint32_t t = ++*step;
    /* bias corrections once per step, in float (no double in the network kernels) */
    const float bc1 = 1.0f - powf(cfg->beta1, (float)t);
    const float bc2_sqrt = sqrtf(1.0f - powf(cfg->beta2, (float)t));
    const float step_size = cfg->lr / bc1;
    const float w1 = 1.0f - cfg->beta1, b2 = cfg->beta2, w2 = 1.0f - cfg->beta2;
    const float eps = cfg->eps;
    for (size_t i = 0; i < count; i++) {
        float g = grad[i];
        float mi = m[i] + (g - m[i]) * w1; /* PyTorch: exp_avg.lerp_(grad, 1 - beta1) */
        float vi = v[i] * b2 + w2 * g * g;
        float denom = sqrtf(vi) / bc2_sqrt + eps;
        m[i] = mi;
        v[i] = vi;
        params[i] -= step_size * (mi / denom);
    }
    return TQ_OK;
}

#define NORM_BLOCK 1024

float tq_grad_norm_f32(const float *grad, size_t count)
{
    TQ_ASSERT(count == 0 || grad);
    /* 16 lanes within a block, block sums added up: keeps float rounding small */
    float total = 0.0f;
    for (size_t b0 = 0; b0 < count; b0 += NORM_BLOCK) {
        size_t bn = count - b0 < NORM_BLOCK ? count - b0 : NORM_BLOCK;
        const float *gb = grad + b0;
        float lane[16];
        for (int l = 0; l < 16; l++)
            lane[l] = 0.0f;
        size_t i = 0;
        for (; i + 16 <= bn; i += 16)
            for (int l = 0; l < 16; l++)
                lane[l] += gb[i + l] * gb[i + l];
        for (int l = 0; i < bn; i++, l++)
            lane[l] += gb[i] * gb[i];
        for (int w = 8; w >= 1; w /= 2)
            for (int l = 0; l < w; l++)
                lane[l] += lane[l + w];
        total += lane[0];
    }
    return sqrtf(total);
}

float tq_clip_grad_norm_f32(float *grad, size_t count, float max_norm)
{
    TQ_ASSERT(max_norm > 0.0f);
    float norm = tq_grad_norm_f32(grad, count);
    float coef = max_norm / (norm + 1e-6f);
    if (coef < 1.0f)
        for (size_t i = 0; i < count; i++)
            grad[i] *= coef;
    return norm;
}
