/* tinyq program — `tinyq train`: the DQN agent on CarRacing (dqn.h through env.h), with a
 * deterministic log, model files, checkpoints and bit-identical resume.
 *
 * Files in DIR:
 *   log.csv          episode,env_steps,return,length,tiles,epsilon,mean_loss (deterministic)
 *   timing.csv       episode,elapsed_s,episode_s,env_steps_per_s,grad_steps_per_s
 *   config.txt       the run's configuration (key = value, readable by --config)
 *   model.safetensors every model_every episodes and at the end (metadata: model_file.h)
 *   model-E.safetensors with --keep-models K: the model at every episode E that K divides
 *   checkpoint       the agent (checkpoint.h) at the last checkpointed episode end, with the
 *                    replay records added since the checkpoint before it; temp + rename
 *   replay.bin       the replay ring as slots (logical index, record, CRC-32), brought up to
 *                    date AFTER each checkpoint is in place (redo log: a crash in between is
 *                    repaired on resume from the records in the checkpoint)
 * A checkpoint is serialized in memory at every episode end and written every
 * checkpoint_every episodes, at the end, and when SIGINT/SIGTERM stops the run. */
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

#include "cli.h"
#include "cmds.h"
#include "fileio.h"
#include "model_file.h"
#include "threads.h"
#include "train_cfg.h"
#include "tinyq/checkpoint.h"
#include "tinyq/dqn.h"
#include "tinyq/sim/outfile.h"
#include "tinyq/sim/racing.h"

#define CMD "train"
#define RING_MAGIC "TINYQRPL"
#define RING_HEADER 32
#define RING_SLOT (8 + TQ_REPLAY_RECORD_BYTES + 4)

static volatile sig_atomic_t stop_signal;

static void on_signal(int sig) { stop_signal = sig; }

static uint32_t zcrc(uint32_t crc, const uint8_t *p, size_t n)
{
    while (n > 0) { /* zlib takes uInt lengths */
        uInt k = n > 0x40000000u ? 0x40000000u : (uInt)n;
        crc = (uint32_t)crc32(crc, p, k);
        p += k;
        n -= k;
    }
    return crc;
}

static void train_usage(FILE *f)
{
    fprintf(f, "usage: tinyq train --episodes N --out DIR [--config FILE] [--KEY VALUE ...]\n"
               "                   [--threads T] [--keep-models K]\n"
               "       tinyq train --resume DIR --episodes N [--threads T] [--keep-models K]\n"
               "                   [--lr_decay_from E --lr_decay_to R --lr_decay_episodes K]\n"
               "                   [--epsilon_late_from E --epsilon_late_to P "
               "--epsilon_late_episodes K]\n"
               "                   [--early_end_terminal_from E]\n\n"
               "Trains the DQN agent on CarRacing-v3 (discrete) for N episodes in all and writes\n"
               "DIR/log.csv, DIR/timing.csv, DIR/config.txt, DIR/model.safetensors, DIR/checkpoint\n"
               "and DIR/replay.bin. --resume continues a stopped run bit-identically (its config\n"
               "comes from the checkpoint). SIGINT/SIGTERM stop after the current step, keeping\n"
               "the checkpoint of the last finished episode.\n"
               "--threads T (1..%d, default 1) splits the fast kernels' work; it changes no\n"
               "result, so a run may be resumed with another T.\n"
               "--keep-models K also writes DIR/model-E.safetensors at the end of every\n"
               "episode E that K divides (this invocation's episodes; it changes no result),\n"
               "for choosing a model among many by a validation evaluation.\n"
               "The environment's TQ_ISA (generic, avx2, avx512) lowers the fast kernels'\n"
               "instruction set (avx2 and avx512 give the same bits; generic, no x86 kernel,\n"
               "rounds differently).\n\n"
               "keys (config file lines 'key = value', or options --key VALUE):\n",
            TQ_MAX_THREADS);
    for (size_t k = 0; k < train_cfg_n_keys(); k++)
        fprintf(f, "  %-20s %s\n", train_cfg_key(k), train_cfg_help(k));
}

/* ---- the run ------------------------------------------------------------------------------ */

typedef struct kv {
    const char *key, *value;
} kv;

typedef struct run {
    const char *dir;
    char p_log[4200], p_timing[4200], p_ck[4200], p_ring[4200], p_model[4200], p_cfg[4200];
    train_cfg cfg;
    long episodes, done;
    tq_dqn agent;
    void *mem;
    tq_racing *env;
    tq_env tenv;
    FILE *log, *timing;
    int ring_fd;
    uint64_t disk_total;       /* replay total of the checkpoint on disk (ring file holds it) */
    long disk_episode;         /* episode of the checkpoint on disk (0: none) */
    uint8_t *ck;               /* the checkpoint of the last finished episode, in memory */
    size_t ck_len, ck_cap;
    uint64_t ck_first, ck_n;   /* its replay records */
    long ck_episode;
    double returns[50];        /* last 50 returns, for the average */
    long n_returns;
    double t_start;
    int want_numeric;          /* --numeric given with --resume (0 f32, 1 fx), else -1 */
    const kv *sched;           /* learning-rate schedule keys given with --resume */
    size_t n_sched;
    long keep_every;           /* --keep-models K (0: off) */
} run;

