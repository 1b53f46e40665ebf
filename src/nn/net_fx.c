/* tinyq — the paper's network in fixed point as a static plan on the fx kernels (net_fx.h).
 * Integer only. */
#include "tinyq/net_fx.h"

#include <string.h>

#include "tinyq/config.h"

#include "fx_fast.h"
#include "net_layout.h"
enum { T_C1W, T_C1B, T_C2W, T_C2B, T_F1W, T_F1B, T_F2W, T_F2B };

#define FC1_IN TQ_NET_H2_SIZE
#define FC1_OUT TQ_NET_H3_SIZE
#define FC2_OUT TQ_NET_N_ACTIONS

static const size_t net_bounds[TQ_NET_N_TENSORS + 1] = {
    OFF_C1W, OFF_C1B, OFF_C2W, OFF_C2B, OFF_F1W, OFF_F1B, OFF_F2W, OFF_F2B, TQ_NET_N_PARAMS};

const size_t *tq_net_fx_bounds(void)
{
    return net_bounds;
}

static const tq_conv_shape conv1 = {4, 84, 84, 16, 8, 4, 0};
static const tq_conv_shape conv2 = {16, 20, 20, 32, 4, 2, 0};

/* ---- workspace ---------------------------------------------------------------------------- */

typedef struct ws_stamp {
    uint32_t magic; /* STAMP_VALID after a forward, 0 once a backward used it */
    int32_t n, cap, e_h1, e_h2, e_h3, e_x;
    const int16_t *params, *x;
    tq_net_fx_scales scales;
} ws_stamp;
#define STAMP_VALID 0x7451fc7fu
#define STAMP_BYTES 128
typedef char ws_stamp_fits[(sizeof(ws_stamp) <= STAMP_BYTES) ? 1 : -1];

#define COL_ELEMS ((size_t)256 * 400) /* conv1's X_col; conv2's (256 x 81) is smaller */
#define DCOL_ELEMS ((size_t)256 * 81) /* conv2's dX_col; conv1 needs none */
#define WDW_ELEMS ((size_t)32 * 256)  /* conv2's dW, the largest but fc1's */
#define WDB_ELEMS ((size_t)256)

typedef struct ws_parts {
    int16_t *h1, *h2, *h3, *col;
    int64_t *dcol, *wide, *wdw, *wdb;
    size_t wide_elems;
} ws_parts;

/* bytes of a workspace of capacity cap; the forward-only one (infer) stops after `wide` */
static size_t ws_bytes(int cap, int backward)
{
    const size_t c = (size_t)cap;
    return STAMP_BYTES + 2 * c * (TQ_NET_H1_SIZE + TQ_NET_H2_SIZE + TQ_NET_H3_SIZE) +
           2 * COL_ELEMS + 8 * c * TQ_NET_H1_SIZE +
           (backward ? 8 * (DCOL_ELEMS + WDW_ELEMS + WDB_ELEMS) : 0);
}

size_t tq_net_train_ws_size_fx(void)
{
    return ws_bytes(TQ_MAX_BATCH, 1);
}

size_t tq_net_infer_ws_size_fx(void)
{
    return ws_bytes(1, 0);
}

static ws_parts split_ws(void *ws, int cap)
{
    /* every part's size is a multiple of 8 bytes, so the int64 parts stay 8-byte aligned */
    unsigned char *b = (unsigned char *)ws + STAMP_BYTES;
    const size_t c = (size_t)cap;
    ws_parts w;
    w.h1 = (int16_t *)(void *)b;
    w.h2 = w.h1 + c * TQ_NET_H1_SIZE;
    w.h3 = w.h2 + c * TQ_NET_H2_SIZE;
    w.col = w.h3 + c * TQ_NET_H3_SIZE;
    w.wide = (int64_t *)(void *)(w.col + COL_ELEMS);
    w.wide_elems = c * TQ_NET_H1_SIZE;
    w.dcol = w.wide + w.wide_elems; /* backward only: past the end of an infer workspace */
    w.wdw = w.dcol + DCOL_ELEMS;
    w.wdb = w.wdw + WDW_ELEMS;
    return w;
}

