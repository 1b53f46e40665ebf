/* tinyq — experience replay of uint8 frames (each stored once), stacks rebuilt from indices. */
#include "tinyq/replay.h"

#include <string.h>

#include "tinyq/config.h"

size_t tq_replay_mem_size(uint32_t capacity)
{
    return (size_t)capacity * TQ_REPLAY_BYTES_PER_ENTRY;
}

tq_status tq_replay_init(tq_replay *rb, void *mem, size_t mem_bytes, uint32_t capacity)
{
    if (rb == NULL || mem == NULL || capacity < TQ_REPLAY_MIN_CAPACITY ||
        ((uintptr_t)mem & 3u) != 0)
        return TQ_ERR_ARG;
    if (mem_bytes < tq_replay_mem_size(capacity))
        return TQ_ERR_SIZE;
    uint8_t *p = mem;
    rb->capacity = capacity;
    rb->total = 0;
    rb->open = 0;
    rb->reward = (float *)(void *)p;
    p += (size_t)capacity * 4;
    rb->frames = p;
    p += (size_t)capacity * TQ_PP_FRAME;
    rb->action = p;
    p += capacity;
    rb->done = p;
    p += capacity;
    rb->dist = p;
    return TQ_OK;
}

uint32_t tq_replay_size(const tq_replay *rb)
{
    return rb->total < rb->capacity ? (uint32_t)rb->total : rb->capacity;
}

static uint64_t oldest(const tq_replay *rb)
{
    return rb->total - tq_replay_size(rb);
}

static size_t slot(const tq_replay *rb, uint64_t i)
{
    return (size_t)(i % rb->capacity);
}

static void push(tq_replay *rb, const uint8_t *frame, uint8_t dist)
{
    size_t k = slot(rb, rb->total);
    memcpy(rb->frames + k * TQ_PP_FRAME, frame, TQ_PP_FRAME);
    rb->action[k] = TQ_REPLAY_NO_ACTION;
    rb->reward[k] = 0.0f;
    rb->done[k] = 0;
    rb->dist[k] = dist;
    rb->total++;
}

tq_status tq_replay_begin_episode(tq_replay *rb, const uint8_t *frame)
{
    if (rb == NULL || frame == NULL)
        return TQ_ERR_ARG;
    push(rb, frame, 0);
    rb->open = 1;
    return TQ_OK;
}

tq_status tq_replay_add(tq_replay *rb, int action, float reward, int terminated,
                        const uint8_t *next_frame)
{
    if (rb == NULL || next_frame == NULL || action < 0 || action >= (int)TQ_REPLAY_NO_ACTION)
        return TQ_ERR_ARG;
    if (!rb->open || rb->total == 0)
        return TQ_ERR_STATE;
    size_t k = slot(rb, rb->total - 1);
    rb->action[k] = (uint8_t)action;
    rb->reward[k] = reward;
    rb->done[k] = terminated ? 1 : 0;
    uint8_t d = rb->dist[k];
    push(rb, next_frame, (uint8_t)(d < 3 ? d + 1 : 3));
    if (terminated)
        rb->open = 0;
    return TQ_OK;
}

/* the frames of the stack ending at i all stored? */
static int stack_stored(const tq_replay *rb, uint64_t i)
{
    if (i >= rb->total || i < oldest(rb))
        return 0;
    return i - oldest(rb) >= rb->dist[slot(rb, i)];
}

int tq_replay_valid(const tq_replay *rb, uint64_t i)
{
    if (rb == NULL || !stack_stored(rb, i) || i + 1 >= rb->total)
        return 0;
    return rb->action[slot(rb, i)] != TQ_REPLAY_NO_ACTION;
}

tq_status tq_replay_stack(const uint8_t **frames, const tq_replay *rb, uint64_t i)
{
    if (frames == NULL || rb == NULL || !stack_stored(rb, i))
        return TQ_ERR_ARG;
    unsigned d = rb->dist[slot(rb, i)];
    for (unsigned j = 0; j < TQ_PP_STACK; j++) {
        unsigned back = TQ_PP_STACK - 1 - j; /* 3, 2, 1, 0 */
        if (back > d)
            back = d; /* before the episode's first frame: repeat it */
        frames[j] = rb->frames + slot(rb, i - back) * TQ_PP_FRAME;
    }
    return TQ_OK;
}

