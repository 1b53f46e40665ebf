/* Fuzz target: the agent checkpoint loader (src/rl/checkpoint.c: tq_checkpoint_peek and
 * tq_checkpoint_load) and what `tinyq train --resume` does next with its caller blob
 * (train_cfg_read_blob: "episode E" and the config text).
 *
 * A real checkpoint holds 10.8 MB of parameters (8.1 MB in the fx format), too big for a
 * fuzzer, and a CRC no mutation keeps right, so the first input byte m picks a mode:
 *   m bit 0 clear: the rest is a whole checkpoint, checked with the real CRC (tq_crc32);
 *   m bit 0 set:   the rest is a checkpoint WITHOUT its parameter blocks (and without its
 *                  CRC): the target inserts the blocks (zeros) after the first PREFIX bytes
 *                  (f32: the four float blocks; fx, format tag 1: after the reward exponent,
 *                  the exponents and the Adam state, which stay in the input: the int16 and
 *                  int32 blocks) and checks the CRC with a function that always gives 0 (the
 *                  CRC itself is tested in test_checkpoint);
 *     bit 1: the body length field is set to the right value;
 *     bit 2: the 8 bytes after the prefix are a patch (u32 float index into the blocks, u32
 *            float bits), not part of the checkpoint;
 *     bit 3: a checkpoint peek accepts is also loaded into an agent (replay capacity <= 64);
 *     bit 4: a loaded checkpoint is saved again and must give the same bytes (an older f32
 *            one: those bytes as version 3, n_step 1 (version 1) and early_end_terminal 0
 *            (versions 1 and 2) inserted after the config).
 * Checked: peek and load return only their documented codes with a message; what peek accepts
 * is consistent (config in range, records inside the buffer and the replay window); a loaded
 * agent (f32 or fx) is between episodes, holds exactly the checkpoint's records, with actions
 * 0..4 (or none), f32: the file's weights and moments, all finite; saved again it is the same
 * file. */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "tinyq/checkpoint.h"
#include "../../tools/tinyq/train_cfg.c"

/* header, config, counters/RNG/bookkeeping; the f32 format's version 3 has n_step and
 * early_end_terminal (u32 each) after the config, version 2 n_step only, version 1 and the fx
 * format neither */
#define PREFIX_V1 (TQ_CHECKPOINT_HEADER + 76 + 72)
#define PREFIX (PREFIX_V1 + 8)
#define NSTEP_AT (TQ_CHECKPOINT_HEADER + 76)
#define PARAM_BYTES ((size_t)16 * TQ_NET_N_PARAMS)
/* fx: i32 reward exponent, 4 x 8 i32 exponents, u32 + 2 x u64 Adam state, u64 clamped count,
 * then the int16 online/target and int32 m/r blocks */
#define FX_HEAD (4 + 4 * 4 * TQ_NET_N_TENSORS + 4 + 8 + 8 + 8)
#define FX_BLOCK_BYTES ((size_t)12 * TQ_NET_N_PARAMS)
#define MAX_TAIL ((size_t)1 << 17)
#define MAX_CAP 64u

static uint32_t crc_zero(uint32_t crc, const uint8_t *d, size_t n)
{
    (void)crc, (void)d, (void)n;
    return 0;
}

static uint8_t big[PREFIX + PARAM_BYTES + MAX_TAIL + 4];
static uint8_t again[PREFIX + PARAM_BYTES + MAX_TAIL + 4];

static void le32(uint8_t *p, uint32_t v)
{
    for (int k = 0; k < 4; k++)
        p[k] = (uint8_t)(v >> (8 * k));
}

static void le64(uint8_t *p, uint64_t v)
{
    for (int k = 0; k < 8; k++)
        p[k] = (uint8_t)(v >> (8 * k));
}

/* one agent kept between inputs (tq_dqn_init is slow), laid out for batch 1 (loading uses no
 * batch buffer) and remade when the replay capacity changes */
static tq_dqn agent;
static void *agent_mem;
static uint32_t agent_cap;
static tq_numeric agent_numeric;

static tq_dqn *agent_for(const tq_dqn_config *cfg)
{
    if (!agent_mem || agent_cap != cfg->replay_capacity || agent_numeric != cfg->numeric) {
        free(agent_mem);
        tq_dqn_config c1 = *cfg;
        c1.batch = 1;
        c1.learning_starts = 1;
        size_t bytes = tq_dqn_mem_size(&c1);
        agent_mem = bytes ? malloc(bytes) : NULL;
        FUZZ_CHECK(agent_mem != NULL);
        FUZZ_CHECK(tq_dqn_init(&agent, agent_mem, bytes, &c1, 1) == TQ_OK);
        agent_cap = cfg->replay_capacity;
        agent_numeric = cfg->numeric;
    }
    agent.cfg = *cfg; /* the fields the layout does not depend on */
    return &agent;
}