/* ---- init and input ----------------------------------------------------------------------------- */

void tq_net_fx_obs_from_u8(int16_t *x, const uint8_t *gray, size_t count)
{
    TQ_ASSERT(count == 0 || (x && gray));
    for (size_t i = 0; i < count; i++) /* round(g 2^14 / 255), half up */
        x[i] = (int16_t)(((uint32_t)gray[i] * 32768u + 255u) / 510u);
}

void tq_net_init_fx(int16_t *params, tq_net_fx_scales *scales, tq_rng *rng)
{
    TQ_ASSERT(params && scales && rng);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        int16_t *p = params + t[i].offset;
        if (t[i].ndim == 1) {
            for (size_t j = 0; j < t[i].count; j++)
                p[j] = 0;
            scales->e[i] = -24;
            continue;
        }
        const int rf = t[i].ndim == 4 ? t[i].shape[2] * t[i].shape[3] : 1;
        const uint64_t fans = (uint64_t)(t[i].shape[1] * rf + t[i].shape[0] * rf);
        /* a 2^28 = sqrt(6 2^56 / fans) */
        const uint64_t a28 = tq_fx_isqrt64((UINT64_C(6) << 56) / fans);
        const int sh = tq_fx_bitlen64(a28) - 14; /* L = a28 >> sh in [2^13, 2^14) */
        const uint32_t L = (uint32_t)(sh >= 0 ? a28 >> sh : a28 << -sh);
        scales->e[i] = sh - 28;
        for (size_t j = 0; j < t[i].count; j++)
            p[j] = (int16_t)((int32_t)tq_rng_below(rng, 2 * L + 1) - (int32_t)L);
    }
}

/* ---- forward ------------------------------------------------------------------------------------- */

static int exp_ok(int e)
{
    return e >= TQ_FX_EXP_MIN && e <= TQ_FX_EXP_MAX;
}

static int scales_ok(const tq_net_fx_scales *s)
{
    for (int i = 0; i < TQ_NET_N_TENSORS; i++)
        if (!exp_ok(s->e[i]))
            return 0;
    return 1;
}

#define N_ TQ_FX_ROUND_NEAREST

/* 1 if x holds -32768, outside fx16 (the GEMM's int32 pair sums rely on the symmetric range) */
static int has_int16_min(const int16_t *x, size_t n)
{
    int bad = 0;
    for (size_t i = 0; i < n; i++)
        bad |= x[i] == INT16_MIN;
    return bad;
}

/* ReLU on a wide result and its requantization to fx16, keeping the ReLU mask exact: a
 * positive value that would round to 0 is stored as 1 unit (error below 1 unit instead of
 * 1/2), so the backward masks exactly where the exact pre-activation was positive. */
static int relu_requant(int16_t *h, int64_t *wide, size_t cnt, int e_wide, const tq_exec *ex)
{
    tq_relu_wide_fx(wide, cnt);
    const int e = tq_fx_requant16_auto(h, wide, cnt, e_wide, N_, NULL);
    if (tq_fx_fast(ex)) /* the same test without a branch (h >= 0 here), which vectorizes */
        for (size_t i = 0; i < cnt; i++)
            h[i] = (int16_t)(h[i] | ((wide[i] > 0) & (h[i] == 0)));
    else
        for (size_t i = 0; i < cnt; i++)
            if (wide[i] > 0 && h[i] == 0)
                h[i] = 1;
    return e;
}

