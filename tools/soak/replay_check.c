/* tinyq soak tool — checks that the replay of a `tinyq train` run never mixes episodes.
 *
 * Usage: replay_check DIR [SAMPLES]
 *
 * Rebuilds the run's replay as `tinyq train --resume` does (DIR/replay.bin's slots older than
 * the checkpoint's records, then DIR/checkpoint), and checks it against the episode
 * boundaries taken independently from DIR/log.csv: episode e stored 1 + ceil(length_e /
 * action_repeat) entries (its reset frame, then one per agent step), so
 *   1. the entries of all episodes add up to the replay's total, the agent steps and frames
 *      to the checkpoint's counters;
 *   2. every stored entry's distance to its episode's first frame is min(i - first, 3);
 *   3. an entry has no action exactly when it is the last of its episode;
 *   4. the stack of every sampleable transition (tq_replay_stack, s and s') is made of frames
 *      i-3..i of its own episode, the first frame repeated before the episode's start;
 *   5. SAMPLES (default 100,000) transitions drawn by tq_replay_sample_f32, the agent's
 *      sampler, hold exactly those frames (gray / 255) in s and s'.
 * Prints one line per check and exits 0, or names the first violation and exits 1. */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../tinyq/train_cfg.h"
#include "tinyq/checkpoint.h"
#include "tinyq/dqn.h"

#define RING_HEADER 32
#define RING_SLOT (8 + TQ_REPLAY_RECORD_BYTES + 4)

static const char *dir;

/* names the violation and exits 1 (exit: what main holds stays reachable for valgrind) */
static int die(const char *fmt, const char *a, unsigned long long b)
{
    fprintf(stderr, "replay_check: %s: ", dir);
    fprintf(stderr, fmt, a, b);
    fprintf(stderr, "\n");
    exit(1);
}

static uint8_t *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 1 << 20, len = 0, got;
    uint8_t *b = malloc(cap);
    while (b && (got = fread(b + len, 1, cap - len, f)) > 0) {
        len += got;
        if (len == cap) {
            uint8_t *nb = realloc(b, cap *= 2);
            if (!nb)
                free(b);
            b = nb;
        }
    }
    fclose(f);
    *n = len;
    return b;
}

static uint64_t rd64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int k = 0; k < 8; k++)
        v |= (uint64_t)p[k] << (8 * k);
    return v;
}