/* one uniform valid transition by rejection (0: none found in 64 * capacity draws) */
static int draw_valid(uint64_t *i, const tq_replay *rb, tq_rng *rng)
{
    uint32_t size = tq_replay_size(rb);
    uint64_t base = oldest(rb), max_draws = 64u * (uint64_t)rb->capacity, draws = 0;
    do {
        if (draws++ == max_draws)
            return 0;
        *i = base + tq_rng_below(rng, size - 1); /* the newest entry never has a next */
    } while (!tq_replay_valid(rb, *i));
    return 1;
}

tq_status tq_replay_sample_idx(uint64_t *idx, tq_replay *rb, tq_rng *rng, int n)
{
    if (idx == NULL || rb == NULL || rng == NULL || n < 1)
        return TQ_ERR_ARG;
    if (tq_replay_size(rb) < 2)
        return TQ_ERR_STATE;
    for (int b = 0; b < n; b++)
        if (!draw_valid(&idx[b], rb, rng))
            return TQ_ERR_STATE;
    return TQ_OK;
}

/* row b of a minibatch: transition i's stacks s and s' as floats, its action, reward, done */
static void fill_one(float *s, float *s_next, uint8_t *action, float *reward, uint8_t *done,
                     const tq_replay *rb, uint64_t i, int b)
{
    const uint8_t *f[TQ_PP_STACK], *fn[TQ_PP_STACK];
    float *xs = s + (size_t)b * TQ_PP_STACK * TQ_PP_FRAME;
    tq_status st = tq_replay_stack(f, rb, i);
    TQ_ASSERT(st == TQ_OK);
    tq_frames_to_f32(xs, f);
    st = tq_replay_stack(fn, rb, i + 1);
    TQ_ASSERT(st == TQ_OK);
    (void)st;
    /* s' shares three frames with s: those planes are copied, not divided again */
    tq_frames_to_f32_reuse(s_next + (size_t)b * TQ_PP_STACK * TQ_PP_FRAME, fn, xs, f);
    size_t k = slot(rb, i);
    action[b] = rb->action[k];
    reward[b] = rb->reward[k];
    done[b] = rb->done[k];
}

/* steps m of transition i's n-step window: it ends at the n-th step or where the next entry
 * has no action: its episode's last frame (after a termination, which closes the episode, or
 * a truncation) or the newest entry */
static int window(const tq_replay *rb, uint64_t i, int n_step)
{
    int m = 1;
    while (m < n_step && rb->action[slot(rb, i + (uint64_t)m)] != TQ_REPLAY_NO_ACTION)
        m++;
    return m;
}

static void fill_nstep(float *s, float *s_next, uint8_t *action, float *reward, uint8_t *done,
                       uint8_t *steps, const tq_replay *rb, uint64_t i, int b, int n_step,
                       float gamma)
{
    const int m = window(rb, i, n_step);
    if (m == 1) {
        fill_one(s, s_next, action, reward, done, rb, i, b);
        steps[b] = 1;
        return;
    }
    const uint8_t *f[TQ_PP_STACK], *fn[TQ_PP_STACK];
    tq_status st = tq_replay_stack(f, rb, i);
    TQ_ASSERT(st == TQ_OK);
    tq_frames_to_f32(s + (size_t)b * TQ_PP_STACK * TQ_PP_FRAME, f);
    st = tq_replay_stack(fn, rb, i + (uint64_t)m);
    TQ_ASSERT(st == TQ_OK);
    (void)st;
    tq_frames_to_f32(s_next + (size_t)b * TQ_PP_STACK * TQ_PP_FRAME, fn);
    /* r_i + g r_(i+1) + ... + g^(m-1) r_(i+m-1), summed oldest first in float */
    float r = rb->reward[slot(rb, i)], g = 1.0f;
    for (int j = 1; j < m; j++) {
        g *= gamma;
        r += g * rb->reward[slot(rb, i + (uint64_t)j)];
    }
    action[b] = rb->action[slot(rb, i)];
    reward[b] = r;
    done[b] = rb->done[slot(rb, i + (uint64_t)m - 1)];
    steps[b] = (uint8_t)m;
}