static tq_status forward_cap(int16_t *q, int *e_q, void *ws, int cap, const int16_t *params,
                             const tq_net_fx_scales *sc, const int16_t *x, int e_x, int n,
                             const tq_exec *ex)
{
    if (!q || !e_q || !ws || !params || !sc || !x || n < 1 || n > cap || !exp_ok(e_x) ||
        !scales_ok(sc))
        return TQ_ERR_ARG;
    if (has_int16_min(x, (size_t)n * TQ_NET_IN_SIZE) || has_int16_min(params, TQ_NET_N_PARAMS))
        return TQ_ERR_RANGE;
    ws_parts w = split_ws(ws, cap);
    const int *e = sc->e;
    size_t cnt = (size_t)n * TQ_NET_H1_SIZE;
    int ew = tq_conv_forward_ex_fx(w.wide, w.col, x, e_x, params + OFF_C1W, e[T_C1W],
                                   params + OFF_C1B, e[T_C1B], n, &conv1, ex);
    const int e_h1 = relu_requant(w.h1, w.wide, cnt, ew, ex);
    cnt = (size_t)n * TQ_NET_H2_SIZE;
    ew = tq_conv_forward_ex_fx(w.wide, w.col, w.h1, e_h1, params + OFF_C2W, e[T_C2W],
                               params + OFF_C2B, e[T_C2B], n, &conv2, ex);
    const int e_h2 = relu_requant(w.h2, w.wide, cnt, ew, ex);
    cnt = (size_t)n * TQ_NET_H3_SIZE;
    ew = tq_dense_forward_ex_fx(w.wide, w.h2, e_h2, params + OFF_F1W, e[T_F1W],
                                params + OFF_F1B, e[T_F1B], n, FC1_IN, FC1_OUT, ex);
    const int e_h3 = relu_requant(w.h3, w.wide, cnt, ew, ex);
    ew = tq_dense_forward_ex_fx(w.wide, w.h3, e_h3, params + OFF_F2W, e[T_F2W],
                                params + OFF_F2B, e[T_F2B], n, FC1_OUT, FC2_OUT, ex);
    *e_q = tq_fx_requant16_auto(q, w.wide, (size_t)n * FC2_OUT, ew, N_, NULL);
    ws_stamp st;
    memset(&st, 0, sizeof st);
    st.magic = STAMP_VALID;
    st.n = n, st.cap = cap, st.e_h1 = e_h1, st.e_h2 = e_h2, st.e_h3 = e_h3, st.e_x = e_x;
    st.params = params, st.x = x, st.scales = *sc;
    memcpy(ws, &st, sizeof st);
    return TQ_OK;
}

tq_status tq_net_forward_fx(int16_t *q, int *e_q, void *ws, const int16_t *params,
                            const tq_net_fx_scales *scales, const int16_t *x, int e_x, int n)
{
    return forward_cap(q, e_q, ws, TQ_MAX_BATCH, params, scales, x, e_x, n, NULL);
}

tq_status tq_net_forward_ex_fx(int16_t *q, int *e_q, void *ws, const int16_t *params,
                               const tq_net_fx_scales *scales, const int16_t *x, int e_x, int n,
                               const tq_exec *ex)
{
    return forward_cap(q, e_q, ws, TQ_MAX_BATCH, params, scales, x, e_x, n, ex);
}

tq_status tq_net_infer_fx(int16_t *q, int *e_q, void *infer_ws, const int16_t *params,
                          const tq_net_fx_scales *scales, const int16_t *x, int e_x)
{
    return forward_cap(q, e_q, infer_ws, 1, params, scales, x, e_x, 1, NULL);
}

tq_status tq_net_infer_ex_fx(int16_t *q, int *e_q, void *infer_ws, const int16_t *params,
                             const tq_net_fx_scales *scales, const int16_t *x, int e_x,
                             const tq_exec *ex)
{
    return forward_cap(q, e_q, infer_ws, 1, params, scales, x, e_x, 1, ex);
}

