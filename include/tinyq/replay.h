/* tinyq — experience replay of preprocessed uint8 frames, each frame stored once.
 *
 * The ring holds one entry per observed frame (84x84 gray, tq_preprocess_frame): the frame,
 * the action taken after it, the reward of that step, whether the step terminated the
 * episode, and how far the frame is from its episode's first frame (0..3). A transition
 * (s, a, r, s') is an entry i with an action: s is the stack of frames i-3..i and s' the stack
 * i-2..i+1, where any frame before the episode's first is replaced by that first frame (the
 * same repetition the agent sees at reset), so no stack mixes two episodes. Stacks are rebuilt
 * from indices when sampled, never stored.
 *
 * Episode ends: a termination (terminated = 1: lap done, off the playfield) is stored as done,
 * so its TD target does not bootstrap; a truncation (time limit, early end) is not a
 * termination: the transition keeps done = 0 and bootstraps from s', and the next episode
 * simply begins with tq_replay_begin_episode (the last frame of an episode has no action and
 * is never the s of a transition).
 *
 * Memory: tq_replay_mem_size(capacity) bytes owned by the caller, 4-byte aligned; per entry
 * TQ_REPLAY_BYTES_PER_ENTRY = 7056 (frame) + 4 (reward) + 3 (action, done, distance) bytes,
 * so the paper's 100,000 transitions take 706,300,000 bytes. */
#ifndef TINYQ_REPLAY_H
#define TINYQ_REPLAY_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/preprocess.h"
#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_REPLAY_BYTES_PER_ENTRY (TQ_PP_FRAME + 4 + 3) /* 7063 */
#define TQ_REPLAY_NO_ACTION 255u  /* entry without a transition (newest, or an episode's last) */
#define TQ_REPLAY_MIN_CAPACITY 8u /* fewest entries a ring may have */
#define TQ_REPLAY_MAX_NSTEP 16    /* longest n-step return tq_replay_fill_nstep_f32 sums */
/* serialized entry (checkpoints): frame, action, done, distance, reward as LE float bits */
#define TQ_REPLAY_RECORD_BYTES TQ_REPLAY_BYTES_PER_ENTRY

typedef struct tq_replay {
    uint32_t capacity;  /* entries, >= TQ_REPLAY_MIN_CAPACITY */
    uint64_t total;     /* entries ever added; entry k (logical) sits in slot k % capacity */
    int open;           /* 1 while an episode is being recorded (tq_replay_add allowed) */
    float *reward;      /* (capacity) reward of the step after the entry */
    uint8_t *frames;    /* (capacity, 84, 84) */
    uint8_t *action;    /* (capacity) action after the entry, or TQ_REPLAY_NO_ACTION */
    uint8_t *done;      /* (capacity) 1: that step terminated the episode */
    uint8_t *dist;      /* (capacity) min(frames since the episode's first, 3) */
} tq_replay;

/* Bytes of caller memory for capacity entries. */
size_t tq_replay_mem_size(uint32_t capacity);

/* Lays the ring out in mem (mem_bytes >= tq_replay_mem_size(capacity), 4-byte aligned); empty.
 * TQ_ERR_ARG for capacity < TQ_REPLAY_MIN_CAPACITY or misaligned/NULL mem, TQ_ERR_SIZE if
 * mem_bytes is too small. */
tq_status tq_replay_init(tq_replay *rb, void *mem, size_t mem_bytes, uint32_t capacity);

/* Entries stored (frames), at most capacity. */
uint32_t tq_replay_size(const tq_replay *rb);

/* Starts an episode with its first frame (the reset observation). */
tq_status tq_replay_begin_episode(tq_replay *rb, const uint8_t *frame /* (84, 84) */);

/* Records a step from the newest frame: action (0..254), reward, terminated (nonzero: the
 * episode ended inside the MDP, done = 1; the episode is then closed) and the frame observed
 * after it. TQ_ERR_STATE outside an episode (none begun, or closed by a termination),
 * TQ_ERR_ARG for action 255. A truncated episode needs no call: begin the next one. */
tq_status tq_replay_add(tq_replay *rb, int action, float reward, int terminated,
                        const uint8_t *next_frame /* (84, 84) */);