static void path_in(char *out, size_t cap, const char *dir, const char *name)
{
    snprintf(out, cap, "%s/%s", dir, name);
}

static int fail(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "tinyq " CMD ": ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return 1;
}

/* ---- replay ring file ------------------------------------------------------------------- */

static void le64(uint8_t *p, uint64_t v)
{
    for (int k = 0; k < 8; k++)
        p[k] = (uint8_t)(v >> (8 * k));
}
static uint64_t rd64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int k = 0; k < 8; k++)
        v |= (uint64_t)p[k] << (8 * k);
    return v;
}

/* pwrite of all n bytes (a short write, e.g. at a file-size limit, is followed by one that
 * fails with the reason in errno); 0 on success, -1 with errno set */
static int pwrite_all(int fd, const uint8_t *p, size_t n, off_t at)
{
    while (n > 0) {
        ssize_t w = pwrite(fd, p, n, at);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            if (w == 0)
                errno = EIO;
            return -1;
        }
        p += w;
        n -= (size_t)w;
        at += w;
    }
    return 0;
}

static int ring_open(run *r, int create)
{
    r->ring_fd = open(r->p_ring, O_RDWR | (create ? O_CREAT | O_TRUNC : 0), 0666);
    if (r->ring_fd < 0) {
        fprintf(stderr, "tinyq " CMD ": %s: %s\n", r->p_ring, strerror(errno));
        return 0;
    }
    uint8_t h[RING_HEADER] = {0};
    if (create) {
        memcpy(h, RING_MAGIC, 8);
        h[8] = 1; /* version */
        le64(h + 16, r->cfg.dqn.replay_capacity);
        if (pwrite_all(r->ring_fd, h, sizeof h, 0) != 0) {
            fprintf(stderr, "tinyq " CMD ": %s: write: %s\n", r->p_ring, strerror(errno));
            return 0;
        }
        return 1;
    }
    if (pread(r->ring_fd, h, sizeof h, 0) != (ssize_t)sizeof h || memcmp(h, RING_MAGIC, 8) ||
        h[8] != 1 || rd64(h + 16) != r->cfg.dqn.replay_capacity) {
        fprintf(stderr, "tinyq " CMD ": %s: not this run's replay file (bad header)\n",
                r->p_ring);
        return 0;
    }
    return 1;
}

/* records [first, first + n) of the agent's replay into their slots, then fsync */
static int ring_write(run *r, uint64_t first, uint64_t n)
{
    static uint8_t slot[RING_SLOT];
    for (uint64_t i = first; i < first + n; i++) {
        le64(slot, i);
        tq_status st = tq_replay_get_record(slot + 8, &r->agent.replay, i);
        if (st != TQ_OK) {
            fail("replay record missing: %s%s", tq_status_str(st), "");
            return 0;
        }
        uint32_t crc = zcrc(0, slot, 8 + TQ_REPLAY_RECORD_BYTES);
        for (int k = 0; k < 4; k++)
            slot[8 + TQ_REPLAY_RECORD_BYTES + k] = (uint8_t)(crc >> (8 * k));
        off_t at = (off_t)RING_HEADER + (off_t)(i % r->cfg.dqn.replay_capacity) * RING_SLOT;
        if (pwrite_all(r->ring_fd, slot, RING_SLOT, at) != 0) {
            fprintf(stderr, "tinyq " CMD ": %s: write: %s\n", r->p_ring, strerror(errno));
            return 0;
        }
    }
    if (fsync(r->ring_fd) != 0) {
        fprintf(stderr, "tinyq " CMD ": %s: fsync: %s\n", r->p_ring, strerror(errno));
        return 0;
    }
    return 1;
}

static int ring_read(run *r, uint64_t i, uint8_t *rec)
{
    static uint8_t slot[RING_SLOT];
    off_t at = (off_t)RING_HEADER + (off_t)(i % r->cfg.dqn.replay_capacity) * RING_SLOT;
    uint32_t crc = 0;
    if (pread(r->ring_fd, slot, RING_SLOT, at) == (ssize_t)RING_SLOT) {
        for (int k = 0; k < 4; k++)
            crc |= (uint32_t)slot[8 + TQ_REPLAY_RECORD_BYTES + k] << (8 * k);
        if (rd64(slot) == i && crc == zcrc(0, slot, 8 + TQ_REPLAY_RECORD_BYTES)) {
            memcpy(rec, slot + 8, TQ_REPLAY_RECORD_BYTES);
            return 1;
        }
    }
    char what[64];
    snprintf(what, sizeof what, "%llu", (unsigned long long)i);
    fprintf(stderr,
            "tinyq " CMD ": %s: replay entry %s missing or corrupt (truncated file or bad "
            "CRC)\n",
            r->p_ring, what);
    return 0;
}

/* ---- checkpoints ------------------------------------------------------------------------ */

