/* tinyq — the temporal-difference loss (eq. 8) over a minibatch, as mean squared error or as
 * Huber loss, with its gradient w.r.t. the Q-values. Only the Q-value of the action taken
 * gets a gradient; the target is a constant (computed with the target network, eq. 8's
 * theta^-), exactly as PyTorch's loss(q.gather(1, a), target.detach()). */
#ifndef TINYQ_LOSS_H
#define TINYQ_LOSS_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum tq_loss_kind {
    TQ_LOSS_MSE = 0,  /* mean of d^2 (nn.MSELoss), d = Q(s,a) - target */
    TQ_LOSS_HUBER = 1 /* mean of 0.5 d^2 if |d| < delta else delta (|d| - delta/2)
                         (nn.HuberLoss(delta); delta = 1 is nn.SmoothL1Loss) */
} tq_loss_kind;

/* TD targets y_i = r_i + gamma * (1 - done_i) * max_a' q_next[i, a'].
 * gamma: discount in [0, 1]; done_i: nonzero ends the episode (no bootstrap). */
void tq_td_target_f32(float *target,        /* (N) */
                      const float *q_next,  /* (N, A), target network on s' */
                      const float *reward,  /* (N) */
                      const uint8_t *done,  /* (N) */
                      float gamma, int n, int n_actions);

/* loss = mean_i l(q[i, action_i] - target_i); dq = dloss/dq, zero except at the chosen
 * actions (dq may be NULL). huber_delta > 0 is used by TQ_LOSS_HUBER only.
 * Returns TQ_ERR_ARG for an action outside 0..n_actions-1, n < 1 or a bad kind/delta. */
tq_status tq_td_loss_f32(float *loss,          /* scalar */
                         float *dq,            /* (N, A) or NULL */
                         const float *q,       /* (N, A), online network on s */
                         const uint8_t *action,/* (N) */
                         const float *target,  /* (N) */
                         int n, int n_actions, tq_loss_kind kind, float huber_delta);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_LOSS_H */
