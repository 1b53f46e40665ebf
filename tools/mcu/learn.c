/* tinyq firmware — DQN learn steps in fixed point on recorded transitions (learn.h), shared
 * by the training firmware and `tinyq learn` on the host. Integer only. */
#include "learn.h"

#include <string.h>

static const char *const tensor_names[TQ_NET_N_TENSORS] = {
    "conv1.weight", "conv1.bias", "conv2.weight", "conv2.bias",
    "fc1.weight",   "fc1.bias",   "fc2.weight",   "fc2.bias",
};

uint32_t tq_mcu_fnv1a(uint32_t h, const void *p, size_t n)
{
    const uint8_t *b = p;
    for (size_t i = 0; i < n; i++) {
        h ^= b[i];
        h *= 16777619u;
    }
    return h;
}

/* the values' bytes in little-endian order whatever the machine */
static uint32_t hash16(uint32_t h, const int16_t *x, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint16_t u = (uint16_t)x[i];
        uint8_t b[2] = {(uint8_t)(u & 0xffu), (uint8_t)(u >> 8)};
        h = tq_mcu_fnv1a(h, b, 2);
    }
    return h;
}
static uint32_t hash32(uint32_t h, const int32_t *x, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint32_t u = (uint32_t)x[i];
        uint8_t b[4] = {(uint8_t)(u & 0xffu), (uint8_t)((u >> 8) & 0xffu),
                        (uint8_t)((u >> 16) & 0xffu), (uint8_t)(u >> 24)};
        h = tq_mcu_fnv1a(h, b, 4);
    }
    return h;
}
static uint32_t hash_scales(uint32_t h, const tq_net_fx_scales *s)
{
    int32_t e[TQ_NET_N_TENSORS];
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        e[t] = s->e[t];
    return hash32(h, e, TQ_NET_N_TENSORS);
}

char *tq_mcu_fmt_i64(char *p, int64_t v)
{
    char tmp[24];
    int n = 0;
    uint64_t u = v < 0 ? 0u - (uint64_t)v : (uint64_t)v;
    do {
        tmp[n++] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u);
    if (v < 0)
        *p++ = '-';
    while (n)
        *p++ = tmp[--n];
    return p;
}

static char *put_str(char *p, const char *s)
{
    while (*s)
        *p++ = *s++;
    return p;
}

static char *put_hex32(char *p, uint32_t v)
{
    for (int i = 7; i >= 0; i--)
        *p++ = "0123456789abcdef"[(v >> (4 * i)) & 15u];
    return p;
}

void tq_mcu_learn_begin(tq_mcu_learn_state *st, const tq_mcu_learn_data *d,
                        const tq_mcu_learn_setup *su, const tq_mcu_learn_mem *mem)
{
    memcpy(mem->params, d->init_params, sizeof(int16_t) * TQ_NET_N_PARAMS);
    memcpy(mem->target, d->init_params, sizeof(int16_t) * TQ_NET_N_PARAMS);
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        st->scales.e[t] = st->target_scales.e[t] = d->init_scales[t];
    tq_net_fx_opt_init(&st->opt, mem->m, mem->r);
    tq_rng_seed(&st->rng, su->seed, 11);
}

/* stack i of the table as network input (4, 84, 84) at TQ_NET_FX_OBS_EXP */
static void load_stack(int16_t *x, const tq_mcu_learn_data *d, int i)
{
    uint8_t gray[TQ_MCU_FRAME];
    for (int k = 0; k < 4; k++) {
        const int8_t *f = d->frames[d->index[i][k]];
        for (int j = 0; j < TQ_MCU_FRAME; j++)
            gray[j] = (uint8_t)(f[j] + 128);
        tq_net_fx_obs_from_u8(x + k * TQ_MCU_FRAME, gray, TQ_MCU_FRAME);
    }
}