/* the caller blob: "episode E\n" then the config as key = value text */
static int ck_make(run *r, long episode)
{
    char *text = NULL;
    size_t text_len = 0;
    FILE *m = open_memstream(&text, &text_len);
    if (!m)
        return fail("%s%s", "out of memory", "");
    fprintf(m, "episode %ld\n", episode);
    train_cfg_write(m, &r->cfg);
    fclose(m);
    const tq_replay *rb = &r->agent.replay;
    uint64_t first = rb->total - tq_replay_size(rb);
    if (first < r->disk_total)
        first = r->disk_total;
    uint64_t n = rb->total - first;
    size_t need = tq_checkpoint_size_numeric(r->cfg.dqn.numeric, text_len, n);
    if (need > r->ck_cap) {
        uint8_t *b = realloc(r->ck, need);
        if (!b) {
            free(text);
            return fail("%s%s", "out of memory for the checkpoint", "");
        }
        r->ck = b;
        r->ck_cap = need;
    }
    tq_status st = tq_checkpoint_save(r->ck, &r->ck_len, &r->agent, (const uint8_t *)text,
                                      text_len, first, n, zcrc, r->ck_cap);
    free(text);
    if (st != TQ_OK)
        return fail("serializing the checkpoint: %s%s", tq_status_str(st), "");
    r->ck_first = first;
    r->ck_n = n;
    r->ck_episode = episode;
    return 0;
}

/* writes the in-memory checkpoint, then brings the ring file up to date */
static int ck_flush(run *r)
{
    if (r->ck_episode <= r->disk_episode)
        return 0;
    char err[4400];
    if (tq_file_write_atomic(err, r->p_ck, r->ck, r->ck_len, sizeof err) != TQ_OK)
        return fail("%s%s", err, "");
    if (!ring_write(r, r->ck_first, r->ck_n))
        return 1;
    r->disk_total = r->agent.replay.total;
    r->disk_episode = r->ck_episode;
    return 0;
}

/* ---- csv files -------------------------------------------------------------------------- */

/* keeps the header and the first `rows` rows of path (atomically); returns the returns of
 * the kept log rows through r when is_log */
static int csv_keep(run *r, const char *path, long rows, int is_log)
{
    uint8_t *d = NULL;
    size_t n = 0;
    char err[4400];
    if (tq_file_read(&d, &n, err, path, (size_t)1 << 30, sizeof err) != TQ_OK)
        return fail("%s%s", err, "");
    size_t at = 0;
    long line = 0;
    while (at < n && line <= rows) {
        size_t e = at;
        while (e < n && d[e] != '\n')
            e++;
        if (e == n) /* a last line without newline is cut off by a crash: dropped */
            break;
        if (is_log && line >= 1) {
            /* sscanf needs a string: the file's bytes end with no NUL (valgrind saw sscanf's
             * strlen run into the buffer's uninitialised end), so the line is copied out */
            char s[128];
            size_t len = e - at < sizeof s - 1 ? e - at : sizeof s - 1;
            memcpy(s, d + at, len);
            s[len] = '\0';
            long ep = 0;
            unsigned long long es;
            double ret;
            if (sscanf(s, "%ld,%llu,%lf", &ep, &es, &ret) != 3 || ep != line) {
                free(d);
                char row[32];
                snprintf(row, sizeof row, "%ld", line);
                return fail("%s: row %s is not that episode's (log and checkpoint disagree)",
                            path, row);
            }
            r->returns[r->n_returns++ % 50] = ret;
        }
        at = e + 1;
        line++;
    }
    if (line <= rows) {
        free(d);
        char want[32];
        snprintf(want, sizeof want, "%ld", rows);
        return fail("%s has fewer rows than the checkpoint's %s episodes", path, want);
    }
    tq_status st = tq_file_write_atomic(err, path, d, at, sizeof err);
    free(d);
    if (st != TQ_OK)
        return fail("%s%s", err, "");
    return 0;
}

static FILE *open_append(const char *path, const char *header)
{
    struct stat sb;
    int fresh = stat(path, &sb) != 0;
    FILE *f = fopen(path, "a");
    if (!f) {
        fprintf(stderr, "tinyq " CMD ": %s: %s\n", path, strerror(errno));
        return NULL;
    }
    if (fresh)
        fprintf(f, "%s\n", header);
    return f;
}

/* ---- the environment -------------------------------------------------------------------- */

static int env_make(run *r)
{
    tq_racing_config rc = tq_racing_default_config();
    rc.max_episode_steps = (int)r->cfg.max_episode_steps;
    rc.obs_osmesa = r->cfg.renderer;
    char err[512];
    tq_status st = tq_racing_create(&r->env, &rc, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq " CMD ": creating the environment: %s%s%s\n", tq_status_str(st),
                err[0] ? ": " : "", err);
        return 0;
    }
    tq_racing_as_env(r->env, &r->tenv);
    return 1;
}