tq_status tq_net_fx_activations(tq_net_fx_acts *a, const void *ws)
{
    if (!a || !ws)
        return TQ_ERR_ARG;
    ws_stamp st;
    memcpy(&st, ws, sizeof st);
    if (st.magic != STAMP_VALID)
        return TQ_ERR_STATE;
    ws_parts w = split_ws((void *)(uintptr_t)ws, st.cap);
    a->h1 = w.h1, a->h2 = w.h2, a->h3 = w.h3;
    a->e_h1 = st.e_h1, a->e_h2 = st.e_h2, a->e_h3 = st.e_h3, a->n = st.n;
    return TQ_OK;
}

/* ---- backward ------------------------------------------------------------------------------------ */

/* wide gradient masked by the forward output y (ReLU'), requantized into y's storage */
static int mask_requant(int16_t *y_to_dz, int64_t *wide, size_t cnt, int e_wide,
                        const tq_exec *ex)
{
    if (tq_fx_fast(ex)) /* the same as a select, which vectorizes */
        for (size_t i = 0; i < cnt; i++)
            wide[i] = y_to_dz[i] > 0 ? wide[i] : 0;
    else
        for (size_t i = 0; i < cnt; i++)
            if (y_to_dz[i] <= 0)
                wide[i] = 0;
    return tq_fx_requant16_auto(y_to_dz, wide, cnt, e_wide, N_, NULL);
}

/* fc1's weight gradient dW (256, 2592) = dz3^T (256, N) h2 (N, 2592) in row chunks that fit
 * the wide buffer: pass 1 finds max |dW|, pass 2 requantizes with the exponent it implies */
static int fc1_dw(int16_t *gw, int64_t *wide, size_t wide_elems, const int16_t *dz3,
                  const int16_t *h2, int n, int e_src, const tq_exec *ex)
{
    int rows = (int)(wide_elems / FC1_IN);
    rows = rows > FC1_OUT ? FC1_OUT : rows;
    TQ_ASSERT(rows >= 1);
    uint64_t mx = 0;
    for (int o0 = 0; o0 < FC1_OUT; o0 += rows) {
        const int r = FC1_OUT - o0 < rows ? FC1_OUT - o0 : rows;
        tq_gemm_ex_fx(wide, dz3 + o0, h2, r, FC1_IN, n, FC1_OUT, FC1_IN, FC1_IN, TQ_GEMM_TRANS_A,
                      ex);
        const uint64_t m = tq_fx_maxabs64(wide, (size_t)r * FC1_IN);
        mx = m > mx ? m : mx;
    }
    int s = tq_fx_fit_shift(mx, TQ_FX16_MAX);
    long long e = mx == 0 ? e_src : (long long)e_src + s;
    e = e < TQ_FX_EXP_MIN ? TQ_FX_EXP_MIN : e > TQ_FX_EXP_MAX ? TQ_FX_EXP_MAX : e;
    s = (int)(e - e_src);
    for (int o0 = 0; o0 < FC1_OUT; o0 += rows) {
        const int r = FC1_OUT - o0 < rows ? FC1_OUT - o0 : rows;
        if (rows < FC1_OUT) /* one chunk: pass 1's result is still there */
            tq_gemm_ex_fx(wide, dz3 + o0, h2, r, FC1_IN, n, FC1_OUT, FC1_IN, FC1_IN,
                          TQ_GEMM_TRANS_A, ex);
        tq_fx_requant16(gw + (size_t)o0 * FC1_IN, wide, (size_t)r * FC1_IN, s, N_, NULL);
    }
    return (int)e;
}

tq_status tq_net_backward_fx(int16_t *grads, tq_net_fx_scales *gs, void *ws,
                             const int16_t *params, const tq_net_fx_scales *sc,
                             const int16_t *x, const int16_t *dq, int e_dq, int n)
{
    return tq_net_backward_ex_fx(grads, gs, ws, params, sc, x, dq, e_dq, n, NULL);
}

