/* tinyq — agent checkpoints in caller buffers (magic, version, CRC-32). */
#include "tinyq/checkpoint.h"

#include <string.h>

#include "tinyq/config.h"

uint32_t tq_crc32(uint32_t crc, const uint8_t *data, size_t n)
{
    crc = ~crc;
    for (size_t i = 0; i < n; i++) {
        crc ^= data[i];
        for (int k = 0; k < 8; k++)
            crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

/* ---- little-endian cursor --------------------------------------------------------------- */

typedef struct cur {
    uint8_t *w;       /* writing, or NULL */
    const uint8_t *r; /* reading */
    size_t at, end;
    int bad;          /* read past end */
} cur;

static void put_u64(cur *c, uint64_t v)
{
    for (int k = 0; k < 8; k++)
        c->w[c->at + (size_t)k] = (uint8_t)(v >> (8 * k));
    c->at += 8;
}
static void put_u32(cur *c, uint32_t v)
{
    for (int k = 0; k < 4; k++)
        c->w[c->at + (size_t)k] = (uint8_t)(v >> (8 * k));
    c->at += 4;
}
static void put_f32(cur *c, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_u32(c, u);
}
static uint64_t get_u64(cur *c)
{
    if (c->at + 8 > c->end) {
        c->bad = 1;
        return 0;
    }
    uint64_t v = 0;
    for (int k = 0; k < 8; k++)
        v |= (uint64_t)c->r[c->at + (size_t)k] << (8 * k);
    c->at += 8;
    return v;
}
static uint32_t get_u32(cur *c)
{
    if (c->at + 4 > c->end) {
        c->bad = 1;
        return 0;
    }
    uint32_t v = 0;
    for (int k = 0; k < 4; k++)
        v |= (uint32_t)c->r[c->at + (size_t)k] << (8 * k);
    c->at += 4;
    return v;
}
static float get_f32(cur *c)
{
    uint32_t u = get_u32(c);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static void put_block(cur *c, const float *p, size_t n)
{
    for (size_t i = 0; i < n; i++)
        put_f32(c, p[i]);
}
static uint32_t rd32(const uint8_t *q)
{
    return (uint32_t)q[0] | (uint32_t)q[1] << 8 | (uint32_t)q[2] << 16 | (uint32_t)q[3] << 24;
}
static void get_block(cur *c, float *p, size_t n)
{
    if (c->at + 4 * n > c->end) {
        c->bad = 1;
        return;
    }
    const uint8_t *q = c->r + c->at;
    for (size_t i = 0; i < n; i++) {
        uint32_t u = rd32(q + 4 * i);
        memcpy(&p[i], &u, 4);
    }
    c->at += 4 * n;
}

/* 1 if the n floats at q are finite (and, with nonneg, have no sign bit: Adam's second
 * moment); branch-free over the block */
static int block_ok(const uint8_t *q, size_t n, int nonneg)
{
    uint32_t bad = 0, sign = nonneg ? 1u : 0u;
    for (size_t i = 0; i < n; i++) {
        uint32_t u = rd32(q + 4 * i);
        bad |= (((u >> 23) & 0xffu) + 1u) >> 8; /* exponent all ones: Inf or NaN */
        bad |= (u >> 31) & sign;
    }
    return bad == 0;
}

/* ---- the body --------------------------------------------------------------------------- */

#define CFG_BYTES (4 * 4 + 3 * 4 + 4 + 4 + 4 * 4 + 4 + 4 + 4 + 4 + 4 + 4)
#define STATE_BYTES (4 + 8 * 4 + 4 + 8 + 8 + 8 + 4 + 4)
#define PARAM_BYTES ((size_t)4 * 4 * TQ_NET_N_PARAMS)
/* fx: 4 x 8 exponents, Adam state (u32 step, 2 x u64 powers), u64 clamped rewards, then the
 * int16 online and target blocks and the int32 m and r blocks */
#define FX_SCALES_BYTES ((size_t)4 * 4 * TQ_NET_N_TENSORS)
#define FX_HEAD_BYTES (FX_SCALES_BYTES + 4 + 8 + 8 + 8)
#define FX_PARAM_BYTES (FX_HEAD_BYTES + (size_t)(2 + 2 + 4 + 4) * TQ_NET_N_PARAMS)
#define FX_CFG_BYTES 4 /* i32 fx_reward_exp after the common config */

static size_t param_bytes(uint32_t tag)
{
    return tag == TQ_CHECKPOINT_TAG_FX ? FX_CFG_BYTES + FX_PARAM_BYTES : PARAM_BYTES;
}

static void put_cfg(cur *c, const tq_dqn_config *g)
{
    put_f32(c, g->adam.lr);
    put_f32(c, g->adam.beta1);
    put_f32(c, g->adam.beta2);
    put_f32(c, g->adam.eps);
    put_f32(c, g->gamma);
    put_f32(c, g->eps_start);
    put_f32(c, g->eps_end);
    put_u32(c, g->eps_decay_steps);
    put_u32(c, (uint32_t)g->batch);
    put_u32(c, g->replay_capacity);
    put_u32(c, g->target_sync);
    put_u32(c, g->train_freq);
    put_u32(c, g->learning_starts);
    put_u32(c, (uint32_t)g->loss);
    put_f32(c, g->huber_delta);
    put_f32(c, g->grad_clip);
    put_u32(c, (uint32_t)g->double_dqn);
    put_u32(c, (uint32_t)g->action_repeat);
    put_u32(c, g->no_reward_steps);
}

static void get_cfg(cur *c, tq_dqn_config *g)
{
    memset(g, 0, sizeof *g);
    g->adam.lr = get_f32(c);
    g->adam.beta1 = get_f32(c);
    g->adam.beta2 = get_f32(c);
    g->adam.eps = get_f32(c);
    g->gamma = get_f32(c);
    g->eps_start = get_f32(c);
    g->eps_end = get_f32(c);
    g->eps_decay_steps = get_u32(c);
    g->batch = (int)get_u32(c);
    g->replay_capacity = get_u32(c);
    g->target_sync = get_u32(c);
    g->train_freq = get_u32(c);
    g->learning_starts = get_u32(c);
    g->loss = (tq_loss_kind)get_u32(c);
    g->huber_delta = get_f32(c);
    g->grad_clip = get_f32(c);
    g->double_dqn = (int)get_u32(c);
    g->action_repeat = (int)get_u32(c);
    g->no_reward_steps = get_u32(c);
}

static int cfg_equal(const tq_dqn_config *a, const tq_dqn_config *b)
{
    uint8_t x[CFG_BYTES + 8], y[CFG_BYTES + 8];
    cur cx = {x, NULL, 0, sizeof x, 0}, cy = {y, NULL, 0, sizeof y, 0};
    put_cfg(&cx, a);
    put_cfg(&cy, b);
    return cx.at == cy.at && memcmp(x, y, cx.at) == 0 && a->n_step == b->n_step &&
           a->early_end_terminal == b->early_end_terminal;
}

/* f32 version 3 keeps n_step and early_end_terminal after the common config (version 2:
 * n_step only, early ends truncations; version 1: neither, n_step 1); the fx format has
 * neither (fx learns one-step targets only, early ends truncations) */
#define F32_EXTRA_BYTES 8u

static size_t size_tag(uint32_t tag, size_t user_bytes, uint64_t n_records)
{
    const size_t nstep = tag == TQ_CHECKPOINT_TAG_F32 ? F32_EXTRA_BYTES : 0;
    return TQ_CHECKPOINT_HEADER + 4u * 19u + nstep + STATE_BYTES + param_bytes(tag) + 8 +
           user_bytes + 16 + (size_t)n_records * TQ_REPLAY_RECORD_BYTES + 4;
}

size_t tq_checkpoint_size(size_t user_bytes, uint64_t n_records)
{
    return size_tag(TQ_CHECKPOINT_TAG_F32, user_bytes, n_records);
}

size_t tq_checkpoint_size_numeric(tq_numeric numeric, size_t user_bytes, uint64_t n_records)
{
    return size_tag(numeric == TQ_NUMERIC_FX ? TQ_CHECKPOINT_TAG_FX : TQ_CHECKPOINT_TAG_F32,
                    user_bytes, n_records);
}

/* ---- the fx blocks ------------------------------------------------------------------------ */

static void put_scales(cur *c, const tq_net_fx_scales *s)
{
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        put_u32(c, (uint32_t)s->e[t]);
}
static void get_scales(cur *c, tq_net_fx_scales *s)
{
    for (int t = 0; t < TQ_NET_N_TENSORS; t++)
        s->e[t] = (int)(int32_t)get_u32(c);
}
static void put_i16s(cur *c, const int16_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint16_t u = (uint16_t)p[i];
        c->w[c->at++] = (uint8_t)u;
        c->w[c->at++] = (uint8_t)(u >> 8);
    }
}
static void put_i32s(cur *c, const int32_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++)
        put_u32(c, (uint32_t)p[i]);
}
static int16_t rd_i16(const uint8_t *p)
{
    return (int16_t)(uint16_t)((uint16_t)p[0] | (uint16_t)p[1] << 8);
}
static int32_t rd_i32(const uint8_t *p)
{
    return (int32_t)((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
                     (uint32_t)p[3] << 24);
}

static void put_fx(cur *c, const tq_dqn *a)
{
    const tq_dqn_fx *f = &a->fx;
    put_scales(c, &f->online_scales);
    put_scales(c, &f->target_scales);
    put_scales(c, &f->opt.m_scales);
    put_scales(c, &f->opt.r_scales);
    put_u32(c, f->opt.adam.step);
    put_u64(c, f->opt.adam.beta1_pow_q32);
    put_u64(c, f->opt.adam.beta2_pow_q32);
    put_u64(c, a->fx_reward_clamped);
    put_i16s(c, f->online, TQ_NET_N_PARAMS);
    put_i16s(c, f->target, TQ_NET_N_PARAMS);
    put_i32s(c, f->opt.m, TQ_NET_N_PARAMS);
    put_i32s(c, f->opt.r, TQ_NET_N_PARAMS);
}

/* reads the fx head into f's scales and Adam state (f's blocks untouched) and checks the
 * blocks' values in the buffer; c left after the head. NULL, or what is wrong. */
static const char *check_fx(cur *c, tq_dqn_fx *f, uint64_t *clamped)
{
    get_scales(c, &f->online_scales);
    get_scales(c, &f->target_scales);
    get_scales(c, &f->opt.m_scales);
    get_scales(c, &f->opt.r_scales);
    f->opt.adam.step = get_u32(c);
    f->opt.adam.beta1_pow_q32 = get_u64(c);
    f->opt.adam.beta2_pow_q32 = get_u64(c);
    *clamped = get_u64(c);
    if (c->bad || c->at + (FX_PARAM_BYTES - FX_HEAD_BYTES) > c->end)
        return "checkpoint body malformed";
    const tq_net_fx_scales *all[4] = {&f->online_scales, &f->target_scales, &f->opt.m_scales,
                                      &f->opt.r_scales};
    static const char *const names[4] = {
        "fx checkpoint: online parameter exponent out of range (-126..127)",
        "fx checkpoint: target parameter exponent out of range (-126..127)",
        "fx checkpoint: Adam m exponent out of range (-126..127)",
        "fx checkpoint: Adam r exponent out of range (-126..127)"};
    for (int k = 0; k < 4; k++)
        for (int t = 0; t < TQ_NET_N_TENSORS; t++)
            if (all[k]->e[t] < TQ_FX_EXP_MIN || all[k]->e[t] > TQ_FX_EXP_MAX)
                return names[k];
    if (f->opt.adam.beta1_pow_q32 > ((uint64_t)1 << 32) ||
        f->opt.adam.beta2_pow_q32 > ((uint64_t)1 << 32))
        return "fx checkpoint: Adam bias-correction power out of range (above 1)";
    const uint8_t *p = c->r + c->at;
    const size_t P = TQ_NET_N_PARAMS;
    for (size_t i = 0; i < 2 * P; i++)
        if (rd_i16(p + 2 * i) < TQ_FX16_MIN)
            return "fx checkpoint: parameter -32768 (outside fx16)";
    p += 4 * P;
    for (size_t i = 0; i < 2 * P; i++) {
        int32_t v = rd_i32(p + 4 * i);
        if (v < TQ_FX32_MIN || (i >= P && v < 0))
            return "fx checkpoint: Adam moment out of range";
    }
    return NULL;
}

static void get_fx_blocks(cur *c, tq_dqn_fx *f)
{
    const uint8_t *p = c->r + c->at;
    const size_t P = TQ_NET_N_PARAMS;
    for (size_t i = 0; i < P; i++)
        f->online[i] = rd_i16(p + 2 * i);
    p += 2 * P;
    for (size_t i = 0; i < P; i++)
        f->target[i] = rd_i16(p + 2 * i);
    p += 2 * P;
    for (size_t i = 0; i < P; i++)
        f->opt.m[i] = rd_i32(p + 4 * i);
    p += 4 * P;
    for (size_t i = 0; i < P; i++)
        f->opt.r[i] = rd_i32(p + 4 * i);
    c->at += (FX_PARAM_BYTES - FX_HEAD_BYTES);
}

tq_status tq_checkpoint_save(uint8_t *buf, size_t *written, const tq_dqn *a,
                             const uint8_t *user, size_t user_bytes, uint64_t rec_first,
                             uint64_t n_records, tq_crc32_fn crc_fn, size_t cap)
{
    if (buf == NULL || written == NULL || a == NULL || (user == NULL && user_bytes > 0))
        return TQ_ERR_ARG;
    *written = 0;
    if (a->in_episode)
        return TQ_ERR_STATE; /* the stack of an episode in progress is not saved */
    const tq_replay *rb = &a->replay;
    if (n_records > 0 && (rec_first + n_records > rb->total ||
                          rec_first < rb->total - tq_replay_size(rb)))
        return TQ_ERR_ARG;
    const int fx = a->cfg.numeric == TQ_NUMERIC_FX;
    const uint32_t tag = fx ? TQ_CHECKPOINT_TAG_FX : TQ_CHECKPOINT_TAG_F32;
    size_t total = size_tag(tag, user_bytes, n_records);
    if (cap < total)
        return TQ_ERR_SIZE;
    cur c = {buf, NULL, 0, total, 0};
    memcpy(buf, TQ_CHECKPOINT_MAGIC, 8);
    c.at = 8;
    put_u32(&c, fx ? TQ_CHECKPOINT_FX_VERSION : TQ_CHECKPOINT_VERSION);
    put_u32(&c, tag);
    put_u64(&c, (uint64_t)(total - TQ_CHECKPOINT_HEADER - 4));
    put_cfg(&c, &a->cfg);
    if (!fx) {
        put_u32(&c, (uint32_t)a->cfg.n_step);
        put_u32(&c, (uint32_t)a->cfg.early_end_terminal);
    }
    /* state */
    put_u32(&c, a->adam_step);
    put_u64(&c, a->agent_steps);
    put_u64(&c, a->env_steps);
    put_u64(&c, a->grad_steps);
    put_u64(&c, a->target_syncs);
    put_u32(&c, a->steps_no_reward);
    put_u64(&c, a->rng.state);
    put_u64(&c, a->rng.inc);
    put_u64(&c, rb->total);
    put_u32(&c, (uint32_t)rb->open);
    put_u32(&c, (uint32_t)a->in_episode);
    if (fx) {
        put_u32(&c, (uint32_t)a->cfg.fx_reward_exp);
        put_fx(&c, a);
    } else {
        put_block(&c, a->online, TQ_NET_N_PARAMS);
        put_block(&c, a->target, TQ_NET_N_PARAMS);
        put_block(&c, a->adam_m, TQ_NET_N_PARAMS);
        put_block(&c, a->adam_v, TQ_NET_N_PARAMS);
    }
    put_u64(&c, (uint64_t)user_bytes);
    if (user_bytes)
        memcpy(buf + c.at, user, user_bytes);
    c.at += user_bytes;
    put_u64(&c, rec_first);
    put_u64(&c, n_records);
    for (uint64_t i = 0; i < n_records; i++) {
        tq_status st = tq_replay_get_record(buf + c.at, rb, rec_first + i);
        TQ_ASSERT(st == TQ_OK);
        (void)st;
        c.at += TQ_REPLAY_RECORD_BYTES;
    }
    TQ_ASSERT(c.at == total - 4);
    tq_crc32_fn f = crc_fn ? crc_fn : tq_crc32;
    put_u32(&c, f(0, buf, total - 4));
    *written = total;
    return TQ_OK;
}

/* header + CRC + config + state fields; c left at the parameter blocks */
static tq_status parse(tq_checkpoint_info *info, const char **what, cur *c, const uint8_t *buf,
                       size_t size, tq_crc32_fn crc_fn, tq_dqn *restore)
{
    const char *w = NULL;
    tq_status st = TQ_ERR_FORMAT;
    memset(info, 0, sizeof *info);
    if (buf == NULL || size < TQ_CHECKPOINT_HEADER + 4 || memcmp(buf, TQ_CHECKPOINT_MAGIC, 8)) {
        w = "not a tinyq checkpoint (bad magic or too short)";
        goto out;
    }
    c->r = buf;
    c->at = 8;
    c->end = size;
    info->version = get_u32(c);
    const uint32_t tag = get_u32(c);
    if (tag != TQ_CHECKPOINT_TAG_F32 && tag != TQ_CHECKPOINT_TAG_FX) {
        w = "checkpoint of an unknown numeric format (format tag)";
        st = TQ_ERR_UNSUPPORTED;
        goto out;
    }
    if (tag == TQ_CHECKPOINT_TAG_FX ? info->version != TQ_CHECKPOINT_FX_VERSION
                                    : info->version != TQ_CHECKPOINT_VERSION &&
                                          info->version != TQ_CHECKPOINT_VERSION_2 &&
                                          info->version != TQ_CHECKPOINT_VERSION_1) {
        w = "checkpoint of another version";
        st = TQ_ERR_UNSUPPORTED;
        goto out;
    }
    info->numeric = tag == TQ_CHECKPOINT_TAG_FX ? TQ_NUMERIC_FX : TQ_NUMERIC_F32;
    uint64_t body = get_u64(c);
    if (body != (uint64_t)(size - TQ_CHECKPOINT_HEADER - 4)) {
        w = "truncated checkpoint (length does not match)";
        goto out;
    }
    tq_crc32_fn f = crc_fn ? crc_fn : tq_crc32;
    cur t = {NULL, buf, size - 4, size, 0};
    if (f(0, buf, size - 4) != get_u32(&t)) {
        w = "checkpoint CRC mismatch (corrupt file)";
        goto out;
    }
    c->end = size - 4;
    get_cfg(c, &info->cfg);
    info->cfg.numeric = info->numeric;
    info->cfg.n_step = 1;
    info->cfg.early_end_terminal = 0;
    if (info->numeric == TQ_NUMERIC_F32 && info->version >= TQ_CHECKPOINT_VERSION_2)
        info->cfg.n_step = (int)get_u32(c);
    if (info->numeric == TQ_NUMERIC_F32 && info->version >= TQ_CHECKPOINT_VERSION) {
        /* a u32 that is not 0 or 1 must not alias a valid flag */
        uint32_t eet = get_u32(c);
        info->cfg.early_end_terminal = eet > 1 ? 2 : (int)eet;
    }
    if (info->numeric == TQ_NUMERIC_FX) {
        /* fx_reward_exp sits after the state fields, before the fx blocks */
        cur t2 = *c;
        t2.at += STATE_BYTES;
        info->cfg.fx_reward_exp = (int)(int32_t)get_u32(&t2);
        if (t2.bad) {
            w = "truncated checkpoint (length does not match)";
            goto out;
        }
    }
    if (tq_dqn_config_check(&info->cfg, NULL) != TQ_OK) {
        w = "checkpoint config out of range";
        goto out;
    }
    uint32_t adam_step = get_u32(c);
    info->agent_steps = get_u64(c);
    info->env_steps = get_u64(c);
    info->grad_steps = get_u64(c);
    uint64_t syncs = get_u64(c);
    uint32_t no_rew = get_u32(c);
    uint64_t rs = get_u64(c), ri = get_u64(c);
    info->replay_total = get_u64(c);
    uint32_t open = get_u32(c), in_ep = get_u32(c);
    info->replay_size = info->replay_total < info->cfg.replay_capacity
                            ? (uint32_t)info->replay_total
                            : info->cfg.replay_capacity;
    size_t at_params = c->at;
    tq_dqn_fx fx_head;
    uint64_t clamped = 0;
    memset(&fx_head, 0, sizeof fx_head);
    if (info->numeric == TQ_NUMERIC_FX) {
        c->at += FX_CFG_BYTES;
        const char *bad = c->at > c->end ? "checkpoint body malformed"
                                         : check_fx(c, &fx_head, &clamped);
        if (bad) {
            w = bad;
            goto out;
        }
        c->at = at_params + param_bytes(TQ_CHECKPOINT_TAG_FX);
    } else {
        c->at += PARAM_BYTES;
    }
    uint64_t ub = get_u64(c);
    if (c->bad || ub > c->end - c->at) {
        w = "checkpoint body malformed";
        goto out;
    }
    info->user = buf + c->at;
    info->user_bytes = (size_t)ub;
    c->at += (size_t)ub;
    info->rec_first = get_u64(c);
    info->n_records = get_u64(c);
    if (c->bad || info->n_records > (c->end - c->at) / TQ_REPLAY_RECORD_BYTES ||
        c->at + info->n_records * TQ_REPLAY_RECORD_BYTES != c->end ||
        info->rec_first + info->n_records > info->replay_total ||
        info->rec_first < info->replay_total - info->replay_size || open > 1 || in_ep > 1) {
        w = "checkpoint body malformed";
        goto out;
    }
    if (in_ep != 0) { /* tq_checkpoint_save refuses: the episode's frame stack is not saved */
        w = "checkpoint taken during an episode (malformed)";
        goto out;
    }
    if (restore) {
        tq_dqn *a = restore;
        if (a->cfg.numeric != info->numeric) {
            w = info->numeric == TQ_NUMERIC_FX
                    ? "the checkpoint holds a fixed-point (numeric fx) agent, this agent is f32"
                    : "the checkpoint holds a float32 (numeric f32) agent, this agent is fx";
            st = TQ_ERR_ARG;
            goto out;
        }
        if (!cfg_equal(&a->cfg, &info->cfg) ||
            (info->numeric == TQ_NUMERIC_FX &&
             a->cfg.fx_reward_exp != info->cfg.fx_reward_exp)) {
            w = "the agent's config differs from the checkpoint's";
            st = TQ_ERR_ARG;
            goto out;
        }
        size_t rec_at = c->at;
        for (uint64_t i = 0; i < info->n_records; i++) {
            const uint8_t *rec = buf + rec_at + (size_t)i * TQ_REPLAY_RECORD_BYTES;
            uint8_t act = rec[TQ_PP_FRAME]; /* the agent's: one of its actions or none */
            if (!tq_replay_record_ok(rec) ||
                (act >= TQ_NET_N_ACTIONS && act != TQ_REPLAY_NO_ACTION)) {
                w = "checkpoint replay record malformed";
                goto out;
            }
        }
        const uint8_t *blocks = buf + at_params; /* f32: the four float blocks */
        const size_t np = TQ_NET_N_PARAMS;
        if (info->numeric == TQ_NUMERIC_F32 && !block_ok(blocks, 2 * np, 0)) {
            w = "checkpoint weights not finite";
            goto out;
        }
        if (info->numeric == TQ_NUMERIC_F32 &&
            (!block_ok(blocks + 8 * np, np, 0) || !block_ok(blocks + 12 * np, np, 1))) {
            w = "checkpoint Adam moments not finite (or a negative second moment)";
            goto out;
        }
        c->at = at_params;
        if (info->numeric == TQ_NUMERIC_FX) {
            c->at += FX_CFG_BYTES;
            (void)check_fx(c, &a->fx, &a->fx_reward_clamped); /* checked above */
            get_fx_blocks(c, &a->fx);
        } else {
            get_block(c, a->online, TQ_NET_N_PARAMS);
            get_block(c, a->target, TQ_NET_N_PARAMS);
            get_block(c, a->adam_m, TQ_NET_N_PARAMS);
            get_block(c, a->adam_v, TQ_NET_N_PARAMS);
        }
        a->adam_step = adam_step;
        a->agent_steps = info->agent_steps;
        a->env_steps = info->env_steps;
        a->grad_steps = info->grad_steps;
        a->target_syncs = syncs;
        a->steps_no_reward = no_rew;
        a->rng.state = rs;
        a->rng.inc = ri;
        a->in_episode = (int)in_ep;
        for (uint64_t i = 0; i < info->n_records; i++)
            (void)tq_replay_put_record(&a->replay, info->rec_first + i,
                                       buf + rec_at + (size_t)i * TQ_REPLAY_RECORD_BYTES);
        tq_replay_set_count(&a->replay, info->replay_total, (int)open);
    }
    st = TQ_OK;
out:
    if (what)
        *what = w;
    return st;
}

tq_status tq_checkpoint_peek(tq_checkpoint_info *info, const char **what, const uint8_t *buf,
                             size_t size, tq_crc32_fn crc_fn)
{
    if (info == NULL)
        return TQ_ERR_ARG;
    cur c = {NULL, NULL, 0, 0, 0};
    return parse(info, what, &c, buf, size, crc_fn, NULL);
}

tq_status tq_checkpoint_load(tq_dqn *a, const char **what, const uint8_t *buf, size_t size,
                             tq_crc32_fn crc_fn)
{
    if (a == NULL)
        return TQ_ERR_ARG;
    tq_checkpoint_info info;
    cur c = {NULL, NULL, 0, 0, 0};
    return parse(&info, what, &c, buf, size, crc_fn, a);
}
