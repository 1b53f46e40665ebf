/* tinyq — fx gradient-norm clipping and Adam with bias correction (eq. 45-49) (nn_fx.h).
 * Integer only: square roots by tq_fx_isqrt64_round, quotients by tq_fx_div_round. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

#include "fx_fast.h"

#define ONE_Q32 (UINT64_C(1) << 32)
#define ONE_Q30 (INT64_C(1) << 30)
#define EPS_CLIP_Q60 INT64_C(1152921504607) /* PyTorch's 1e-6 in clip_grad_norm_, * 2^60 */
#define EPS_UNITS_MAX (INT64_C(1) << 40)
#define K_MAX (INT64_C(1) << 31) /* K m < 2^62 for |m| < 2^31 */
#define RATIO_CLAMP 8 /* |m| / (sqrt(v) + eps) never exceeds 7.3 for the default betas */

static int imax(int a, int b) { return a > b ? a : b; }

/* tq_fx_shift_round(x, s, NEAREST, NULL), inlined for the per-element loop (same results) */
static inline int64_t shr_near(int64_t x, int s)
{
    if (s <= 0 || s >= 63)
        return tq_fx_shift_round(x, s, TQ_FX_ROUND_NEAREST, NULL);
    const uint64_t u = x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
    const uint64_t q = (u + (UINT64_C(1) << (s - 1))) >> s; /* < 2^63 */
    return x < 0 ? -(int64_t)q : (int64_t)q;
}

/* exponent of the top bit above a value of magnitude x at exponent e (very low for 0) */
static int top(int e, uint64_t x)
{
    return x ? e + tq_fx_bitlen64(x) : -100000;
}

static int clamp_exp(long long e)
{
    return e < TQ_FX_EXP_MIN ? TQ_FX_EXP_MIN : e > TQ_FX_EXP_MAX ? TQ_FX_EXP_MAX : (int)e;
}

/* ---- gradient norm and clipping ----------------------------------------------------------- */

void tq_grad_norm_fx(uint64_t *norm, int *e_norm, const int16_t *grad, const int *e,
                     const size_t *bounds, int n_tensors)
{
    TQ_ASSERT(norm && e_norm && grad && e && bounds && n_tensors >= 1);
    enum { MAX_T = 64 };
    TQ_ASSERT(n_tensors <= MAX_T);
    int64_t sq[MAX_T];
    int top = INT32_MIN;
    for (int t = 0; t < n_tensors; t++) {
        int64_t s = 0;
        for (size_t i = bounds[t]; i < bounds[t + 1]; i++)
            s += (int32_t)grad[i] * grad[i];
        sq[t] = s;
        if (s)
            top = imax(top, 2 * e[t] + tq_fx_bitlen64((uint64_t)s));
    }
    if (top == INT32_MIN) {
        *norm = 0;
        *e_norm = 0;
        return;
    }
    /* common exponent E (even) with every aligned sum below 2^60 / n_tensors */
    int E = top - 60 + tq_fx_bitlen64((uint64_t)n_tensors);
    if (E % 2 != 0)
        E++;
    int64_t total = 0;
    for (int t = 0; t < n_tensors; t++)
        total += tq_fx_align(sq[t], 2 * e[t], E, TQ_FX_ROUND_NEAREST, NULL);
    *norm = tq_fx_isqrt64_round((uint64_t)total);
    *e_norm = E / 2;
}