/* the episode of logical entry i: first[e] <= i < first[e + 1] (e from 0) */
static size_t episode_of(const uint64_t *first, size_t n_ep, uint64_t i)
{
    size_t lo = 0, hi = n_ep; /* first[lo] <= i < first[hi] */
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (first[mid] <= i)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

int main(int argc, char **argv)
{
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: replay_check DIR [SAMPLES]\n");
        return 2;
    }
    dir = argv[1];
    long samples = argc == 3 ? strtol(argv[2], NULL, 10) : 100000;
    char path[4096];

    /* the checkpoint and its config */
    snprintf(path, sizeof path, "%s/checkpoint", dir);
    size_t ck_n;
    uint8_t *ck = slurp(path, &ck_n);
    if (!ck)
        return die("cannot read %s%.0llu", path, 0);
    tq_checkpoint_info info;
    const char *what = NULL;
    if (tq_checkpoint_peek(&info, &what, ck, ck_n, NULL) != TQ_OK)
        return die("checkpoint: %s%.0llu", what ? what : "refused", 0);
    train_cfg cfg;
    long episodes;
    char err[700];
    if (!train_cfg_read_blob(&cfg, &episodes, (const char *)info.user, info.user_bytes, err,
                             sizeof err))
        return die("checkpoint: %s%.0llu", err, 0);
    const uint32_t cap = cfg.dqn.replay_capacity;
    const int ar = cfg.dqn.action_repeat;

    /* 1. boundaries from log.csv */
    snprintf(path, sizeof path, "%s/log.csv", dir);
    size_t log_n;
    uint8_t *logb = slurp(path, &log_n);
    if (!logb)
        return die("cannot read %s%.0llu", path, 0);
    uint64_t *first = malloc(((size_t)episodes + 1) * sizeof *first);
    if (!first)
        return die("out of memory%s%.0llu", "", 0);
    char *line = (char *)logb, *end = (char *)logb + log_n;
    uint64_t entries = 0, steps = 0, frames = 0;
    long rows = 0;
    char *nl = memchr(line, '\n', (size_t)(end - line)); /* header */
    for (line = nl ? nl + 1 : end; line < end && rows < episodes; rows++) {
        nl = memchr(line, '\n', (size_t)(end - line));
        if (!nl)
            break;
        *nl = '\0';
        long ep, len;
        unsigned long long env;
        double ret;
        if (sscanf(line, "%ld,%llu,%lf,%ld", &ep, &env, &ret, &len) != 4 || ep != rows + 1 ||
            len < 1)
            return die("log.csv row %s%llu malformed", "", (unsigned long long)rows + 1);
        first[rows] = entries;
        uint64_t agent = ((uint64_t)len + (uint64_t)ar - 1) / (uint64_t)ar;
        entries += 1 + agent;
        steps += agent;
        frames += (uint64_t)len;
        if (env != frames)
            return die("log.csv row %s%llu: env_steps is not the sum of the lengths", "",
                       (unsigned long long)rows + 1);
        line = nl + 1;
    }
    if (rows != episodes)
        return die("log.csv has fewer rows than the checkpoint's episodes%s (%llu)", "",
                   (unsigned long long)rows);
    first[rows] = entries;
    if (entries != info.replay_total || steps != info.agent_steps || frames != info.env_steps)
        return die("check 1 failed: log.csv gives %s%llu replay entries but the checkpoint "
                   "holds a different total, agent steps or frames",
                   "", (unsigned long long)entries);
    printf("1. %ld episodes in log.csv: %llu entries = the replay total, %llu agent steps, "
           "%llu frames = the checkpoint's\n",
           episodes, (unsigned long long)entries, (unsigned long long)steps,
           (unsigned long long)frames);

    /* the replay, as --resume rebuilds it */
    size_t bytes = tq_dqn_mem_size(&cfg.dqn);
    void *mem = bytes ? malloc(bytes) : NULL;
    tq_dqn a;
    if (!mem || tq_dqn_init(&a, mem, bytes, &cfg.dqn, cfg.seed) != TQ_OK)
        return die("cannot make the agent%s%.0llu", "", 0);
    snprintf(path, sizeof path, "%s/replay.bin", dir);
    int fd = open(path, O_RDONLY);
    if (fd < 0)
        return die("cannot read %s%.0llu", path, 0);
    static uint8_t slotb[RING_SLOT];
    const uint64_t lo = info.replay_total - info.replay_size;
    for (uint64_t i = lo; i < info.rec_first; i++) {
        off_t at = (off_t)RING_HEADER + (off_t)(i % cap) * RING_SLOT;
        uint32_t crc = 0;
        if (pread(fd, slotb, RING_SLOT, at) != (ssize_t)RING_SLOT)
            return die("replay.bin: slot of entry %s%llu missing", "", (unsigned long long)i);
        for (int k = 0; k < 4; k++)
            crc |= (uint32_t)slotb[8 + TQ_REPLAY_RECORD_BYTES + k] << (8 * k);
        if (rd64(slotb) != i || crc != tq_crc32(0, slotb, 8 + TQ_REPLAY_RECORD_BYTES))
            return die("replay.bin: entry %s%llu not in its slot or corrupt", "",
                       (unsigned long long)i);
        if (tq_replay_put_record(&a.replay, i, slotb + 8) != TQ_OK)
            return die("replay.bin: entry %s%llu malformed", "", (unsigned long long)i);
    }
    close(fd);
    if (tq_checkpoint_load(&a, &what, ck, ck_n, NULL) != TQ_OK)
        return die("checkpoint: %s%.0llu", what ? what : "refused", 0);
    free(ck);
    const tq_replay *rb = &a.replay;

    /* 2-4. every stored entry */
    uint64_t valid = 0, starts = 0;
    for (uint64_t i = lo; i < rb->total; i++) {
        size_t e = episode_of(first, (size_t)episodes, i);
        size_t k = (size_t)(i % cap);
        uint64_t d = i - first[e];
        if (rb->dist[k] != (d < 3 ? d : 3))
            return die("check 2 failed: entry %s%llu has the wrong distance to its episode's "
                       "first frame", "", (unsigned long long)i);
        starts += d == 0;
        int last = i + 1 == first[e + 1];
        if ((rb->action[k] == TQ_REPLAY_NO_ACTION) != last)
            return die("check 3 failed: entry %s%llu: action present/absent does not match "
                       "the episode's end", "", (unsigned long long)i);
        if (!tq_replay_valid(rb, i))
            continue;
        valid++;
        for (int s = 0; s < 2; s++) { /* s and s' */
            uint64_t j = i + (uint64_t)s;
            if (episode_of(first, (size_t)episodes, j) != e)
                return die("check 4 failed: the next state of entry %s%llu is in another "
                           "episode", "", (unsigned long long)i);
            const uint8_t *f[TQ_PP_STACK];
            if (tq_replay_stack(f, rb, j) != TQ_OK)
                return die("check 4 failed: no stack for entry %s%llu", "",
                           (unsigned long long)j);
            for (int t = 0; t < TQ_PP_STACK; t++) {
                uint64_t want = j + (uint64_t)t < (uint64_t)(TQ_PP_STACK - 1) + first[e]
                                    ? first[e]
                                    : j + (uint64_t)t - (uint64_t)(TQ_PP_STACK - 1);
                if (f[t] != rb->frames + (size_t)(want % cap) * TQ_PP_FRAME)
                    return die("check 4 failed: the stack of entry %s%llu holds a frame of "
                               "another episode or position", "", (unsigned long long)j);
            }
        }
    }
    printf("2-4. %llu stored entries [%llu, %llu), %llu episode starts among them, %llu "
           "transitions: every distance, action end and stack (s and s') within its episode\n",
           (unsigned long long)(rb->total - lo), (unsigned long long)lo,
           (unsigned long long)rb->total, (unsigned long long)starts,
           (unsigned long long)valid);

    /* 5. the agent's sampler */
    enum { B = 32 };
    float *s = malloc((size_t)B * TQ_PP_STACK * TQ_PP_FRAME * sizeof *s);
    float *s2 = malloc((size_t)B * TQ_PP_STACK * TQ_PP_FRAME * sizeof *s2);
    if (!s || !s2)
        return die("out of memory%s%.0llu", "", 0);
    uint8_t act[B], done[B];
    float rew[B];
    uint64_t idx[B];
    tq_rng rng;
    tq_rng_seed(&rng, 12345, 0);
    long checked = 0;
    while (checked < samples) {
        if (tq_replay_sample_f32(s, s2, act, rew, done, idx, &a.replay, &rng, B) != TQ_OK)
            return die("sampling failed%s%.0llu", "", 0);
        for (int b = 0; b < B; b++, checked++) {
            uint64_t i = idx[b];
            size_t e = episode_of(first, (size_t)episodes, i);
            for (int sn = 0; sn < 2; sn++) {
                const float *x = (sn ? s2 : s) + (size_t)b * TQ_PP_STACK * TQ_PP_FRAME;
                uint64_t j = i + (uint64_t)sn;
                for (int t = 0; t < TQ_PP_STACK; t++) {
                    uint64_t want = j + (uint64_t)t < (uint64_t)(TQ_PP_STACK - 1) + first[e]
                                        ? first[e]
                                        : j + (uint64_t)t - (uint64_t)(TQ_PP_STACK - 1);
                    const uint8_t *fr = rb->frames + (size_t)(want % cap) * TQ_PP_FRAME;
                    const float *xt = x + (size_t)t * TQ_PP_FRAME;
                    for (int p = 0; p < TQ_PP_FRAME; p++)
                        if (lrintf(xt[p] * 255.0f) != fr[p])
                            return die("check 5 failed: sampled transition %s%llu holds a "
                                       "frame that is not its episode's", "",
                                       (unsigned long long)i);
                }
            }
            if (act[b] != rb->action[i % cap] || done[b] != rb->done[i % cap])
                return die("check 5 failed: sampled transition %s%llu has another entry's "
                           "action or done", "", (unsigned long long)i);
        }
    }
    printf("5. %ld sampled transitions (tq_replay_sample_f32): s and s' are their own "
           "episode's frames\n", checked);
    printf("replay_check: %s: no episode mixing\n", dir);
    free(s);
    free(s2);
    free(first);
    free(logb);
    free(mem);
    return 0;
}
