/* tinyq — TD targets and TD loss (eq. 8) in float32. */
#include "tinyq/loss.h"

#include "tinyq/config.h"

void tq_td_target_f32(float *target, const float *q_next, const float *reward,
                      const uint8_t *done, float gamma, int n, int n_actions)
{
    TQ_ASSERT(target && q_next && reward && done && n >= 1 && n_actions >= 1);
    for (int i = 0; i < n; i++) {
        const float *qi = q_next + (size_t)i * n_actions;
        float best = qi[0];
        for (int a = 1; a < n_actions; a++)
            best = qi[a] > best ? qi[a] : best;
        target[i] = done[i] ? reward[i] : reward[i] + gamma * best;
    }
}

tq_status tq_td_loss_f32(float *loss, float *dq, const float *q, const uint8_t *action,
                         const float *target, int n, int n_actions, tq_loss_kind kind,
                         float huber_delta)
{
    if (!loss || !q || !action || !target || n < 1 || n_actions < 1)
        return TQ_ERR_ARG;
    if (kind != TQ_LOSS_MSE && !(kind == TQ_LOSS_HUBER && huber_delta > 0.0f))
        return TQ_ERR_ARG;
    for (int i = 0; i < n; i++)
        if (action[i] >= n_actions)
            return TQ_ERR_ARG;
    if (dq)
        for (size_t i = 0; i < (size_t)n * n_actions; i++)
            dq[i] = 0.0f;
    const float inv_n = 1.0f / (float)n;
    float sum = 0.0f;
    for (int i = 0; i < n; i++) {
        float d = q[(size_t)i * n_actions + action[i]] - target[i];
        float l, g;
        if (kind == TQ_LOSS_MSE) {
            l = d * d;
            g = 2.0f * d;
        } else {
            float ad = d < 0.0f ? -d : d;
            if (ad < huber_delta) {
                l = 0.5f * d * d;
                g = d;
            } else {
                l = huber_delta * (ad - 0.5f * huber_delta);
                g = d < 0.0f ? -huber_delta : huber_delta;
            }
        }
        sum += l;
        if (dq)
            dq[(size_t)i * n_actions + action[i]] = g * inv_n;
    }
    *loss = sum * inv_n;
    return TQ_OK;
}