static void fmt_time(char *buf, size_t cap, double s)
{
    if (!isfinite(s) || s < 0)
        s = 0;
    long t = (long)(s + 0.5);
    snprintf(buf, cap, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
}

/* ---- setup ------------------------------------------------------------------------------ */

static int agent_alloc(run *r, uint64_t seed)
{
    size_t bytes = tq_dqn_mem_size(&r->cfg.dqn);
    r->mem = bytes ? malloc(bytes) : NULL;
    if (!r->mem) {
        char b[32];
        snprintf(b, sizeof b, "%zu", bytes);
        return fail("cannot allocate %s bytes for the agent (replay_capacity %s)", b, "");
    }
    tq_status st = tq_dqn_init(&r->agent, r->mem, bytes, &r->cfg.dqn, seed);
    if (st != TQ_OK)
        return fail("agent: %s%s", tq_status_str(st), "");
    return 0;
}

/* config.txt = the run's config (written whole, or the old file stays) */
static int write_config(run *r)
{
    char err[4400];
    char *text = NULL;
    size_t len = 0;
    FILE *m = open_memstream(&text, &len);
    if (!m)
        return fail("%s%s", "out of memory", "");
    train_cfg_write(m, &r->cfg);
    fclose(m);
    tq_status st = tq_file_write_atomic(err, r->p_cfg, text, len, sizeof err);
    free(text);
    return st == TQ_OK ? 0 : fail("%s%s", err, "");
}

/* A per-episode schedule of the config (train_cfg.h): the learning-rate decay or the late
 * epsilon phase, for resume_schedule's rules. */
typedef struct sched_view {
    const char *from_key; /* its first-episode key */
    const char *what;     /* "learning-rate decay" */
    const char *value;    /* the key it moves: "lr" */
    long from;            /* its first episode (0 off) */
    double to;            /* the value it ends at */
    long episodes;        /* its length */
    double before;        /* the value before it */
} sched_view;

static int sched_views(sched_view v[3], const train_cfg *c)
{
    v[0] = (sched_view){"lr_decay_from", "learning-rate decay", "lr", c->lr_decay_from,
                        c->lr_decay_to, c->lr_decay_episodes, c->dqn.adam.lr};
    v[1] = (sched_view){"epsilon_late_from", "late epsilon phase", "epsilon_end",
                        c->eps_late_from, c->eps_late_to, c->eps_late_episodes,
                        c->dqn.eps_end};
    v[2] = (sched_view){"early_end_terminal_from", "switch to terminal early ends",
                        "early_end_terminal", c->eet_from, 1, 1, 0};
    return 3;
}

/* --lr_decay_* / --epsilon_late_* / --early_end_terminal_from with --resume: the new
 * schedules over the checkpoint's config. A run's own schedule may always be given again;
 * otherwise only a schedule that has not begun by the checkpoint's episode may be changed, and
 * only to one that begins after it: the run then is the uninterrupted run of the new config.
 * 1 when accepted (resume() rewrites config.txt once the checkpoint has loaded). */
static int resume_schedule(run *r, long episode)
{
    char err[4400], e[32];
    const train_cfg old = r->cfg;
    for (size_t k = 0; k < r->n_sched; k++)
        if (!train_cfg_set(&r->cfg, r->sched[k].key, r->sched[k].value, err, sizeof err)) {
            fprintf(stderr, "tinyq " CMD ": --%s\n", err);
            return 0;
        }
    if (!train_cfg_check(&r->cfg, err, sizeof err)) {
        fprintf(stderr, "tinyq " CMD ": %s\n", err);
        return 0;
    }
    snprintf(e, sizeof e, "%ld", episode);
    sched_view was[3], now[3];
    int n = sched_views(was, &old);
    (void)sched_views(now, &r->cfg);
    for (int k = 0; k < n; k++) {
        const sched_view *o = &was[k], *w = &now[k];
        if (o->from == w->from && o->to == w->to && o->episodes == w->episodes)
            continue; /* the schedule it has: nothing changes */
        if (o->from > 0 && o->from <= episode) {
            fprintf(stderr, "tinyq " CMD ": --%s: the %s of %s began at episode %ld, before "
                            "its checkpoint's %s; it cannot change now\n",
                    w->from_key, o->what, r->dir, o->from, e);
            return 0;
        }
        if (w->from > 0 && w->from <= episode) {
            fprintf(stderr, "tinyq " CMD ": --%s %ld: %s's checkpoint holds %s episodes "
                            "trained at %s %g; a resumed run's %s must begin after them "
                            "(--%s %ld or later)\n",
                    w->from_key, w->from, r->dir, e, w->value, o->before,
                    w->what, w->from_key, episode + 1);
            return 0;
        }
    }
    return 1;
}

static int resume(run *r)
{
    uint8_t *d = NULL;
    size_t n = 0;
    char err[4400];
    struct stat sb;
    if (stat(r->dir, &sb) != 0 || !S_ISDIR(sb.st_mode))
        return fail("--resume %s: not a directory", r->dir, "");
    if (tq_file_read(&d, &n, err, r->p_ck, (size_t)1 << 40, sizeof err) != TQ_OK)
        return fail("--resume %s: no valid checkpoint (%s); a run stopped before its first "
                    "checkpoint has nothing to resume: remove the folder and start it again",
                    r->dir, err);
    tq_checkpoint_info info;
    const char *what = NULL;
    tq_status st = tq_checkpoint_peek(&info, &what, d, n, zcrc);
    if (st != TQ_OK) {
        free(d);
        return fail("%s: %s", r->p_ck, what ? what : tq_status_str(st));
    }
    long episode = -1;
    if (!train_cfg_read_blob(&r->cfg, &episode, (const char *)info.user, info.user_bytes, err,
                             sizeof err)) {
        free(d);
        return fail("%s: %s", r->p_ck, err);
    }
    if (r->n_sched && !resume_schedule(r, episode)) {
        free(d);
        return 1;
    }
    static const char *const num_name[2] = {"f32", "fx"};
    if (r->cfg.dqn.numeric != info.numeric) {
        free(d);
        fprintf(stderr,
                "tinyq " CMD ": %s: its config says numeric = %s but it holds a numeric = %s "
                "agent (format tag): damaged checkpoint\n",
                r->p_ck, num_name[r->cfg.dqn.numeric != 0], num_name[info.numeric != 0]);
        return 1;
    }
    if (r->want_numeric >= 0 && r->want_numeric != (int)info.numeric) {
        free(d);
        fprintf(stderr,
                "tinyq " CMD ": --numeric %s: %s holds a numeric = %s run, which resumes only "
                "as %s (give --numeric %s or leave it out); nothing was changed\n",
                num_name[r->want_numeric != 0], r->p_ck, num_name[info.numeric != 0],
                num_name[info.numeric != 0], num_name[info.numeric != 0]);
        return 1;
    }
    if (r->episodes < episode) {
        free(d);
        char e[64];
        snprintf(e, sizeof e, "%ld", episode);
        return fail("--episodes is below the %s episodes the checkpoint in %s holds", e,
                    r->dir);
    }
    /* a run killed while writing a file leaves its temporary file (sim/outfile.h): remove */
    const char *own[] = {r->p_ck, r->p_log, r->p_timing, r->p_model, r->p_cfg};
    for (int k = 0; k < 5; k++)
        if (tq_outfile_remove_stale(own[k]) < 0) {
            free(d);
            return fail("%s: cannot read the folder: %s", r->dir, strerror(errno));
        }
    if (agent_alloc(r, r->cfg.seed)) {
        free(d);
        return 1;
    }
    if (!ring_open(r, 0)) {
        free(d);
        return 1;
    }
    /* the ring file's records, then the checkpoint's (and its records go to the file again:
     * a crash may have stopped that write) */
    uint64_t lo = info.replay_total - info.replay_size;
    static uint8_t rec[TQ_REPLAY_RECORD_BYTES];
    for (uint64_t i = lo; i < info.rec_first; i++) {
        if (!ring_read(r, i, rec)) {
            free(d);
            return 1;
        }
        if (tq_replay_put_record(&r->agent.replay, i, rec) != TQ_OK) {
            free(d);
            return fail("%s: %s", r->p_ring, "malformed replay record");
        }
    }
    /* the rate and epsilon in force when the checkpoint was written (the loader compares
     * configs) */
    if (tq_dqn_set_lr(&r->agent, train_cfg_lr_at(&r->cfg, episode)) != TQ_OK) {
        free(d);
        return fail("%s: %s", r->p_ck, "learning rate of its schedule out of range");
    }
    if (tq_dqn_set_eps_end(&r->agent, train_cfg_eps_end_at(&r->cfg, episode)) != TQ_OK) {
        free(d);
        return fail("%s: %s", r->p_ck, "epsilon of its late phase out of range");
    }
    if (tq_dqn_set_early_end_terminal(&r->agent, train_cfg_eet_at(&r->cfg, episode)) != TQ_OK) {
        free(d);
        return fail("%s: %s", r->p_ck, "early_end_terminal_from with numeric fx");
    }
    st = tq_checkpoint_load(&r->agent, &what, d, n, zcrc);
    free(d);
    if (st != TQ_OK)
        return fail("%s: %s", r->p_ck, what ? what : tq_status_str(st));
    if (!ring_write(r, info.rec_first, info.n_records))
        return 1;
    r->disk_total = info.replay_total;
    r->disk_episode = r->ck_episode = episode;
    r->done = episode;
    if (csv_keep(r, r->p_log, episode, 1) || csv_keep(r, r->p_timing, episode, 0))
        return 1;
    if (r->n_sched && write_config(r))
        return 1;
    fprintf(stderr, "tinyq " CMD ": resuming %s at episode %ld of %ld\n", r->dir, episode + 1,
            r->episodes);
    return 0;
}

static int fresh_start(run *r)
{
    char err[4400];
    if (tq_dir_make(err, r->dir, sizeof err) != TQ_OK)
        return fail("%s%s", err, "");
    const char *held[] = {r->p_ck, r->p_log, r->p_ring, r->p_model};
    for (int k = 0; k < 4; k++) {
        struct stat sb;
        if (stat(held[k], &sb) == 0)
            return fail("%s already holds a run (%s); continue it with --resume or choose "
                        "another --out",
                        r->dir, held[k]);
    }
    if (write_config(r) || agent_alloc(r, r->cfg.seed) || !ring_open(r, 1))
        return 1;
    return 0;
}

/* ---- the loop --------------------------------------------------------------------------- */

/* model.safetensors in the run's numeric format */
static int save_model_to(run *r, const char *path)
{
    char err[4400];
    const tq_dqn *a = &r->agent;
    int ok = a->cfg.numeric == TQ_NUMERIC_FX
                 ? model_save_fx(path, a->fx.online, &a->fx.online_scales,
                                 a->cfg.action_repeat, err, sizeof err)
                 : model_save(path, a->online, a->cfg.action_repeat, err, sizeof err);
    return ok ? 0 : fail("%s%s", err, "");
}

static int save_model(run *r) { return save_model_to(r, r->p_model); }

/* --keep-models: DIR/model-E.safetensors, the model at the end of episode E */
static int keep_model(run *r, long ep)
{
    char name[64], path[4200];
    snprintf(name, sizeof name, "model-%ld.safetensors", ep);
    path_in(path, sizeof path, r->dir, name);
    return save_model_to(r, path);
}

static int train_loop(run *r)
{
    int tty = isatty(STDOUT_FILENO);
    tq_dqn *a = &r->agent;
    uint64_t env0 = a->env_steps, grad0 = a->grad_steps;
    long start_done = r->done;
    r->t_start = tq_cli_now_s();
    double last_print = 0;
    while (r->done < r->episodes) {
        long ep = r->done + 1;
        double t_ep = tq_cli_now_s();
        uint64_t env_ep = a->env_steps;
        tq_status st = tq_dqn_set_lr(a, train_cfg_lr_at(&r->cfg, ep));
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq " CMD ": episode %ld: learning rate %g out of range\n", ep,
                    (double)train_cfg_lr_at(&r->cfg, ep));
            return 1;
        }
        st = tq_dqn_set_eps_end(a, train_cfg_eps_end_at(&r->cfg, ep));
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq " CMD ": episode %ld: epsilon_end %g out of range\n", ep,
                    (double)train_cfg_eps_end_at(&r->cfg, ep));
            return 1;
        }
        if (tq_dqn_set_early_end_terminal(a, train_cfg_eet_at(&r->cfg, ep)) != TQ_OK) {
            fprintf(stderr, "tinyq " CMD ": episode %ld: early_end_terminal_from with numeric "
                            "fx\n", ep);
            return 1;
        }
        st = tq_dqn_episode_begin(a, &r->tenv, r->cfg.seed + (uint64_t)ep - 1, 1);
        if (st != TQ_OK) {
            const char *detail = tq_racing_error(r->env);
            fprintf(stderr, "tinyq " CMD ": episode %ld: reset: %s%s%s\n", ep,
                    tq_status_str(st), detail[0] ? ": " : "", detail);
            return 1;
        }
        double ret = 0, loss_sum = 0;
        long learned = 0, step = 0;
        tq_dqn_step_info info;
        do {
            step++;
            st = tq_dqn_episode_step(&info, a, &r->tenv);
            if (st == TQ_ERR_RANGE) {
                (void)ck_flush(r); /* the last finished episode's checkpoint is good */
                fprintf(stderr,
                        "tinyq " CMD ": non-finite loss, gradient or weight at episode %ld, step "
                        "%ld (agent step %llu): training stopped; the last good checkpoint "
                        "(episode %ld) is kept in %s\n",
                        ep, step, (unsigned long long)a->agent_steps, r->disk_episode, r->p_ck);
                return 1;
            }
            if (st != TQ_OK) {
                const char *detail = tq_racing_error(r->env);
                fprintf(stderr, "tinyq " CMD ": episode %ld, step %ld: %s%s%s\n", ep, step,
                        tq_status_str(st), detail[0] ? ": " : "", detail);
                return 1;
            }
            ret += info.reward;
            if (info.learned) {
                loss_sum += (double)info.loss;
                learned++;
            }
            if (tty && tq_cli_now_s() - last_print > 1.0) {
                last_print = tq_cli_now_s();
                printf("\repisode %ld/%ld step %ld return %.1f eps %.3f\033[K", ep, r->episodes,
                       step, ret, (double)tq_dqn_epsilon(a));
                fflush(stdout);
            }
            if (stop_signal) {
                if (tty)
                    printf("\n");
                int e = ck_flush(r);
                const char *sig = stop_signal == SIGINT ? "SIGINT" : "SIGTERM";
                if (r->disk_episode == 0)
                    fprintf(stderr,
                            "tinyq " CMD ": stopped by %s during episode %ld, before any "
                            "episode finished: no checkpoint; start the run again\n",
                            sig, ep);
                else
                    fprintf(stderr,
                            "tinyq " CMD ": stopped by %s during episode %ld; %s holds episode "
                            "%ld; resume with: tinyq train --resume %s --episodes %ld\n",
                            sig, ep, r->p_ck, r->disk_episode, r->dir, r->episodes);
                return e;
            }
        } while (!info.done);
        if (!tq_dqn_weights_finite(a)) {
            fprintf(stderr,
                    "tinyq " CMD ": non-finite weights at the end of episode %ld (step %ld): "
                    "training stopped; the last good checkpoint (episode %ld) is kept in %s\n",
                    ep, step, r->disk_episode, r->p_ck);
            return 1;
        }
        long length = (long)(a->env_steps - env_ep);
        double mean_loss = learned ? loss_sum / (double)learned : 0.0;
        fprintf(r->log, "%ld,%llu,%.6f,%ld,%zu,%.6f,%.9g\n", ep,
                (unsigned long long)a->env_steps, ret, length, tq_racing_tiles_visited(r->env),
                (double)tq_dqn_epsilon(a), mean_loss);
        double t = tq_cli_now_s(), elapsed = t - r->t_start;
        double env_rate = (double)(a->env_steps - env0) / (elapsed > 0 ? elapsed : 1);
        double grad_rate = (double)(a->grad_steps - grad0) / (elapsed > 0 ? elapsed : 1);
        fprintf(r->timing, "%ld,%.3f,%.3f,%.1f,%.2f\n", ep, elapsed, t - t_ep, env_rate,
                grad_rate);
        if (fflush(r->log) || fflush(r->timing) || ferror(r->log))
            return fail("writing %s: %s", r->p_log, strerror(errno));
        r->returns[r->n_returns++ % 50] = ret;
        r->done = ep;
        long na = r->n_returns < 50 ? r->n_returns : 50;
        double avg = 0;
        for (long k = 0; k < na; k++)
            avg += r->returns[k];
        avg /= (double)na;
        char el[32], eta[32];
        fmt_time(el, sizeof el, elapsed);
        fmt_time(eta, sizeof eta,
                 (double)(r->episodes - ep) * elapsed / (double)(ep - start_done));
        printf("%sepisode %ld/%ld return %.1f avg50 %.1f eps %.3f loss %.4g env_steps/s %.0f "
               "grad_steps/s %.1f elapsed %s eta %s%s",
               tty ? "\r" : "", ep, r->episodes, ret, avg, (double)tq_dqn_epsilon(a), mean_loss,
               env_rate, grad_rate, el, eta, tty ? "\033[K" : "\n");
        fflush(stdout);
        if (ck_make(r, ep))
            return 1;
        if (ep % r->cfg.checkpoint_every == 0 || ep == r->episodes)
            if (ck_flush(r))
                return 1;
        if ((ep % r->cfg.model_every == 0 || ep == r->episodes) && save_model(r))
            return 1;
        if (r->keep_every > 0 && ep % r->keep_every == 0 && keep_model(r, ep))
            return 1;
    }
    /* nothing left to train: a run killed after its last checkpoint but before the model
     * write gets its model now (the checkpoint's weights are the final ones) */
    if (start_done == r->episodes && save_model(r))
        return 1;
    if (tty)
        printf("\n");
    return 0;
}