void tq_clip_grad_norm_fx(int16_t *grad, int *e, uint64_t *norm_out, int *e_norm_out,
                          const size_t *bounds, int n_tensors, uint32_t max_norm_q16,
                          tq_fx_round mode, tq_rng *rng)
{
    TQ_ASSERT(max_norm_q16 >= 1);
    uint64_t norm;
    int en;
    tq_grad_norm_fx(&norm, &en, grad, e, bounds, n_tensors);
    if (norm_out)
        *norm_out = norm;
    if (e_norm_out)
        *e_norm_out = en;
    /* coef = max_norm / (norm + 1e-6) = num / den * 2^(-16 - en) */
    const int64_t eps = tq_fx_align(EPS_CLIP_Q60, -60, en, TQ_FX_ROUND_NEAREST, NULL);
    const uint64_t den = norm + (uint64_t)(eps > EPS_UNITS_MAX ? EPS_UNITS_MAX : eps);
    if (den == 0)
        return;
    const int64_t num = max_norm_q16;
    int sh = 30 - tq_fx_bitlen64((uint64_t)num) + tq_fx_bitlen64(den);
    int64_t c = tq_fx_div_round(num, den, sh, TQ_FX_ROUND_NEAREST, NULL);
    if (c < ONE_Q30) {
        sh++;
        c = tq_fx_div_round(num, den, sh, TQ_FX_ROUND_NEAREST, NULL);
    }
    /* coef = c 2^k, c in [2^30, 2^31] */
    const long long k = -16LL - en - sh;
    const int clip = k <= -32 || (k == -31 && c < (INT64_C(1) << 31));
    if (!clip)
        return;
    for (int t = 0; t < n_tensors; t++) {
        for (size_t i = bounds[t]; i < bounds[t + 1]; i++)
            grad[i] = tq_fx_sat16(tq_fx_shift_round((int64_t)grad[i] * c, 31, mode, rng));
        e[t] = clamp_exp((long long)e[t] + k + 31);
    }
}

/* ---- Adam ------------------------------------------------------------------------------------ */

tq_adam_fx_config tq_adam_fx_default_config(void)
{
    tq_adam_fx_config c;
    c.lr_q32 = 429497u;        /* 1e-4 */
    c.beta1_q32 = 3865470566u; /* 0.9 */
    c.beta2_q32 = 4290672329u; /* 0.999 */
    c.eps_q60 = UINT64_C(11529215046); /* 1e-8 */
    c.rounding = TQ_FX_ROUND_STOCHASTIC;
    return c;
}

void tq_adam_fx_state_init(tq_adam_fx_state *st)
{
    TQ_ASSERT(st);
    st->step = 0;
    st->beta1_pow_q32 = ONE_Q32;
    st->beta2_pow_q32 = ONE_Q32;
}

/* x * y 2^-32 rounded down, y <= 2^32, x < 2^64 (no overflow: the high part times y is
 * below 2^64 for x < 2^62... the callers keep x below 2^62) */
static uint64_t mul_q32(uint64_t x, uint64_t y)
{
    return (x >> 32) * y + (((x & 0xffffffffu) * y) >> 32);
}


/* the per-element update of one tensor with its constants (the reference loop) */
static void adam_elems(const tq_adam_fx_k *k, int16_t *P, int32_t *M, int32_t *R,
                       const int16_t *G, size_t cnt, tq_rng *rng)
{
    const int64_t b1 = k->b1, w1 = k->w1;
    const uint64_t b2 = k->b2, w2 = k->w2;
    for (size_t i = 0; i < cnt; i++) {
        const int64_t g = G[i];
        const int64_t mw = shr_near(b1 * M[i], k->s_m) + shr_near(w1 * g, k->s_g);
        const uint64_t ri = (uint64_t)R[i];
        const int64_t vw = shr_near((int64_t)tq_fx_mul_q30(ri * ri, b2), k->s_r) +
                           shr_near((int64_t)(w2 * (uint64_t)(g * g)), k->s_g2);
        const int32_t mi = tq_fx_sat32(shr_near(mw, k->sm));
        const int32_t rn =
            tq_fx_sat32(shr_near((int64_t)tq_fx_isqrt64_round((uint64_t)vw), k->sr));
        M[i] = mi;
        R[i] = rn;
        if (mi == 0)
            continue;
        uint64_t den = (uint64_t)rn + (uint64_t)k->eps_u;
        den = den ? den : 1;
        int64_t d = tq_fx_div_round(k->K * mi, den, k->sh, k->mode, rng);
        d = d > k->dmax ? k->dmax : d < -k->dmax ? -k->dmax : d;
        P[i] = tq_fx_sat16((int64_t)P[i] - d);
    }
}

