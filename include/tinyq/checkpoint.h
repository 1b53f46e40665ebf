/* tinyq — the agent's state serialized into a caller buffer and back, so training can
 * continue bit for bit: online and target weights, Adam's moments and step, the agent's RNG,
 * its counters and config, a caller blob (the program's own state) and a run of replay
 * records. Portable: little-endian fields, floats as their IEEE-754 bits.
 *
 * Layout (all integers little-endian):
 *   0   magic "TINYQCKP" (8 bytes)
 *   8   u32 version (TQ_CHECKPOINT_VERSION)
 *   12  u32 format tag: TQ_CHECKPOINT_TAG_F32 (0; version TQ_CHECKPOINT_VERSION) or
 *       TQ_CHECKPOINT_TAG_FX (1; version TQ_CHECKPOINT_FX_VERSION)
 *   16  u64 body bytes B
 *   24  body: config (f32 version 3: then u32 n_step and u32 early_end_terminal; version 2
 *       had n_step only, version 1 neither), counters, RNG,
 *       replay bookkeeping, the parameter section, the caller blob (u64 length + bytes), the
 *       records (u64 first logical index, u64 count, count * TQ_REPLAY_RECORD_BYTES)
 *   24+B u32 CRC-32 (zlib's polynomial, the crc32() of zlib) of every byte before it
 * Parameter section, f32: the online, target, Adam m and Adam v blocks (float32 bits).
 * fx (dqn_fx.h): i32 fx_reward_exp; i32 exponents x 8 of the online, target, Adam m and Adam
 *   r blocks (32 in all, each in TQ_FX_EXP_MIN..MAX); u32 Adam step, u64 beta1^t and beta2^t
 *   (Q32, <= 2^32); u64 rewards clamped so far; the int16 online and target blocks
 *   (-32767..32767), the int32 m block (>= -2^31 + 1) and the int32 r block (>= 0). Loading
 *   checks every one of these ranges before anything is restored.
 *
 * The replay is usually too big to rewrite at every checkpoint (706 MB at the paper's
 * capacity): the records written are the caller's choice, typically those added since the
 * previous checkpoint, the rest being kept elsewhere (tinyq train keeps them in a ring file,
 * see README). tq_checkpoint_load restores everything but the replay entries that are not in
 * the checkpoint; those the caller puts with tq_replay_put_record before or after.
 *
 * CRC: tq_crc32 is a portable bitwise implementation (slow, ~100 MB/s); pass a faster one with
 * the same result (zlib's crc32) as crc_fn, or NULL for tq_crc32. */
#ifndef TINYQ_CHECKPOINT_H
#define TINYQ_CHECKPOINT_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/dqn.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_CHECKPOINT_MAGIC "TINYQCKP"
#define TQ_CHECKPOINT_VERSION 3u    /* of the float32 format (tag 0), as written */
#define TQ_CHECKPOINT_VERSION_2 2u  /* before early_end_terminal: still read (as 0) */
#define TQ_CHECKPOINT_VERSION_1 1u  /* the float32 format before n_step: still read (n_step 1) */
#define TQ_CHECKPOINT_FX_VERSION 1u /* of the fixed-point format (tag 1) */
#define TQ_CHECKPOINT_TAG_F32 0u    /* header word at 12: numeric format of the agent */
#define TQ_CHECKPOINT_TAG_FX 1u
#define TQ_CHECKPOINT_HEADER 24u

/* crc = running CRC-32 (0 to start) updated with n bytes, as zlib's crc32(). */
typedef uint32_t (*tq_crc32_fn)(uint32_t crc, const uint8_t *data, size_t n);
uint32_t tq_crc32(uint32_t crc, const uint8_t *data, size_t n);

/* Bytes of a checkpoint of a float32 agent with user_bytes of caller blob and n_records
 * replay records; _numeric: of an agent of that numeric format. */
size_t tq_checkpoint_size(size_t user_bytes, uint64_t n_records);
size_t tq_checkpoint_size_numeric(tq_numeric numeric, size_t user_bytes, uint64_t n_records);

/* Serializes the agent with replay records [rec_first, rec_first + n_records) (each stored in
 * the replay). Only between episodes (TQ_ERR_STATE during one: its frame stack is not saved).
 * TQ_ERR_SIZE if cap < tq_checkpoint_size(), TQ_ERR_ARG for records not stored. */
tq_status tq_checkpoint_save(uint8_t *buf,          /* (cap) out */
                             size_t *written,       /* out */
                             const tq_dqn *a,
                             const uint8_t *user,   /* (user_bytes) or NULL if 0 */
                             size_t user_bytes, uint64_t rec_first, uint64_t n_records,
                             tq_crc32_fn crc_fn, size_t cap);

/* What a checkpoint holds, read without an agent. Pointers point into the buffer. */
typedef struct tq_checkpoint_info {
    uint32_t version;
    tq_numeric numeric;        /* from the format tag; also in cfg.numeric */
    tq_dqn_config cfg;
    uint64_t agent_steps, env_steps, grad_steps;
    uint64_t replay_total;     /* entries ever added to the replay */
    uint32_t replay_size;      /* entries stored then */
    const uint8_t *user;       /* (user_bytes) the caller blob */
    size_t user_bytes;
    uint64_t rec_first, n_records; /* the replay records it carries */
} tq_checkpoint_info;

/* Checks magic, version, length and CRC, and decodes the header fields. TQ_ERR_FORMAT for a
 * buffer that is not a checkpoint (bad magic, truncated, length mismatch, bad CRC, a config
 * outside its ranges); TQ_ERR_UNSUPPORTED for another version. *what (if not NULL) names the
 * problem in a few words. */
tq_status tq_checkpoint_peek(tq_checkpoint_info *info, const char **what,
                             const uint8_t *buf, size_t size, tq_crc32_fn crc_fn);

/* Restores the agent from a checkpoint: a must have been tq_dqn_init()ed with the checkpoint's
 * config, numeric format included (TQ_ERR_ARG otherwise, *what saying which format the
 * checkpoint holds). Puts the carried records into the replay and sets its
 * bookkeeping; the agent is between episodes. */
tq_status tq_checkpoint_load(tq_dqn *a, const char **what, const uint8_t *buf, size_t size,
                             tq_crc32_fn crc_fn);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_CHECKPOINT_H */