/* ---- options ---------------------------------------------------------------------------- */

int tq_cmd_train(int argc, char **argv)
{
    size_t nk = train_cfg_n_keys();
    enum { O_EPISODES = 1000, O_OUT, O_CONFIG, O_RESUME, O_THREADS, O_KEEP, O_HELP };
    struct option *opts = calloc(2 * nk + 8, sizeof *opts);
    char **dashed = calloc(nk, sizeof *dashed);
    kv *pairs = calloc((size_t)argc + 1, sizeof *pairs);
    if (!opts || !dashed || !pairs)
        return fail("%s%s", "out of memory", "");
    size_t no = 0;
    for (size_t k = 0; k < nk; k++) {
        opts[no++] = (struct option){train_cfg_key(k), required_argument, 0, (int)k};
        dashed[k] = strdup(train_cfg_key(k));
        for (char *c = dashed[k]; c && *c; c++)
            if (*c == '_')
                *c = '-';
        if (dashed[k] && strcmp(dashed[k], train_cfg_key(k)) != 0)
            opts[no++] = (struct option){dashed[k], required_argument, 0, (int)k};
    }
    opts[no++] = (struct option){"episodes", required_argument, 0, O_EPISODES};
    opts[no++] = (struct option){"out", required_argument, 0, O_OUT};
    opts[no++] = (struct option){"config", required_argument, 0, O_CONFIG};
    opts[no++] = (struct option){"resume", required_argument, 0, O_RESUME};
    opts[no++] = (struct option){"threads", required_argument, 0, O_THREADS};
    opts[no++] = (struct option){"keep-models", required_argument, 0, O_KEEP};
    opts[no++] = (struct option){"help", no_argument, 0, O_HELP};
    opts[no] = (struct option){0, 0, 0, 0};

    int rc = 2, c;
    size_t npairs = 0;
    const char *out = NULL, *config = NULL, *resume_dir = NULL;
    long episodes = -1, threads = 1, keep_every = 0;
    tq_pool *pool = NULL;
    tq_exec ex;
    run r;
    memset(&r, 0, sizeof r);
    r.ring_fd = -1;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        if (c >= 0 && (size_t)c < nk) {
            pairs[npairs++] = (kv){train_cfg_key((size_t)c), optarg};
            continue;
        }
        switch (c) {
        case O_EPISODES:
            if (!tq_cli_parse_long(CMD, "--episodes", optarg, 1, 1000000000L, &episodes))
                goto done;
            break;
        case O_OUT: out = optarg; break;
        case O_CONFIG: config = optarg; break;
        case O_RESUME: resume_dir = optarg; break;
        case O_THREADS:
            if (!tq_cli_parse_long(CMD, "--threads", optarg, 1, TQ_MAX_THREADS, &threads))
                goto done;
            break;
        case O_KEEP:
            if (!tq_cli_parse_long(CMD, "--keep-models", optarg, 1, 1000000000L, &keep_every))
                goto done;
            break;
        case O_HELP:
            train_usage(stdout);
            rc = 0;
            goto done;
        default:
            train_usage(stderr);
            goto done;
        }
    }
    if (optind != argc) {
        fprintf(stderr, "tinyq " CMD ": unexpected argument '%s'\n", argv[optind]);
        goto done;
    }
    if (episodes < 0) {
        fprintf(stderr, "tinyq " CMD ": --episodes N is required\n");
        goto done;
    }
    /* a bad TQ_ISA is refused before the run's folder is touched */
    if (tq_exec_init(&ex, TQ_KERNELS_FAST, 1, NULL, NULL) != TQ_OK || !tq_exec_isa_env(&ex, CMD))
        goto done;
    r.want_numeric = -1;
    if (resume_dir && npairs == 1 && !config && strcmp(pairs[0].key, "numeric") == 0) {
        /* --numeric with --resume: only checked against the checkpoint */
        if (strcmp(pairs[0].value, "f32") == 0 || strcmp(pairs[0].value, "fx") == 0) {
            r.want_numeric = strcmp(pairs[0].value, "fx") == 0;
            npairs = 0;
        } else {
            fprintf(stderr, "tinyq " CMD ": --numeric: invalid value '%s' (expected f32 or fx)\n",
                    pairs[0].value);
            goto done;
        }
    }
    if (resume_dir) {
        size_t bad = 0;
        while (bad < npairs && train_cfg_key_resumable(pairs[bad].key))
            bad++;
        if (config || bad < npairs) {
            fprintf(stderr, "tinyq " CMD ": --%s: a resumed run takes its config from its "
                            "checkpoint; give only --resume DIR and --episodes N (and the "
                            "schedules: --lr_decay_from, --lr_decay_to, --lr_decay_episodes, "
                            "--epsilon_late_from, --epsilon_late_to, "
                            "--epsilon_late_episodes, --early_end_terminal_from)\n",
                    config ? "config" : pairs[bad].key);
            goto done;
        }
        r.sched = pairs;
        r.n_sched = npairs;
        if (out && strcmp(out, resume_dir) != 0) {
            fprintf(stderr, "tinyq " CMD ": --out %s differs from --resume %s\n", out,
                    resume_dir);
            goto done;
        }
        r.dir = resume_dir;
    } else {
        if (!out) {
            fprintf(stderr, "tinyq " CMD ": --out DIR (or --resume DIR) is required\n");
            goto done;
        }
        r.dir = out;
        r.cfg = train_cfg_default();
        char err[4400];
        if (config && !train_cfg_read_file(&r.cfg, config, err, sizeof err)) {
            fprintf(stderr, "tinyq " CMD ": %s\n", err);
            goto done;
        }
        for (size_t k = 0; k < npairs; k++)
            if (!train_cfg_set(&r.cfg, pairs[k].key, pairs[k].value, err, sizeof err)) {
                fprintf(stderr, "tinyq " CMD ": --%s\n", err + 0);
                goto done;
            }
        if (!train_cfg_check(&r.cfg, err, sizeof err)) {
            fprintf(stderr, "tinyq " CMD ": %s\n", err);
            goto done;
        }
        if (r.cfg.dqn.numeric == TQ_NUMERIC_FX && threads > 1) {
            fprintf(stderr, "tinyq " CMD ": --threads %ld: numeric = fx runs serial integer "
                            "kernels (use --threads 1)\n", threads);
            goto done;
        }
        if (r.cfg.kernels == TQ_KERNELS_REF && threads > 1) {
            fprintf(stderr, "tinyq " CMD ": --threads %ld needs --kernels fast (the reference "
                            "kernels are serial)\n", threads);
            goto done;
        }
    }
    r.episodes = episodes;
    r.keep_every = keep_every;
    path_in(r.p_log, sizeof r.p_log, r.dir, "log.csv");
    path_in(r.p_timing, sizeof r.p_timing, r.dir, "timing.csv");
    path_in(r.p_ck, sizeof r.p_ck, r.dir, "checkpoint");
    path_in(r.p_ring, sizeof r.p_ring, r.dir, "replay.bin");
    path_in(r.p_model, sizeof r.p_model, r.dir, "model.safetensors");
    path_in(r.p_cfg, sizeof r.p_cfg, r.dir, "config.txt");
    rc = 1;
    if (resume_dir ? resume(&r) : fresh_start(&r))
        goto done;
    if (!env_make(&r) || !tq_exec_make(&ex, &pool, CMD, r.cfg.kernels, threads))
        goto done;
    tq_dqn_set_exec(&r.agent, &ex);
    r.log = open_append(r.p_log, "episode,env_steps,return,length,tiles,epsilon,mean_loss");
    r.timing = open_append(r.p_timing, "episode,elapsed_s,episode_s,env_steps_per_s,"
                                       "grad_steps_per_s");
    if (!r.log || !r.timing)
        goto done;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    rc = train_loop(&r);
    if (rc == 0 && !stop_signal)
        fprintf(stderr, "tinyq " CMD ": %ld episodes done; wrote %s and %s\n", r.done, r.p_log,
                r.p_model);
    if (rc == 0 && r.agent.fx_reward_clamped)
        fprintf(stderr, "tinyq " CMD ": warning: %llu rewards were outside the int16 range of "
                        "fx_reward_frac = %d and saturated\n",
                (unsigned long long)r.agent.fx_reward_clamped, -r.cfg.dqn.fx_reward_exp);
done:
    if (r.log && fclose(r.log) != 0 && rc == 0)
        rc = fail("closing %s: %s", r.p_log, strerror(errno));
    if (r.timing)
        fclose(r.timing);
    if (r.ring_fd >= 0)
        close(r.ring_fd);
    tq_racing_destroy(r.env);
    tq_pool_destroy(pool);
    free(r.mem);
    free(r.ck);
    for (size_t k = 0; k < nk; k++)
        free(dashed[k]);
    free(dashed);
    free(opts);
    free(pairs);
    return rc;
}