static tq_status adam_step(int16_t *params, int *e_p, int32_t *m, int *e_m, int32_t *r,
                           int *e_r, tq_adam_fx_state *st, const int16_t *grad, const int *e_g,
                           const size_t *bounds, int n_tensors, const tq_adam_fx_config *cfg,
                           tq_rng *rng, const tq_exec *ex)
{
    if (!params || !e_p || !m || !e_m || !r || !e_r || !st || !grad || !e_g || !bounds ||
        n_tensors < 1 || !cfg)
        return TQ_ERR_ARG;
    if (cfg->lr_q32 == 0 || cfg->eps_q60 == 0 || cfg->eps_q60 > (UINT64_C(1) << 50) ||
        (cfg->rounding != TQ_FX_ROUND_NEAREST && cfg->rounding != TQ_FX_ROUND_STOCHASTIC) ||
        (cfg->rounding == TQ_FX_ROUND_STOCHASTIC && !rng))
        return TQ_ERR_ARG;
    if (st->step == UINT32_MAX)
        return TQ_ERR_RANGE;
    const tq_fx_round rmode = cfg->rounding;
    st->step++;
    st->beta1_pow_q32 = (st->beta1_pow_q32 * cfg->beta1_q32 + (UINT64_C(1) << 31)) >> 32;
    st->beta2_pow_q32 = (st->beta2_pow_q32 * cfg->beta2_q32 + (UINT64_C(1) << 31)) >> 32;
    const uint64_t bc1 = ONE_Q32 - st->beta1_pow_q32, bc2 = ONE_Q32 - st->beta2_pow_q32;
    const uint64_t sqrt_bc2 = bc2 >= ONE_Q32 ? ONE_Q32 : tq_fx_isqrt64_round(bc2 << 32);
    /* K = lr sqrt(bc2) / bc1 in Q32 (bc1 >= 1: beta1^t * 2^32 rounds below 2^32) */
    int64_t K = tq_fx_div_round((int64_t)(((uint64_t)cfg->lr_q32 * sqrt_bc2) >> 1), bc1, 1,
                                TQ_FX_ROUND_NEAREST, NULL);
    K = K > K_MAX ? K_MAX : K < 1 ? 1 : K;
    /* eps sqrt(bc2) in Q60 */
    const int64_t eps_bc = (int64_t)mul_q32(cfg->eps_q60, sqrt_bc2);
    const int ep_min = tq_fx_bitlen64(cfg->lr_q32) - 1 - 32 - 10;
    const int64_t b1 = (int64_t)((cfg->beta1_q32 + 2ull) >> 2), w1 = ONE_Q30 - b1;
    const uint64_t b2 = (cfg->beta2_q32 + 2ull) >> 2, w2 = (uint64_t)ONE_Q30 - b2;
    const tq_fx_round N = TQ_FX_ROUND_NEAREST;

    for (int t = 0; t < n_tensors; t++) {
        const size_t off = bounds[t], cnt = bounds[t + 1] - bounds[t];
        int16_t *P = params + off;
        int32_t *M = m + off, *R = r + off;
        const int16_t *G = grad + off;
        const int eg = e_g[t];
        /* parameter exponent floor (see nn_fx.h) */
        if (tq_fx_maxabs16(P, cnt) == 0) {
            e_p[t] = ep_min;
        } else if (e_p[t] < ep_min) {
            tq_fx_rescale16(P, cnt, ep_min - e_p[t], rmode, rng);
            e_p[t] = ep_min;
        }
        const int ep = e_p[t];
        const int64_t mg = tq_fx_maxabs16(G, cnt), mm = tq_fx_maxabs32(M, cnt);
        const uint64_t mr = (uint64_t)tq_fx_maxabs32(R, cnt);
        const int em = mm == 0 ? eg : e_m[t];
        const int er = mr == 0 ? eg : e_r[t];
        /* m = beta1 m + (1 - beta1) g at the exponent wm where the larger term's maximum
         * has 61 bits (the other moved to it, rounded if right): the sum stays < 2^62 */
        const int wm = imax(top(em - 30, (uint64_t)(b1 * mm)), top(eg - 30, (uint64_t)(w1 * mg))) - 61;
        const int64_t bm = tq_fx_align(b1 * mm, em - 30, wm, N, NULL) +
                           tq_fx_align(w1 * mg, eg - 30, wm, N, NULL);
        const int fm = tq_fx_fit_shift((uint64_t)bm, TQ_FX32_MAX);
        const int em_new = clamp_exp(fm == INT32_MIN ? eg : (long long)wm + fm);
        const int sm = em_new - wm;
        /* v = r^2 = beta2 r^2 + (1 - beta2) g^2 likewise at wv, made even for the root */
        int wv = imax(top(2 * er, tq_fx_mul_q30(mr * mr, b2)), top(2 * eg - 30, w2 * (uint64_t)(mg * mg))) - 61;
        if (wv % 2 != 0)
            wv++;
        const int64_t bv = tq_fx_align((int64_t)tq_fx_mul_q30(mr * mr, b2), 2 * er, wv, N, NULL) +
                           tq_fx_align((int64_t)(w2 * (uint64_t)(mg * mg)), 2 * eg - 30, wv,
                                       N, NULL);
        const int fr = tq_fx_fit_shift(tq_fx_isqrt64_round((uint64_t)bv), TQ_FX32_MAX);
        const int er_new = clamp_exp(fr == INT32_MIN ? eg : (long long)wv / 2 + fr);
        const int sr = er_new - wv / 2;
        int64_t eps_u = tq_fx_align(eps_bc, -60, er_new, N, NULL);
        eps_u = eps_u > EPS_UNITS_MAX ? EPS_UNITS_MAX : eps_u;
        const int sh = em_new - er_new - ep - 32;
        const int64_t dmax = tq_fx_shift_round(RATIO_CLAMP * K, 32 + ep, N, NULL);
        /* shifts of the four terms to their working exponents, and of the results */
        tq_adam_fx_k kt;
        kt.b1 = b1, kt.w1 = w1, kt.b2 = b2, kt.w2 = w2;
        kt.s_m = wm - (em - 30), kt.s_g = wm - (eg - 30);
        kt.s_r = wv - 2 * er, kt.s_g2 = wv - (2 * eg - 30);
        kt.sm = sm, kt.sr = sr, kt.sh = sh;
        kt.eps_u = eps_u, kt.K = K, kt.dmax = dmax, kt.mode = rmode;
        if (!tq_fx_fast(ex) || !tq_adam_elems_fast_fx(&kt, P, M, R, G, cnt, rng))
            adam_elems(&kt, P, M, R, G, cnt, rng);
        e_m[t] = em_new;
        e_r[t] = er_new;
        /* keep the parameter's max in [2^12, 2^14), moving it to [2^13, 2^14) when outside */
        const int32_t mp = tq_fx_maxabs16(P, cnt);
        if (mp >= (1 << 14) || (mp > 0 && mp < (1 << 12))) {
            const int s = tq_fx_fit_shift((uint64_t)mp, (1 << 14) - 1);
            tq_fx_rescale16(P, cnt, s, rmode, rng);
            e_p[t] = clamp_exp((long long)ep + s);
        }
    }
    return TQ_OK;
}

tq_status tq_adam_step_fx(int16_t *params, int *e_p, int32_t *m, int *e_m, int32_t *r,
                          int *e_r, tq_adam_fx_state *st, const int16_t *grad, const int *e_g,
                          const size_t *bounds, int n_tensors, const tq_adam_fx_config *cfg,
                          tq_rng *rng)
{
    return adam_step(params, e_p, m, e_m, r, e_r, st, grad, e_g, bounds, n_tensors, cfg, rng,
                     NULL);
}

tq_status tq_adam_step_ex_fx(int16_t *params, int *e_p, int32_t *m, int *e_m, int32_t *r,
                             int *e_r, tq_adam_fx_state *st, const int16_t *grad,
                             const int *e_g, const size_t *bounds, int n_tensors,
                             const tq_adam_fx_config *cfg, tq_rng *rng, const tq_exec *ex)
{
    return adam_step(params, e_p, m, e_m, r, e_r, st, grad, e_g, bounds, n_tensors, cfg, rng,
                     ex);
}