/* the four blocks hold the file's floats (little-endian host assumed: the fuzz build runs on
 * x86-64), all finite, moments v >= 0 */
static void check_params(const tq_dqn *a, const uint8_t *blocks)
{
    const float *p[4] = {a->online, a->target, a->adam_m, a->adam_v};
    for (int b = 0; b < 4; b++)
        FUZZ_CHECK(memcmp(p[b], blocks + (size_t)b * 4 * TQ_NET_N_PARAMS,
                          (size_t)4 * TQ_NET_N_PARAMS) == 0);
}

/* bytes before the parameter blocks of a checkpoint of this version and format */
static size_t prefix_of(uint32_t version, tq_numeric numeric)
{
    if (numeric != TQ_NUMERIC_F32 || version == TQ_CHECKPOINT_VERSION_1)
        return PREFIX_V1;
    return version == TQ_CHECKPOINT_VERSION_2 ? PREFIX_V1 + 4 : PREFIX;
}

static void check_loaded(const tq_dqn *a, const tq_checkpoint_info *info, const uint8_t *buf,
                         size_t size, int resave)
{
    FUZZ_CHECK(a->in_episode == 0);
    FUZZ_CHECK(a->replay.total == info->replay_total);
    FUZZ_CHECK(tq_replay_size(&a->replay) == info->replay_size);
    if (info->numeric == TQ_NUMERIC_F32)
        check_params(a, buf + prefix_of(info->version, info->numeric));
    const uint8_t *recs = buf + size - 4 - info->n_records * TQ_REPLAY_RECORD_BYTES;
    static uint8_t rec[TQ_REPLAY_RECORD_BYTES];
    for (uint64_t i = 0; i < info->n_records; i++) {
        FUZZ_CHECK(tq_replay_get_record(rec, &a->replay, info->rec_first + i) == TQ_OK);
        FUZZ_CHECK(memcmp(rec, recs + i * TQ_REPLAY_RECORD_BYTES, sizeof rec) == 0);
        uint8_t act = rec[TQ_PP_FRAME];
        FUZZ_CHECK(act < TQ_NET_N_ACTIONS || act == TQ_REPLAY_NO_ACTION);
    }
    if (resave) {
        size_t w = 0;
        tq_status st = tq_checkpoint_save(again, &w, a, info->user, info->user_bytes,
                                          info->rec_first, info->n_records, crc_zero,
                                          sizeof again);
        const size_t added = PREFIX - prefix_of(info->version, info->numeric);
        if (info->numeric == TQ_NUMERIC_F32 && added > 0) {
            /* saved as version 3: the same bytes with n_step 1 (version 1) and
             * early_end_terminal 0 after the config; the body length grows by as much */
            static const uint8_t ins[8] = {1, 0, 0, 0, 0, 0, 0, 0};
            const size_t keep = NSTEP_AT + 8 - added; /* bytes before the insertion */
            FUZZ_CHECK(st == TQ_OK && w == size + added);
            FUZZ_CHECK(memcmp(again, buf, 8) == 0 && again[8] == TQ_CHECKPOINT_VERSION &&
                       memcmp(again + 9, buf + 9, 7) == 0);
            FUZZ_CHECK(memcmp(again + TQ_CHECKPOINT_HEADER, buf + TQ_CHECKPOINT_HEADER,
                              keep - TQ_CHECKPOINT_HEADER) == 0);
            FUZZ_CHECK(memcmp(again + keep, ins + 8 - added, added) == 0);
            FUZZ_CHECK(memcmp(again + keep + added, buf + keep, size - keep) == 0);
        } else {
            FUZZ_CHECK(st == TQ_OK && w == size);
            FUZZ_CHECK(memcmp(again, buf, size) == 0);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    const uint8_t m = data[0];
    data++, size--;
    const uint8_t *buf = data;
    size_t n = size;
    tq_crc32_fn crc = NULL;
    uint32_t patch_at = 0;
    int patched = 0;
    size_t written = 0; /* bytes of big after the blocks this input wrote (tail + CRC) */
    size_t head = PREFIX, zeros = PARAM_BYTES; /* the f32 layout */
    if (m & 1) {
        if (size >= 16 && data[12] == TQ_CHECKPOINT_TAG_FX && !data[13] && !data[14] &&
            !data[15])
            head = PREFIX_V1 + FX_HEAD, zeros = FX_BLOCK_BYTES;
        else if (size >= 12 && !data[9] && !data[10] && !data[11] &&
                 (data[8] == TQ_CHECKPOINT_VERSION_1 || data[8] == TQ_CHECKPOINT_VERSION_2))
            head = prefix_of(data[8], TQ_NUMERIC_F32); /* an older f32 format */
        if (size < head)
            return 0;
        const uint8_t *tail = data + head;
        size_t tail_n = size - head;
        if ((m & 4) && tail_n >= 8) {
            patch_at = (uint32_t)(((uint32_t)tail[0] | (uint32_t)tail[1] << 8 |
                                   (uint32_t)tail[2] << 16 | (uint32_t)tail[3] << 24) %
                                  (zeros / 4));
            memcpy(big + head + 4 * (size_t)patch_at, tail + 4, 4);
            patched = 1;
            tail += 8, tail_n -= 8;
        }
        if (tail_n > MAX_TAIL)
            tail_n = MAX_TAIL;
        memcpy(big, data, head);
        memcpy(big + head + zeros, tail, tail_n);
        n = head + zeros + tail_n + 4;
        written = tail_n + 4;
        le32(big + n - 4, 0);
        if (m & 2)
            le64(big + 16, (uint64_t)(n - TQ_CHECKPOINT_HEADER - 4));
        buf = big;
        crc = crc_zero;
    }
    tq_checkpoint_info info;
    const char *what = NULL;
    tq_status st = tq_checkpoint_peek(&info, &what, buf, n, crc);
    FUZZ_CHECK(st == TQ_OK || st == TQ_ERR_FORMAT || st == TQ_ERR_UNSUPPORTED);
    if (st != TQ_OK) {
        FUZZ_CHECK(what != NULL && what[0] != '\0');
        goto out;
    }
    FUZZ_CHECK(tq_dqn_config_check(&info.cfg, NULL) == TQ_OK);
    FUZZ_CHECK(info.user >= buf && info.user + info.user_bytes <= buf + n);
    FUZZ_CHECK(info.replay_size <= info.cfg.replay_capacity &&
               info.replay_size <= info.replay_total);
    FUZZ_CHECK(info.rec_first + info.n_records <= info.replay_total);
    FUZZ_CHECK(info.rec_first >= info.replay_total - info.replay_size);
    FUZZ_CHECK(info.n_records * TQ_REPLAY_RECORD_BYTES <= n);
    /* what tinyq train --resume reads next */
    train_cfg tc;
    long episode = 0;
    char err[700];
    const int blob_ok = train_cfg_read_blob(&tc, &episode, (const char *)info.user,
                                            info.user_bytes, err, sizeof err);
    if (blob_ok)
        FUZZ_CHECK(episode >= 1 && train_cfg_check(&tc, err, sizeof err));
    else
        FUZZ_CHECK(err[0] != '\0');
    if (!((m & 8) && info.cfg.replay_capacity <= MAX_CAP)) {
        if (blob_ok)
            FUZZ_ACCEPTED(); /* peeked whole, the resume's config read; no load asked */
    } else {
        tq_dqn *a = agent_for(&info.cfg);
        st = tq_checkpoint_load(a, &what, buf, n, crc);
        FUZZ_CHECK(st == TQ_OK || st == TQ_ERR_FORMAT);
        if (st == TQ_OK) {
            if (blob_ok)
                FUZZ_ACCEPTED();
            check_loaded(a, &info, buf, n, (m & 16) && (m & 1));
            if (patched && info.numeric == TQ_NUMERIC_F32) { /* the one float not 0 */
                size_t b = patch_at / TQ_NET_N_PARAMS, i = patch_at % TQ_NET_N_PARAMS;
                const float *p[4] = {a->online, a->target, a->adam_m, a->adam_v};
                FUZZ_CHECK(isfinite(p[b][i]) && (b < 3 || p[b][i] >= 0.0f));
            }
        }
        else
            FUZZ_CHECK(what != NULL && what[0] != '\0');
    }
out:
    /* big back to all zeros, so the next input (e.g. an f32 one after an fx one, whose tail
     * lies inside the f32 blocks) sees zero blocks, as its seed promises */
    if (patched)
        memset(big + head + 4 * (size_t)patch_at, 0, 4);
    if (m & 1) {
        memset(big, 0, head);
        memset(big + head + zeros, 0, written);
    }
    return 0;
}
