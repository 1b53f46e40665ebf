/* tinyq — fx TD targets and TD loss (eq. 8) (nn_fx.h). Integer only. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

#define GAMMA_ONE (UINT32_C(1) << 30)
/* d is kept to this many significant bits: d^2 and delta |d| stay below 2^48, their sum over
 * TQ_MAX_BATCH <= 1024 samples below 2^58 */
#define D_LIMIT ((UINT64_C(1) << 24) - 1)

static int imax(int a, int b) { return a > b ? a : b; }

tq_status tq_td_target_fx(int16_t *target, int *e_target, const int16_t *q_next, int e_qnext,
                          const int16_t *reward, int e_reward, const uint8_t *done,
                          uint32_t gamma_q30, int n, int n_actions)
{
    if (!target || !e_target || !q_next || !reward || !done || n < 1 || n > TQ_MAX_BATCH ||
        n_actions < 1 || gamma_q30 > GAMMA_ONE)
        return TQ_ERR_ARG;
    int64_t y[TQ_MAX_BATCH];
    /* common exponent: both terms exact (r: 15 + 34 bits; gamma q: 45 + up to 4 bits) */
    const int w = imax(e_reward, e_qnext) - 34;
    for (int i = 0; i < n; i++) {
        int64_t yi = tq_fx_align(reward[i], e_reward, w, TQ_FX_ROUND_NEAREST, NULL);
        if (!done[i]) {
            const int16_t *qi = q_next + (size_t)i * n_actions;
            int16_t best = qi[0];
            for (int a = 1; a < n_actions; a++)
                best = qi[a] > best ? qi[a] : best;
            yi += tq_fx_align((int64_t)gamma_q30 * best, e_qnext - 30, w, TQ_FX_ROUND_NEAREST,
                              NULL);
        }
        y[i] = yi;
    }
    *e_target = tq_fx_requant16_auto(target, y, (size_t)n, w, TQ_FX_ROUND_NEAREST, NULL);
    return TQ_OK;
}

static uint64_t mag64(int64_t x) { return x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x; }

tq_status tq_td_loss_fx(int32_t *loss, int *e_loss, int16_t *dq, int *e_dq, const int16_t *q,
                        int e_q, const uint8_t *action, const int16_t *target, int e_target,
                        int n, int n_actions, tq_loss_kind kind, uint32_t huber_delta_q16)
{
    if (!loss || !e_loss || !q || !action || !target || n < 1 || n > TQ_MAX_BATCH ||
        n_actions < 1 || (dq && !e_dq))
        return TQ_ERR_ARG;
    if (kind != TQ_LOSS_MSE && !(kind == TQ_LOSS_HUBER && huber_delta_q16 >= 1))
        return TQ_ERR_ARG;
    for (int i = 0; i < n; i++)
        if (action[i] >= n_actions)
            return TQ_ERR_ARG;
    /* d exactly at a common exponent (16-bit values moved up by at most 32 bits) */
    int64_t d[TQ_MAX_BATCH];
    const int w = imax(e_q, e_target) - 32;
    for (int i = 0; i < n; i++)
        d[i] = tq_fx_align(q[(size_t)i * n_actions + action[i]], e_q, w, TQ_FX_ROUND_NEAREST,
                           NULL) -
               tq_fx_align(target[i], e_target, w, TQ_FX_ROUND_NEAREST, NULL);
    /* rounded once to 24 significant bits of the largest |d| */
    int sd = tq_fx_fit_shift(tq_fx_maxabs64(d, (size_t)n), D_LIMIT);
    if (sd == INT32_MIN)
        sd = 0;
    if (sd < 0)
        sd = 0; /* already within 24 bits: keep exact */
    for (int i = 0; i < n; i++)
        d[i] = tq_fx_shift_round(d[i], sd, TQ_FX_ROUND_NEAREST, NULL);
    const int ed = w + sd;
    /* delta in units of d (only compared with |d| or multiplied when |d| >= delta) */
    const int64_t delta =
        kind == TQ_LOSS_HUBER
            ? tq_fx_align((int64_t)huber_delta_q16, -16, ed, TQ_FX_ROUND_NEAREST, NULL)
            : 0;
    /* 2 l_i at exponent 2 ed, and the gradient numerator g_i (dl/dd) at exponent ed */
    int64_t sum2 = 0;
    int64_t g[TQ_MAX_BATCH];
    for (int i = 0; i < n; i++) {
        const uint64_t ad = mag64(d[i]);
        if (kind == TQ_LOSS_MSE) {
            sum2 += 2 * d[i] * d[i];
            g[i] = 2 * d[i];
        } else if ((int64_t)ad < delta) {
            sum2 += d[i] * d[i];
            g[i] = d[i];
        } else {
            sum2 += 2 * delta * (int64_t)ad - delta * delta;
            g[i] = d[i] < 0 ? -delta : delta;
        }
    }
    /* loss = sum2 / (2n): the quotient with sum2 moved up to 61 bits, rounded to nearest,
     * then to 31 bits */
    const int sl = sum2 ? 61 - tq_fx_bitlen64((uint64_t)sum2) : 0;
    int64_t lw = tq_fx_div_round(sum2, (uint64_t)(2 * n), sl, TQ_FX_ROUND_NEAREST, NULL);
    *e_loss = tq_fx_requant32_auto(loss, &lw, 1, 2 * ed - sl, TQ_FX_ROUND_NEAREST, NULL);
    if (dq) {
        /* dq = g / n, with 20 extra fraction bits before the final rounding to fx16 */
        for (int i = 0; i < n; i++)
            g[i] = tq_fx_div_round(g[i], (uint64_t)n, 20, TQ_FX_ROUND_NEAREST, NULL);
        int16_t gq[TQ_MAX_BATCH];
        const int e = tq_fx_requant16_auto(gq, g, (size_t)n, ed - 20, TQ_FX_ROUND_NEAREST, NULL);
        for (size_t i = 0; i < (size_t)n * n_actions; i++)
            dq[i] = 0;
        for (int i = 0; i < n; i++)
            dq[(size_t)i * n_actions + action[i]] = gq[i];
        *e_dq = e;
    }
    return TQ_OK;
}
