/* tinyq — the int8 network, batch 1 (integer only). */
#include "tinyq/config.h"
#include "tinyq/net_s8.h"

#include "s8_dot.h"

static const tq_conv_shape conv1 = {4, 84, 84, 16, 8, 4, 0};
static const tq_conv_shape conv2 = {16, 20, 20, 32, 4, 2, 0};

enum {
    WS_H1 = 0,
    WS_COL = WS_H1 + TQ_NET_H1_SIZE,
    WS_END = WS_COL + TQ_CONV_S8_COLS * TQ_S8_PATCH_BYTES * 256, /* both convs: 256 taps */
    WS_H3 = WS_H1 /* int16, over h1 once conv2 has read it */
};
_Static_assert(TQ_NET_H3_SIZE * 2 <= TQ_NET_H1_SIZE, "h3 fits over h1");
_Static_assert(TQ_NET_H2_SIZE * 2 <= TQ_NET_IN_SIZE, "h2 (int16) fits over the input");
_Static_assert(WS_END <= TQ_NET_S8_WS_MAX, "TQ_NET_S8_WS_MAX");
/* fc1's int32 sums stay exact for any int8 weights (the per-row test below allows bigger
 * biases where the weights are smaller) */
_Static_assert((int64_t)TQ_NET_H2_SIZE * TQ_NET_S8_H2_MAX * 127 <= INT32_MAX, "fc1 bound");

size_t tq_net_infer_ws_size_s8(void)
{
    return (size_t)WS_END;
}

void tq_net_layer_s8(int layer, int32_t *q, int8_t *ws, const tq_net_s8 *m, int8_t *x)
{
    TQ_ASSERT(tq_conv_scratch_size_s8(&conv1) <= (size_t)(WS_END - WS_COL));
    TQ_ASSERT(tq_conv_scratch_size_s8(&conv2) <= (size_t)(WS_END - WS_COL));
    TQ_ASSERT(((uintptr_t)(void *)ws & 3u) == 0 && ((uintptr_t)(void *)x & 3u) == 0);
    /* int16 views of byte buffers: the kernels access them by memcpy (or asm on DSP) */
    int16_t *h3 = (int16_t *)(void *)(ws + WS_H3);
    int16_t *h2 = (int16_t *)(void *)x; /* conv1 was x's only reader */
    tq_s8_requant rq;
    rq.act_max = 127;
    switch (layer) {
    case 0:
        rq.mult = m->conv1_m, rq.shift = m->conv1_s, rq.out_zp = rq.act_min = m->h1_zp;
        tq_conv_forward_s8(ws + WS_H1, ws + WS_COL, x, m->conv1_w, m->conv1_kb, m->in_zp, &rq,
                           &conv1);
        break;
    case 1:
        rq.mult = m->conv2_m, rq.shift = m->conv2_s, rq.out_zp = rq.act_min = m->h2_zp;
        rq.act_max = TQ_NET_S8_H2_MAX;
        tq_conv_forward16_s8(h2, ws + WS_COL, ws + WS_H1, m->conv2_w, m->conv2_kb, m->h1_zp,
                             &rq, &conv2);
        break;
    case 2:
        rq.mult = m->fc1_m, rq.shift = m->fc1_s, rq.out_zp = rq.act_min = m->h3_zp;
        rq.act_max = INT16_MAX;
        tq_dense_forward16x16_s8(h3, h2, m->fc1_w, m->fc1_kb, &rq, TQ_NET_H2_SIZE,
                                 TQ_NET_H3_SIZE);
        break;
    default:
        TQ_ASSERT(layer == 3);
        tq_dense_acc16_s8(q, h3, m->fc2_w, m->fc2_kb, TQ_NET_H3_SIZE, TQ_NET_N_ACTIONS);
        break;
    }
}

tq_status tq_net_infer_s8(int32_t *q, int8_t *ws, const tq_net_s8 *m, int8_t *x)
{
    if (!q || !ws || !m || !x || ((uintptr_t)(void *)ws & 3u) || ((uintptr_t)(void *)x & 3u))
        return TQ_ERR_ARG;
    if (m->h2_zp != 0 || m->h3_zp != 0) /* an earlier format, e.g. an old exported header */
        return TQ_ERR_RANGE;
    for (int l = 0; l < TQ_NET_S8_LAYERS; l++)
        tq_net_layer_s8(l, q, ws, m, x);
    return TQ_OK;
}

int tq_net_greedy_s8(const int32_t *q)
{
    int best = 0;
    for (int a = 1; a < TQ_NET_N_ACTIONS; a++)
        if (q[a] > q[best])
            best = a;
    return best;
}

void tq_net_s8_fold(tq_net_s8 *m)
{
    tq_s8_fold_bias(m->conv1_kb, m->conv1_b, m->conv1_w, m->in_zp, 16, 256);
    tq_s8_fold_bias(m->conv2_kb, m->conv2_b, m->conv2_w, m->h1_zp, 32, 256);
    for (int o = 0; o < 256; o++) /* h2's zero point is 0: nothing to fold */
        m->fc1_kb[o] = m->fc1_b[o];
    for (int a = 0; a < TQ_NET_N_ACTIONS; a++) /* h3's zero point is 0: nothing to fold */
        m->fc2_kb[a] = m->fc2_b[a];
}