/* 1 if logical entry i is a sampleable transition: stored, has an action, its next frame and
 * every frame of its stack are still stored. */
int tq_replay_valid(const tq_replay *rb, uint64_t i);

/* The four frames (oldest first) of the stack ending at logical entry i, first frame of the
 * episode repeated where the episode is younger than 4 frames. TQ_ERR_ARG unless i and the
 * frames its stack needs are stored. */
tq_status tq_replay_stack(const uint8_t **frames, /* (4) out */
                          const tq_replay *rb, uint64_t i);

/* n transitions drawn uniformly (with replacement) among the valid ones, by rejection: a
 * uniform entry of the ring is drawn from rng and redrawn while it is not valid.
 * idx (optional) receives their logical indices. TQ_ERR_STATE if no valid transition was
 * found in 64 * capacity draws (an empty or nearly empty ring); n >= 1. */
/* The draws of tq_replay_sample_f32 alone: n logical indices of valid transitions (the same
 * rng calls, so the same indices). */
tq_status tq_replay_sample_idx(uint64_t *idx, /* (N) */
                               tq_replay *rb, tq_rng *rng, int n);
tq_status tq_replay_sample_f32(float *s,         /* (N, 4, 84, 84) gray / 255 */
                               float *s_next,    /* (N, 4, 84, 84) */
                               uint8_t *action,  /* (N) */
                               float *reward,    /* (N) */
                               uint8_t *done,    /* (N) */
                               uint64_t *idx,    /* (N) or NULL */
                               tq_replay *rb, tq_rng *rng, int n);

/* The rest of tq_replay_sample_f32 for rows b0..b1-1 of a minibatch drawn by
 * tq_replay_sample_idx: the stacks of idx[b] and idx[b] + 1 as floats into s and s_next,
 * action, reward and done, row b each (disjoint rows may be filled on different threads). */
void tq_replay_fill_f32(float *s, float *s_next, uint8_t *action, float *reward, uint8_t *done,
                        const uint64_t *idx, int b0, int b1, const tq_replay *rb);

/* tq_replay_fill_f32 with n-step returns (Sutton 1988; Hessel et al. 2018): row b's window
 * is the m = steps[b] transitions idx[b] .. idx[b] + m - 1 of one episode, m = n_step unless
 * the episode ends first: at a termination (done[b] = 1) or where the next
 * entry has no action (a truncated episode's last frame, or the newest entry: the window
 * stops there and bootstraps). reward[b] = sum_j gamma^j r_(idx+j), j < m, summed in float
 * oldest first; s_next the stack of idx[b] + m; the TD target is then reward + gamma^m max Q
 * unless done. n_step 1 fills what tq_replay_fill_f32 fills (the same bits), steps[b] = 1.
 * 1 <= n_step <= TQ_REPLAY_MAX_NSTEP. */
void tq_replay_fill_nstep_f32(float *s, float *s_next, uint8_t *action, float *reward,
                              uint8_t *done, uint8_t *steps /* (N) out: m */,
                              const uint64_t *idx, int b0, int b1, const tq_replay *rb,
                              int n_step, float gamma);

/* Checkpoint support: logical entry i (stored) as TQ_REPLAY_RECORD_BYTES bytes, and back.
 * tq_replay_put_record writes slot i % capacity; tq_replay_set_count then sets total and
 * open (the ring's bookkeeping) once every stored entry has been put. */
tq_status tq_replay_get_record(uint8_t *rec, /* (TQ_REPLAY_RECORD_BYTES) out */
                               const tq_replay *rb, uint64_t i);
/* 1 if rec is a well-formed record (done 0/1, distance 0..3), as tq_replay_put_record
 * requires. */
int tq_replay_record_ok(const uint8_t *rec /* (TQ_REPLAY_RECORD_BYTES) */);
tq_status tq_replay_put_record(tq_replay *rb, uint64_t i,
                               const uint8_t *rec /* (TQ_REPLAY_RECORD_BYTES) */);
tq_status tq_replay_set_count(tq_replay *rb, uint64_t total, int open);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_REPLAY_H */