tq_status tq_replay_sample_f32(float *s, float *s_next, uint8_t *action, float *reward,
                               uint8_t *done, uint64_t *idx, tq_replay *rb, tq_rng *rng, int n)
{
    if (s == NULL || s_next == NULL || action == NULL || reward == NULL || done == NULL ||
        rb == NULL || rng == NULL || n < 1)
        return TQ_ERR_ARG;
    if (tq_replay_size(rb) < 2)
        return TQ_ERR_STATE;
    for (int b = 0; b < n; b++) {
        uint64_t i = 0;
        if (!draw_valid(&i, rb, rng))
            return TQ_ERR_STATE;
        fill_one(s, s_next, action, reward, done, rb, i, b);
        if (idx)
            idx[b] = i;
    }
    return TQ_OK;
}

void tq_replay_fill_f32(float *s, float *s_next, uint8_t *action, float *reward, uint8_t *done,
                        const uint64_t *idx, int b0, int b1, const tq_replay *rb)
{
    TQ_ASSERT(s && s_next && action && reward && done && idx && rb && 0 <= b0 && b0 <= b1);
    for (int b = b0; b < b1; b++)
        fill_one(s, s_next, action, reward, done, rb, idx[b], b);
}

void tq_replay_fill_nstep_f32(float *s, float *s_next, uint8_t *action, float *reward,
                              uint8_t *done, uint8_t *steps, const uint64_t *idx, int b0, int b1,
                              const tq_replay *rb, int n_step, float gamma)
{
    TQ_ASSERT(s && s_next && action && reward && done && steps && idx && rb && 0 <= b0 &&
              b0 <= b1 && 1 <= n_step && n_step <= TQ_REPLAY_MAX_NSTEP);
    for (int b = b0; b < b1; b++)
        fill_nstep(s, s_next, action, reward, done, steps, rb, idx[b], b, n_step, gamma);
}

static void wr32(uint8_t *p, uint32_t v)
{
    for (int k = 0; k < 4; k++)
        p[k] = (uint8_t)(v >> (8 * k));
}

static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

tq_status tq_replay_get_record(uint8_t *rec, const tq_replay *rb, uint64_t i)
{
    if (rec == NULL || rb == NULL || i >= rb->total || i < oldest(rb))
        return TQ_ERR_ARG;
    size_t k = slot(rb, i);
    memcpy(rec, rb->frames + k * TQ_PP_FRAME, TQ_PP_FRAME);
    rec[TQ_PP_FRAME] = rb->action[k];
    rec[TQ_PP_FRAME + 1] = rb->done[k];
    rec[TQ_PP_FRAME + 2] = rb->dist[k];
    uint32_t bits;
    memcpy(&bits, &rb->reward[k], 4);
    wr32(rec + TQ_PP_FRAME + 3, bits);
    return TQ_OK;
}

int tq_replay_record_ok(const uint8_t *rec)
{
    TQ_ASSERT(rec != NULL);
    return rec[TQ_PP_FRAME + 1] <= 1 && rec[TQ_PP_FRAME + 2] <= 3;
}

tq_status tq_replay_put_record(tq_replay *rb, uint64_t i, const uint8_t *rec)
{
    if (rec == NULL || rb == NULL)
        return TQ_ERR_ARG;
    if (!tq_replay_record_ok(rec))
        return TQ_ERR_FORMAT;
    size_t k = slot(rb, i);
    memcpy(rb->frames + k * TQ_PP_FRAME, rec, TQ_PP_FRAME);
    rb->action[k] = rec[TQ_PP_FRAME];
    rb->done[k] = rec[TQ_PP_FRAME + 1];
    rb->dist[k] = rec[TQ_PP_FRAME + 2];
    uint32_t bits = rd32(rec + TQ_PP_FRAME + 3);
    memcpy(&rb->reward[k], &bits, 4);
    return TQ_OK;
}

tq_status tq_replay_set_count(tq_replay *rb, uint64_t total, int open)
{
    if (rb == NULL)
        return TQ_ERR_ARG;
    rb->total = total;
    rb->open = open ? 1 : 0;
    return TQ_OK;
}