tq_status tq_net_backward_ex_fx(int16_t *grads, tq_net_fx_scales *gs, void *ws,
                                const int16_t *params, const tq_net_fx_scales *sc,
                                const int16_t *x, const int16_t *dq, int e_dq, int n,
                                const tq_exec *ex)
{
    if (!grads || !gs || !ws || !params || !sc || !x || !dq || n < 1 || n > TQ_MAX_BATCH ||
        !exp_ok(e_dq))
        return TQ_ERR_ARG;
    if (has_int16_min(dq, (size_t)n * FC2_OUT))
        return TQ_ERR_RANGE;
    ws_stamp st;
    memcpy(&st, ws, sizeof st);
    if (st.magic != STAMP_VALID || st.cap != TQ_MAX_BATCH || st.n != n || st.params != params ||
        st.x != x ||
        memcmp(&st.scales, sc, sizeof *sc) != 0)
        return TQ_ERR_STATE;
    st.magic = 0;
    memcpy(ws, &st, sizeof st);
    ws_parts w = split_ws(ws, TQ_MAX_BATCH);
    const int *e = sc->e;
    int *ge = gs->e;
    /* fc2: dW, db, and dh3 (wide) -> dz3 in h3's place */
    tq_dense_backward_ex_fx(w.wide, w.wdw, w.wdb, dq, w.h3, params + OFF_F2W, n, FC1_OUT, FC2_OUT,
                            ex);
    ge[T_F2W] = tq_fx_requant16_auto(grads + OFF_F2W, w.wdw, (size_t)FC2_OUT * FC1_OUT,
                                     e_dq + st.e_h3, N_, NULL);
    ge[T_F2B] = tq_fx_requant16_auto(grads + OFF_F2B, w.wdb, FC2_OUT, e_dq, N_, NULL);
    const int e_dz3 =
        mask_requant(w.h3, w.wide, (size_t)n * FC1_OUT, e_dq + e[T_F2W], ex);
    /* fc1: dW in chunks, db, dh2 -> dz2 in h2's place */
    ge[T_F1W] = fc1_dw(grads + OFF_F1W, w.wide, w.wide_elems, w.h3, w.h2, n, e_dz3 + st.e_h2, ex);
    for (int o = 0; o < FC1_OUT; o++) {
        int64_t s = 0;
        for (int i = 0; i < n; i++)
            s += w.h3[(size_t)i * FC1_OUT + o];
        w.wdb[o] = s;
    }
    ge[T_F1B] = tq_fx_requant16_auto(grads + OFF_F1B, w.wdb, FC1_OUT, e_dz3, N_, NULL);
    tq_gemm_ex_fx(w.wide, w.h3, params + OFF_F1W, n, FC1_IN, FC1_OUT, FC1_OUT, FC1_IN, FC1_IN, 0,
                  ex);
    const int e_dz2 = mask_requant(w.h2, w.wide, (size_t)n * FC1_IN, e_dz3 + e[T_F1W], ex);
    /* conv2: dW, db, dh1 -> dz1 in h1's place */
    tq_conv_backward_ex_fx(w.wide, w.wdw, w.wdb, w.col, w.dcol, w.h2, w.h1, params + OFF_C2W, n,
                           &conv2, ex);
    ge[T_C2W] = tq_fx_requant16_auto(grads + OFF_C2W, w.wdw, (size_t)32 * 256,
                                     e_dz2 + st.e_h1, N_, NULL);
    ge[T_C2B] = tq_fx_requant16_auto(grads + OFF_C2B, w.wdb, 32, e_dz2, N_, NULL);
    const int e_dz1 =
        mask_requant(w.h1, w.wide, (size_t)n * TQ_NET_H1_SIZE, e_dz2 + e[T_C2W], ex);
    /* conv1: no input gradient */
    tq_conv_backward_ex_fx(NULL, w.wdw, w.wdb, w.col, NULL, w.h1, x, params + OFF_C1W, n, &conv1,
                           ex);
    ge[T_C1W] = tq_fx_requant16_auto(grads + OFF_C1W, w.wdw, (size_t)16 * 256,
                                     e_dz1 + st.e_x, N_, NULL);
    ge[T_C1B] = tq_fx_requant16_auto(grads + OFF_C1B, w.wdb, 16, e_dz1, N_, NULL);
    return TQ_OK;
}