/* the folded bias of one channel in 64 bits (so an overflow is seen, not wrapped) */
static int64_t fold64(int32_t b, const int8_t *w, int32_t zp, int k)
{
    int64_t s = 0;
    for (int i = 0; i < k; i++)
        s += w[i];
    return (int64_t)b - (int64_t)zp * s;
}

typedef struct layer_view {
    const char *name;
    const int8_t *w;
    const int32_t *b, *kb, *mult, *shift;
    int out, in;
    int32_t in_zp;
} layer_view;

tq_status tq_net_s8_check(const tq_net_s8 *m, const char **what, size_t *index)
{
    const char *dummy;
    size_t di;
    if (!what)
        what = &dummy;
    if (!index)
        index = &di;
    *what = NULL;
    *index = 0;
    const int32_t zps[2] = {m->in_zp, m->h1_zp};
    static const char *const zp_names[2] = {"input zero point out of -128..127",
                                            "h1 zero point out of -128..127"};
    for (int i = 0; i < 2; i++)
        if (zps[i] < -128 || zps[i] > 127) {
            *what = zp_names[i];
            return TQ_ERR_RANGE;
        }
    if (m->h2_zp != 0) {
        *what = "h2 zero point is not 0 (h2 is int16 0..4095 since tinyq's int16-h2 format)";
        return TQ_ERR_RANGE;
    }
    if (m->h3_zp != 0) {
        *what = "h3 zero point is not 0 (h3 is int16 0..32767)";
        return TQ_ERR_RANGE;
    }
    for (int i = 0; i < TQ_NET_N_ACTIONS * 256; i++)
        if (m->fc2_w[i] == INT16_MIN) {
            *what = "fc2.weight value -32768";
            *index = (size_t)i;
            return TQ_ERR_RANGE;
        }
    for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
        if (m->fc2_kb[a] != m->fc2_b[a]) {
            *what = "fc2 folded bias inconsistent";
            *index = (size_t)a;
            return TQ_ERR_RANGE;
        }
    const layer_view L[3] = {
        {"conv1", m->conv1_w, m->conv1_b, m->conv1_kb, m->conv1_m, m->conv1_s, 16, 256,
         m->in_zp},
        {"conv2", m->conv2_w, m->conv2_b, m->conv2_kb, m->conv2_m, m->conv2_s, 32, 256,
         m->h1_zp},
        {"fc1", m->fc1_w, m->fc1_b, m->fc1_kb, m->fc1_m, m->fc1_s, 256, TQ_NET_H2_SIZE,
         m->h2_zp},
    };
    static const char *const w_bad[3] = {"conv1.weight value -128", "conv2.weight value -128",
                                         "fc1.weight value -128"};
    static const char *const m_bad[3] = {"conv1 multiplier not 0 nor in [2^30, 2^31)",
                                         "conv2 multiplier not 0 nor in [2^30, 2^31)",
                                         "fc1 multiplier not 0 nor in [2^30, 2^31)"};
    static const char *const s_bad[3] = {"conv1 shift out of -31..7", "conv2 shift out of -31..7",
                                         "fc1 shift out of -31..7"};
    static const char *const kb_bad[3] = {
        "conv1 folded bias inconsistent or out of int32", "conv2 folded bias inconsistent or out of int32",
        "fc1 folded bias inconsistent or out of int32"};
    for (int l = 0; l < 3; l++) {
        const layer_view *v = &L[l];
        for (size_t i = 0; i < (size_t)v->out * (size_t)v->in; i++)
            if (v->w[i] == -128) {
                *what = w_bad[l];
                *index = i;
                return TQ_ERR_RANGE;
            }
        for (int o = 0; o < v->out; o++) {
            if (v->mult && v->mult[o] != 0 && v->mult[o] < (INT32_C(1) << 30)) {
                *what = m_bad[l];
                *index = (size_t)o;
                return TQ_ERR_RANGE;
            }
            if (v->shift && (v->shift[o] < TQ_S8_SHIFT_MIN || v->shift[o] > TQ_S8_SHIFT_MAX)) {
                *what = s_bad[l];
                *index = (size_t)o;
                return TQ_ERR_RANGE;
            }
            int64_t kb = fold64(v->b[o], v->w + (size_t)o * (size_t)v->in, v->in_zp, v->in);
            if (kb != (int64_t)v->kb[o]) {
                *what = kb_bad[l];
                *index = (size_t)o;
                return TQ_ERR_RANGE;
            }
        }
    }
    for (int o = 0; o < 256; o++) {
        /* every partial sum of fc1's row o lies within |bias| + 4095 * sum |w| */
        const int8_t *w = m->fc1_w + (size_t)o * TQ_NET_H2_SIZE;
        int64_t s = 0;
        for (int i = 0; i < TQ_NET_H2_SIZE; i++)
            s += w[i] < 0 ? -w[i] : w[i];
        int64_t b = m->fc1_b[o];
        if ((b < 0 ? -b : b) + s * TQ_NET_S8_H2_MAX > INT32_MAX) {
            *what = "fc1 bias too large: |bias| + 4095 * sum |w| exceeds int32";
            *index = (size_t)o;
            return TQ_ERR_RANGE;
        }
    }
    return TQ_OK;
}