void tq_mcu_learn_batch(tq_mcu_learn_state *st, const tq_mcu_learn_data *d, int batch,
                        const tq_mcu_learn_mem *mem)
{
    for (int i = 0; i < batch; i++) {
        int t = (int)tq_rng_below(&st->rng, (uint32_t)d->n_transitions);
        load_stack(mem->s + (size_t)i * TQ_NET_IN_SIZE, d, t);
        load_stack(mem->s_next + (size_t)i * TQ_NET_IN_SIZE, d, t + 1);
        st->action[i] = d->action[t];
        st->reward[i] = d->reward[t];
        st->done[i] = d->done[t];
    }
}

int tq_mcu_learn_run(const tq_mcu_learn_data *d, const tq_mcu_learn_setup *su,
                     const tq_mcu_learn_mem *mem, tq_mcu_put_fn put, void *ctx)
{
    tq_mcu_learn_state st;
    memset(&st, 0, sizeof st);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    char line[160], *p;
    tq_mcu_learn_begin(&st, d, su, mem);
    for (int k = 1; k <= su->steps; k++) {
        tq_mcu_learn_batch(&st, d, su->batch, mem);
        tq_net_fx_learn_stats ls;
        tq_status s = tq_net_learn_fx(&ls, mem->params, &st.scales, &st.opt, mem->grads,
                                      &st.g_scales, mem->ws, &st.rng, mem->target,
                                      &st.target_scales, mem->s, TQ_NET_FX_OBS_EXP, st.action,
                                      st.reward, d->e_reward, st.done, mem->s_next, su->batch,
                                      &cfg);
        p = line;
        if (s != TQ_OK) {
            p = tq_mcu_fmt_i64(put_str(p, "error step "), k);
            p = tq_mcu_fmt_i64(put_str(p, " status "), (int64_t)s);
            put_str(p, "\n")[0] = '\0';
            put(line, ctx);
            return (int)s;
        }
        p = tq_mcu_fmt_i64(put_str(p, "step "), k);
        p = tq_mcu_fmt_i64(put_str(p, " loss "), ls.loss);
        p = tq_mcu_fmt_i64(put_str(p, " "), ls.e_loss);
        p = tq_mcu_fmt_i64(put_str(p, " grad_norm "), (int64_t)ls.grad_norm);
        p = tq_mcu_fmt_i64(put_str(p, " "), ls.e_grad_norm);
        put_str(p, "\n")[0] = '\0';
        put(line, ctx);
        if (k % su->sync == 0) {
            memcpy(mem->target, mem->params, sizeof(int16_t) * TQ_NET_N_PARAMS);
            st.target_scales = st.scales;
        }
    }
    const uint32_t h0 = 2166136261u;
    uint32_t hp = hash_scales(hash16(h0, mem->params, TQ_NET_N_PARAMS), &st.scales);
    uint32_t ht = hash_scales(hash16(h0, mem->target, TQ_NET_N_PARAMS), &st.target_scales);
    uint32_t hm = hash_scales(hash32(h0, mem->m, TQ_NET_N_PARAMS), &st.opt.m_scales);
    uint32_t hr = hash_scales(hash32(h0, mem->r, TQ_NET_N_PARAMS), &st.opt.r_scales);
    p = put_hex32(put_str(line, "hash params "), hp);
    p = put_hex32(put_str(p, " target "), ht);
    p = put_hex32(put_str(p, " adam_m "), hm);
    p = put_hex32(put_str(p, " adam_r "), hr);
    put_str(p, "\n")[0] = '\0';
    put(line, ctx);
    const size_t *b = tq_net_fx_bounds();
    for (int t = 0; t < TQ_NET_N_TENSORS; t++) {
        p = put_str(put_str(line, "value "), tensor_names[t]);
        p = tq_mcu_fmt_i64(put_str(p, " first "), mem->params[b[t]]);
        p = tq_mcu_fmt_i64(put_str(p, " last "), mem->params[b[t + 1] - 1]);
        p = tq_mcu_fmt_i64(put_str(p, " exp "), st.scales.e[t]);
        put_str(p, "\n")[0] = '\0';
        put(line, ctx);
    }
    return 0;
}