/* ---- learn step --------------------------------------------------------------------------------- */

tq_net_fx_learn_config tq_net_fx_learn_default_config(void)
{
    tq_net_fx_learn_config c;
    c.gamma_q30 = 1063004406u; /* 0.99 * 2^30 */
    c.loss = TQ_LOSS_MSE;
    c.huber_delta_q16 = 1u << 16;
    c.max_norm_q16 = 10u << 16;
    c.adam = tq_adam_fx_default_config();
    return c;
}

void tq_net_fx_opt_init(tq_net_fx_opt *opt, int32_t *m, int32_t *r)
{
    TQ_ASSERT(opt && m && r);
    memset(m, 0, sizeof(int32_t) * TQ_NET_N_PARAMS);
    memset(r, 0, sizeof(int32_t) * TQ_NET_N_PARAMS);
    opt->m = m;
    opt->r = r;
    memset(&opt->m_scales, 0, sizeof opt->m_scales);
    memset(&opt->r_scales, 0, sizeof opt->r_scales);
    tq_adam_fx_state_init(&opt->adam);
}

/* the arguments both learn calls check: config, rng, batch size and actions */
static int learn_args_ok(const tq_net_fx_learn_config *cfg, const tq_rng *rng,
                         const uint8_t *action, int n)
{
    if (!cfg || !action || n < 1 || n > TQ_MAX_BATCH ||
        (cfg->loss == TQ_LOSS_HUBER && cfg->huber_delta_q16 < 1) ||
        (cfg->loss != TQ_LOSS_MSE && cfg->loss != TQ_LOSS_HUBER) ||
        (cfg->adam.rounding == TQ_FX_ROUND_STOCHASTIC && !rng))
        return 0;
    for (int i = 0; i < n; i++)
        if (action[i] >= TQ_NET_N_ACTIONS)
            return 0;
    return 1;
}

tq_status tq_net_learn_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                          tq_net_fx_scales *scales, tq_net_fx_opt *opt, int16_t *grads,
                          tq_net_fx_scales *g_scales, void *ws, tq_rng *rng,
                          const int16_t *target_params, const tq_net_fx_scales *target_scales,
                          const int16_t *s, int e_s, const uint8_t *action,
                          const int16_t *reward, int e_r, const uint8_t *done,
                          const int16_t *s_next, int n, const tq_net_fx_learn_config *cfg)
{
    return tq_net_learn_ex_fx(stats, params, scales, opt, grads, g_scales, ws, rng,
                              target_params, target_scales, s, e_s, action, reward, e_r, done,
                              s_next, n, cfg, NULL);
}

tq_status tq_net_learn_ex_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                             tq_net_fx_scales *scales, tq_net_fx_opt *opt, int16_t *grads,
                             tq_net_fx_scales *g_scales, void *ws, tq_rng *rng,
                             const int16_t *target_params,
                             const tq_net_fx_scales *target_scales, const int16_t *s, int e_s,
                             const uint8_t *action, const int16_t *reward, int e_r,
                             const uint8_t *done, const int16_t *s_next, int n,
                             const tq_net_fx_learn_config *cfg, const tq_exec *ex)
{
    if (!params || !scales || !opt || !opt->m || !opt->r || !grads || !g_scales || !ws ||
        !target_params || !target_scales || !s || !reward || !done || !s_next ||
        !learn_args_ok(cfg, rng, action, n) || !exp_ok(e_r) || cfg->gamma_q30 > (1u << 30))
        return TQ_ERR_ARG;
    int16_t qn[TQ_MAX_BATCH * TQ_NET_N_ACTIONS], y[TQ_MAX_BATCH];
    int e_qn, e_y;
    tq_status st =
        tq_net_forward_ex_fx(qn, &e_qn, ws, target_params, target_scales, s_next, e_s, n, ex);
    if (st != TQ_OK)
        return st;
    st = tq_td_target_fx(y, &e_y, qn, e_qn, reward, e_r, done, cfg->gamma_q30, n,
                         TQ_NET_N_ACTIONS);
    if (st != TQ_OK)
        return st;
    return tq_net_learn_target_ex_fx(stats, params, scales, opt, grads, g_scales, ws, rng, s,
                                     e_s, action, y, e_y, n, cfg, ex);
}

