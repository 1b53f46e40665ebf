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

/* the per-step constants of eq. 45-49 */
typedef struct adam_job {
    float *params, *m, *v;
    const float *grad;
    size_t count;
    float bc2_sqrt, step_size, w1, b2, w2, eps;
    int ntasks;
} adam_job;

static void adam_range(const adam_job *j, size_t i0, size_t i1)
{
    float *params = j->params, *m = j->m, *v = j->v;
    const float *grad = j->grad;
    const float bc2_sqrt = j->bc2_sqrt, step_size = j->step_size, w1 = j->w1, b2 = j->b2;
    const float w2 = j->w2, eps = j->eps;
    for (size_t i = i0; i < i1; i++) {
        float g = grad[i];
        float mi = m[i] + (g - m[i]) * w1; /* PyTorch: exp_avg.lerp_(grad, 1 - beta1) */
        float vi = v[i] * b2 + w2 * g * g;
        float denom = sqrtf(vi) / bc2_sqrt + eps;
        m[i] = mi;
        v[i] = vi;
        params[i] -= step_size * (mi / denom);
    }
}

/* task t: elements count*t/T .. count*(t+1)/T - 1, rounded to multiples of 16 */
static void adam_task(void *arg, int t)
{
    const adam_job *j = arg;
    const size_t i0 = j->count * (size_t)t / (size_t)j->ntasks / 16 * 16;
    const size_t i1 = t + 1 == j->ntasks ? j->count
                                         : j->count * (size_t)(t + 1) / (size_t)j->ntasks / 16 * 16;
    adam_range(j, i0, i1);
}

tq_status tq_adam_step_ex_f32(float *params, float *m, float *v, uint32_t *step,
                              const float *grad, size_t count, const tq_adam_config *cfg,
                              const tq_exec *ex)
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
    adam_job j = {params, m, v, grad, count, sqrtf(1.0f - powf(cfg->beta2, (float)t)),
                  cfg->lr / bc1, 1.0f - cfg->beta1, cfg->beta2, 1.0f - cfg->beta2, cfg->eps, 1};
    if (tq_exec_tasks(ex) > 1 && count >= 4096) {
        j.ntasks = tq_exec_tasks(ex);
        ex->parallel_for(ex->pool, adam_task, &j, j.ntasks);
    } else {
        adam_range(&j, 0, count);
    }
    return TQ_OK;
}

tq_status tq_adam_step_f32(float *params, float *m, float *v, uint32_t *step,
                           const float *grad, size_t count, const tq_adam_config *cfg)
{
    return tq_adam_step_ex_f32(params, m, v, step, grad, count, cfg, NULL);
}

#define NORM_BLOCK 1024
/* blocks whose sums the tasks of tq_grad_norm_ex_f32 fill at a time (2 KiB of stack) */
#define NORM_ROUND 512
/* below this many parameters one thread does the norm and the scaling */
#define NORM_PAR_MIN 65536

/* sum of squares of one block: 16 lanes, folded pairwise (keeps float rounding small) */
static float block_sumsq(const float *gb, size_t bn)
{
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
    return lane[0];
}

float tq_grad_norm_f32(const float *grad, size_t count)
{
    return tq_grad_norm_ex_f32(grad, count, NULL);
}

/* a round of the norm's tasks: a share of whole blocks each */
typedef struct norm_job {
    const float *grad;
    size_t count, b0, nb; /* blocks b0 .. b0 + nb - 1 this round */
    float *sums;          /* (nb) */
    int ntasks;
} norm_job;

/* the scaling's tasks: a share of the elements each */
typedef struct scale_job {
    float *grad;
    size_t count;
    float coef;
    int ntasks;
} scale_job;

static void norm_task(void *arg, int t)
{
    const norm_job *j = arg;
    for (size_t b = j->nb * (size_t)t / (size_t)j->ntasks;
         b < j->nb * (size_t)(t + 1) / (size_t)j->ntasks; b++) {
        const size_t i0 = (j->b0 + b) * NORM_BLOCK;
        const size_t bn = j->count - i0 < NORM_BLOCK ? j->count - i0 : NORM_BLOCK;
        j->sums[b] = block_sumsq(j->grad + i0, bn);
    }
}

static void scale_task(void *arg, int t)
{
    const scale_job *j = arg;
    const size_t i1 = j->count * (size_t)(t + 1) / (size_t)j->ntasks;
    for (size_t i = j->count * (size_t)t / (size_t)j->ntasks; i < i1; i++)
        j->grad[i] *= j->coef;
}

static int norm_tasks(const tq_exec *ex, size_t count)
{
    return count >= NORM_PAR_MIN ? tq_exec_tasks(ex) : 1;
}

/* the parallel norm, in rounds of NORM_ROUND blocks (its own frame: the serial path, which
 * the firmware build runs, needs no buffer) */
static float norm_par(const float *grad, size_t count, const tq_exec *ex, int nt)
{
    float total = 0.0f, sums[NORM_ROUND];
    const size_t blocks = (count + NORM_BLOCK - 1) / NORM_BLOCK;
    for (size_t b0 = 0; b0 < blocks; b0 += NORM_ROUND) {
        norm_job j = {grad, count, b0, blocks - b0 < NORM_ROUND ? blocks - b0 : NORM_ROUND, sums,
                      nt};
        ex->parallel_for(ex->pool, norm_task, &j, nt);
        for (size_t b = 0; b < j.nb; b++)
            total += sums[b];
    }
    return total;
}

float tq_grad_norm_ex_f32(const float *grad, size_t count, const tq_exec *ex)
{
    TQ_ASSERT(count == 0 || grad);
    const int nt = norm_tasks(ex, count);
    if (nt > 1)
        return sqrtf(norm_par(grad, count, ex, nt));
    /* the block sums added up in block order: the parallel path's order too */
    float total = 0.0f;
    for (size_t i0 = 0; i0 < count; i0 += NORM_BLOCK)
        total += block_sumsq(grad + i0, count - i0 < NORM_BLOCK ? count - i0 : NORM_BLOCK);
    return sqrtf(total);
}

float tq_clip_grad_norm_f32(float *grad, size_t count, float max_norm)
{
    return tq_clip_grad_norm_ex_f32(grad, count, max_norm, NULL);
}

float tq_clip_grad_norm_ex_f32(float *grad, size_t count, float max_norm, const tq_exec *ex)
{
    TQ_ASSERT(max_norm > 0.0f);
    float norm = tq_grad_norm_ex_f32(grad, count, ex);
    float coef = max_norm / (norm + 1e-6f);
    if (coef < 1.0f) {
        const int nt = norm_tasks(ex, count);
        scale_job j = {grad, count, coef, nt};
        if (nt > 1)
            ex->parallel_for(ex->pool, scale_task, &j, nt);
        else
            scale_task(&j, 0);
    }
    return norm;
}