tq_status tq_net_learn_target_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                                 tq_net_fx_scales *scales, tq_net_fx_opt *opt, int16_t *grads,
                                 tq_net_fx_scales *g_scales, void *ws, tq_rng *rng,
                                 const int16_t *s, int e_s, const uint8_t *action,
                                 const int16_t *y, int e_y, int n,
                                 const tq_net_fx_learn_config *cfg)
{
    return tq_net_learn_target_ex_fx(stats, params, scales, opt, grads, g_scales, ws, rng, s,
                                     e_s, action, y, e_y, n, cfg, NULL);
}

tq_status tq_net_learn_target_ex_fx(tq_net_fx_learn_stats *stats, int16_t *params,
                                    tq_net_fx_scales *scales, tq_net_fx_opt *opt,
                                    int16_t *grads, tq_net_fx_scales *g_scales, void *ws,
                                    tq_rng *rng, const int16_t *s, int e_s,
                                    const uint8_t *action, const int16_t *y, int e_y, int n,
                                    const tq_net_fx_learn_config *cfg, const tq_exec *ex)
{
    if (!params || !scales || !opt || !opt->m || !opt->r || !grads || !g_scales || !ws || !s ||
        !y || !learn_args_ok(cfg, rng, action, n) || !exp_ok(e_y))
        return TQ_ERR_ARG;
    int16_t q[TQ_MAX_BATCH * TQ_NET_N_ACTIONS], dq[TQ_MAX_BATCH * TQ_NET_N_ACTIONS];
    int e_q, e_dq;
    tq_net_fx_learn_stats out;
    tq_status st = tq_net_forward_ex_fx(q, &e_q, ws, params, scales, s, e_s, n, ex);
    if (st != TQ_OK)
        return st;
    st = tq_td_loss_fx(&out.loss, &out.e_loss, dq, &e_dq, q, e_q, action, y, e_y, n,
                       TQ_NET_N_ACTIONS, cfg->loss, cfg->huber_delta_q16);
    if (st != TQ_OK)
        return st;
    st = tq_net_backward_ex_fx(grads, g_scales, ws, params, scales, s, dq, e_dq, n, ex);
    if (st != TQ_OK)
        return st;
    if (cfg->max_norm_q16)
        tq_clip_grad_norm_fx(grads, g_scales->e, &out.grad_norm, &out.e_grad_norm, net_bounds,
                             TQ_NET_N_TENSORS, cfg->max_norm_q16, cfg->adam.rounding, rng);
    else
        tq_grad_norm_fx(&out.grad_norm, &out.e_grad_norm, grads, g_scales->e, net_bounds,
                        TQ_NET_N_TENSORS);
    st = tq_adam_step_ex_fx(params, scales->e, opt->m, opt->m_scales.e, opt->r,
                            opt->r_scales.e, &opt->adam, grads, g_scales->e, net_bounds,
                            TQ_NET_N_TENSORS, &cfg->adam, rng, ex);
    if (st != TQ_OK)
        return st;
    if (stats)
        *stats = out;
    return TQ_OK;
}
