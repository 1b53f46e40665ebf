/* tinyq program — `tinyq train`'s configuration keys (train_cfg.h). The file parser is
 * libinih's (Debian libinih-dev). */
#include "train_cfg.h"

#include <errno.h>
#include <ini.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* K_CHOICE: an int 0 or 1 written as one of two names */
/* K_FRAC: an int stored negated (fractional bits 0..max written, exponent -bits kept) */
typedef enum ktype { K_F32, K_U32, K_INT, K_U64, K_LONG, K_LOSS, K_CHOICE, K_FRAC } ktype;

typedef struct key {
    const char *name;
    ktype type;
    size_t off;
    double min, max; /* integer keys */
    const char *help;
} key;

#define D(f) (offsetof(train_cfg, dqn) + offsetof(tq_dqn_config, f))
#define T(f) offsetof(train_cfg, f)
#define U31 2147483648.0

static const key keys[] = {
    {"seed", K_U64, T(seed), 0, 0, "agent RNG seed; episode e runs on track seed + e - 1"},
    {"lr", K_F32, D(adam.lr), 0, 0, "Adam learning rate, > 0 (paper 1e-4)"},
    {"adam_beta1", K_F32, D(adam.beta1), 0, 0, "Adam first-moment decay, in [0, 1)"},
    {"adam_beta2", K_F32, D(adam.beta2), 0, 0, "Adam second-moment decay, in [0, 1)"},
    {"adam_eps", K_F32, D(adam.eps), 0, 0, "Adam epsilon, > 0"},
    {"gamma", K_F32, D(gamma), 0, 0, "discount, in [0, 1] (paper 0.99)"},
    {"epsilon_start", K_F32, D(eps_start), 0, 0, "exploration at step 0, in [0, 1]"},
    {"epsilon_end", K_F32, D(eps_end), 0, 0, "exploration after the decay, in [0, 1]"},
    {"epsilon_decay_steps", K_U32, D(eps_decay_steps), 0, U31,
     "agent steps of the linear epsilon decay, 0..2^31"},
    {"batch_size", K_INT, D(batch), 1, TQ_MAX_BATCH, "minibatch, 1..TQ_MAX_BATCH (32)"},
    {"replay_capacity", K_U32, D(replay_capacity), TQ_REPLAY_MIN_CAPACITY, U31,
     "replay entries (frames), 8..2^31 (7063 bytes each)"},
    {"target_sync", K_U32, D(target_sync), 1, U31, "agent steps between target copies, >= 1"},
    {"train_freq", K_U32, D(train_freq), 1, U31, "agent steps per gradient step, >= 1"},
    {"learning_starts", K_U32, D(learning_starts), 0, U31,
     "agent steps before learning (at least batch_size), 0..2^31"},
    {"loss", K_LOSS, D(loss), 0, 0, "mse or huber"},
    {"huber_delta", K_F32, D(huber_delta), 0, 0, "Huber threshold, > 0"},
    {"grad_clip", K_F32, D(grad_clip), 0, 0, "global gradient-norm clip, >= 0 (0 off)"},
    {"double_dqn", K_INT, D(double_dqn), 0, 1, "1: double DQN target, 0: eq. 8"},
    {"action_repeat", K_INT, D(action_repeat), 1, 64, "frames per action, 1..64"},
    {"n_step", K_INT, D(n_step), 1, TQ_REPLAY_MAX_NSTEP,
     "agent steps summed in each TD target's return before it bootstraps, 1..16 (1: one-step "
     "targets, the paper's; numeric f32 only)"},
    {"no_reward_steps", K_U32, D(no_reward_steps), 0, U31,
     "early end after this many agent steps without positive reward (0 off)"},
    {"early_end_terminal_from", K_LONG, T(eet_from), 0, 1e9,
     "first episode whose early ends are terminations (TD targets do not bootstrap; "
     "before: truncations); 0 never; numeric f32 only; a resumed run may set it after its "
     "checkpoint"},
    {"max_episode_steps", K_LONG, T(max_episode_steps), 0, 100000000,
     "frames before truncation, 0..1e8 (0 none; Gymnasium 1000)"},
    {"renderer", K_CHOICE, T(renderer), 0, 0, "observation renderer: soft or osmesa"},
    {"kernels", K_CHOICE, T(kernels), 0, 0,
     "network kernels: ref (portable, as the firmware) or fast (FMA for this CPU; with "
     "numeric = fx the AVX2 integer kernels, the same bits as ref)"},
    {"numeric", K_CHOICE, D(numeric), 0, 0,
     "network numerics: f32 (float32) or fx (fixed point, integer only: act, learn, sync)"},
    {"fx_reward_frac", K_FRAC, D(fx_reward_exp), 0, 14,
     "numeric fx only: fractional bits of the int16 rewards, 0..14 (default 8: unit 1/256, "
     "range +-128)"},
    {"model_every", K_LONG, T(model_every), 1, 1e9, "episodes between model writes, >= 1"},
    {"checkpoint_every", K_LONG, T(checkpoint_every), 1, 1e9,
     "episodes between checkpoints, >= 1"},
    {"lr_decay_from", K_LONG, T(lr_decay_from), 0, 1e9,
     "first episode of a linear learning-rate decay from lr to lr_decay_to (0 off; a resumed "
     "run may set it after its checkpoint)"},
    {"lr_decay_to", K_F32, T(lr_decay_to), 0, 0,
     "learning rate at the decay's end, > 0 (with lr_decay_from)"},
    {"lr_decay_episodes", K_LONG, T(lr_decay_episodes), 1, 1e9,
     "episodes of the decay, >= 1 (1: a step to lr_decay_to)"},
    {"epsilon_late_from", K_LONG, T(eps_late_from), 0, 1e9,
     "first episode of a late exploration phase: epsilon_end moves linearly to "
     "epsilon_late_to (0 off; a resumed run may set it after its checkpoint)"},
    {"epsilon_late_to", K_F32, T(eps_late_to), 0, 0,
     "epsilon_end at the late phase's end, in [0, 1] (with epsilon_late_from)"},
    {"epsilon_late_episodes", K_LONG, T(eps_late_episodes), 1, 1e9,
     "episodes of the late phase's change, >= 1 (1: a step to epsilon_late_to)"},
};
#define N_KEYS (sizeof keys / sizeof keys[0])

/* the names of a K_CHOICE key's values 0 and 1 */
static const char *const *choice_names(const key *k)
{
    static const char *const renderer[2] = {"soft", "osmesa"}, *const kernels[2] = {"ref", "fast"},
                             *const numeric[2] = {"f32", "fx"};
    return strcmp(k->name, "renderer") == 0  ? renderer
           : strcmp(k->name, "numeric") == 0 ? numeric
                                             : kernels;
}

train_cfg train_cfg_default(void)
{
    train_cfg c;
    memset(&c, 0, sizeof c);
    c.dqn = tq_dqn_default_config();
    c.seed = 0;
    c.max_episode_steps = 1000;
    c.renderer = 0;
    c.kernels = 1;
    c.model_every = 10;
    c.checkpoint_every = 1;
    c.lr_decay_from = 0;
    c.lr_decay_to = 0.0f;
    c.lr_decay_episodes = 1;
    c.eps_late_from = 0;
    c.eps_late_to = 0.0f;
    c.eps_late_episodes = 1;
    c.eet_from = 0;
    return c;
}

/* a per-episode schedule: v0 before episode `from` (or with from 0), then linear to v1 over n
 * episodes (episode `from` already one step along), v1 after */
static float sched_at(float v0, long from, float v1, long n, long episode)
{
    if (from <= 0 || episode < from)
        return v0;
    long k = episode - from + 1; /* steps taken */
    if (k >= n)
        return v1;
    return (float)((double)v0 + ((double)v1 - (double)v0) * (double)k / (double)n);
}

float train_cfg_lr_at(const train_cfg *c, long episode)
{
    return sched_at(c->dqn.adam.lr, c->lr_decay_from, c->lr_decay_to, c->lr_decay_episodes,
                    episode);
}

float train_cfg_eps_end_at(const train_cfg *c, long episode)
{
    return sched_at(c->dqn.eps_end, c->eps_late_from, c->eps_late_to, c->eps_late_episodes,
                    episode);
}

int train_cfg_eet_at(const train_cfg *c, long episode)
{
    return c->eet_from > 0 && episode >= c->eet_from;
}

int train_cfg_key_resumable(const char *name)
{
    return strncmp(name, "lr_decay_", 9) == 0 || strncmp(name, "epsilon_late_", 13) == 0 ||
           strcmp(name, "early_end_terminal_from") == 0;
}

size_t train_cfg_n_keys(void) { return N_KEYS; }
const char *train_cfg_key(size_t k) { return k < N_KEYS ? keys[k].name : NULL; }
const char *train_cfg_help(size_t k) { return k < N_KEYS ? keys[k].help : NULL; }

static int parse_int(const char *s, double min, double max, long long *out)
{
    if (*s < '0' || *s > '9') /* no sign, no space */
        return 0;
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || *end || (double)v < min || (double)v > max)
        return 0;
    *out = (long long)v;
    return 1;
}

int train_cfg_set(train_cfg *c, const char *name, const char *value, char *err, size_t errcap)
{
    const key *k = NULL;
    for (size_t i = 0; i < N_KEYS; i++)
        if (strcmp(keys[i].name, name) == 0)
            k = &keys[i];
    if (!k) {
        snprintf(err, errcap, "unknown key '%s'", name);
        return 0;
    }
    char *p = (char *)c + k->off;
    long long iv = 0;
    if (strcmp(name, "fx_reward_frac") == 0)
        c->fx_key_set = 1;
    if (strcmp(name, "kernels") == 0)
        c->kernels_set = 1;
    if (strcmp(name, "epsilon_late_to") == 0)
        c->eps_late_to_set = 1;
    switch (k->type) {
    case K_F32: {
        char *end;
        errno = 0;
        double v = strtod(value, &end);
        if (*value == '\0' || *value == ' ' || errno || *end || !isfinite(v) ||
            !isfinite((float)v)) {
            snprintf(err, errcap, "invalid value for %s: '%s' (expected a number; %s)", name,
                     value, k->help);
            return 0;
        }
        *(float *)(void *)p = (float)v;
        return 1;
    }
    case K_U64: {
        char *end;
        errno = 0;
        if (*value < '0' || *value > '9')
            goto bad_int;
        unsigned long long v = strtoull(value, &end, 10);
        if (errno || *end)
            goto bad_int;
        *(unsigned long long *)(void *)p = v;
        return 1;
    }
    case K_U32:
    case K_INT:
    case K_LONG:
    case K_FRAC:
        if (k->type == K_U64 || !parse_int(value, k->min, k->max, &iv))
            goto bad_int;
        if (k->type == K_FRAC)
            *(int *)(void *)p = -(int)iv;
        else if (k->type == K_U32)
            *(uint32_t *)(void *)p = (uint32_t)iv;
        else if (k->type == K_INT)
            *(int *)(void *)p = (int)iv;
        else
            *(long *)(void *)p = (long)iv;
        return 1;
    case K_LOSS:
        if (strcmp(value, "mse") == 0)
            *(tq_loss_kind *)(void *)p = TQ_LOSS_MSE;
        else if (strcmp(value, "huber") == 0)
            *(tq_loss_kind *)(void *)p = TQ_LOSS_HUBER;
        else {
            snprintf(err, errcap, "invalid value for %s: '%s' (expected mse or huber)", name,
                     value);
            return 0;
        }
        return 1;
    case K_CHOICE:
        for (int v = 0; v < 2; v++)
            if (strcmp(value, choice_names(k)[v]) == 0) {
                *(int *)(void *)p = v;
                return 1;
            }
        snprintf(err, errcap, "invalid value for %s: '%s' (expected %s or %s)", name, value,
                 choice_names(k)[0], choice_names(k)[1]);
        return 0;
    }
bad_int:
    snprintf(err, errcap, "invalid value for %s: '%s' (expected an integer; %s)", name, value,
             k->help);
    return 0;
}

int train_cfg_check(const train_cfg *c, char *err, size_t errcap)
{
    const char *field = NULL;
    if (c->fx_key_set && c->dqn.numeric != TQ_NUMERIC_FX) {
        snprintf(err, errcap, "fx_reward_frac applies only to numeric = fx (this run is numeric "
                              "= f32)");
        return 0;
    }
    if (c->lr_decay_from > 0 && !(c->lr_decay_to > 0.0f && isfinite(c->lr_decay_to))) {
        snprintf(err, errcap, "lr_decay_to must be > 0 with lr_decay_from = %ld",
                 c->lr_decay_from);
        return 0;
    }
    if (c->lr_decay_from == 0 && c->lr_decay_to != 0.0f) {
        snprintf(err, errcap, "lr_decay_to applies only with lr_decay_from (the first episode "
                              "of the decay)");
        return 0;
    }
    if (c->eps_late_from > 0 && !c->eps_late_to_set) {
        snprintf(err, errcap, "epsilon_late_from = %ld needs epsilon_late_to (the exploration "
                              "the late phase ends at)", c->eps_late_from);
        return 0;
    }
    if (c->eps_late_from == 0 && c->eps_late_to_set) {
        snprintf(err, errcap, "epsilon_late_to applies only with epsilon_late_from (the first "
                              "episode of the late phase)");
        return 0;
    }
    if (!(c->eps_late_to >= 0.0f && c->eps_late_to <= 1.0f)) {
        snprintf(err, errcap, "epsilon_late_to out of range (in [0, 1])");
        return 0;
    }
    if (c->eet_from > 0 && c->dqn.numeric == TQ_NUMERIC_FX) {
        snprintf(err, errcap, "early_end_terminal_from = %ld applies only to numeric = f32 (the "
                              "fixed-point checkpoint has no place for it)", c->eet_from);
        return 0;
    }
    if (c->dqn.n_step != 1 && c->dqn.numeric == TQ_NUMERIC_FX) {
        snprintf(err, errcap, "n_step = %d applies only to numeric = f32 (the fixed-point "
                              "learner has one-step targets)", c->dqn.n_step);
        return 0;
    }
    if (tq_dqn_config_check(&c->dqn, &field) == TQ_OK) {
        /* numeric fx: every rate of the schedule must be representable */
        train_cfg t = *c;
        t.dqn.adam.lr = c->lr_decay_to;
        if (c->lr_decay_from > 0 && tq_dqn_config_check(&t.dqn, &field) != TQ_OK) {
            snprintf(err, errcap, "lr_decay_to out of range (%s)", "> 0; numeric fx: below 1");
            return 0;
        }
        return 1;
    }
    for (size_t i = 0; i < N_KEYS; i++)
        if (strcmp(keys[i].name, field) == 0) {
            snprintf(err, errcap, "%s out of range (%s)", field, keys[i].help);
            return 0;
        }
    snprintf(err, errcap, "%s out of range", field);
    return 0;
}

typedef struct ini_state {
    train_cfg *c;
    const char *path;
    char *err;
    size_t errcap;
    int failed;
} ini_state;

static int on_ini(void *user, const char *section, const char *name, const char *value)
{
    ini_state *s = user;
    if (s->failed)
        return 0;
    char msg[512];
    if (section && section[0]) {
        snprintf(msg, sizeof msg, "sections are not used ('[%s]')", section);
    } else if (train_cfg_set(s->c, name, value ? value : "", msg, sizeof msg)) {
        return 1;
    }
    s->failed = 1;
    /* ini_parse reports the line; keep the reason */
    snprintf(s->err, s->errcap, "%s", msg);
    return 0;
}

static int finish(int rc, ini_state *s, const char *where, char *err, size_t errcap)
{
    if (rc == 0 && !s->failed)
        return 1;
    char reason[600];
    snprintf(reason, sizeof reason, "%s", s->failed ? s->err : "malformed line (expected key = value)");
    if (rc == -1)
        snprintf(err, errcap, "%s: cannot read: %s", where, strerror(errno));
    else if (rc == -2)
        snprintf(err, errcap, "%s: out of memory", where);
    else
        snprintf(err, errcap, "%s:%d: %s", where, rc, reason);
    return 0;
}

/* text (len bytes, no terminating NUL needed) parsed by libinih; where names it in messages */
static int read_text(train_cfg *c, const char *text, size_t len, const char *where, char *err,
                     size_t errcap)
{
    const char *nul = memchr(text, '\0', len);
    if (nul) { /* libinih would stop the line there and read on silently */
        int line = 1;
        for (const char *p = text; p < nul; p++)
            line += *p == '\n';
        snprintf(err, errcap, "%s:%d: NUL byte in the line", where, line);
        return 0;
    }
    /* libinih reads a line INI_MAX_LINE - 1 bytes at a time, its newline included: the rest
     * of a longer one (a long comment included) goes on as a line of its own, misnamed
     * "malformed", taken as a key after an '=', or shifting the numbers of the lines after */
    int line = 1;
    for (size_t i = 0, start = 0; i <= len; i++)
        if (i == len || text[i] == '\n') {
            size_t n = i - start - (i > start && text[i - 1] == '\r');
            if (n > INI_MAX_LINE - 2) {
                snprintf(err, errcap, "%s:%d: line longer than %d characters", where, line,
                         INI_MAX_LINE - 2);
                return 0;
            }
            line++, start = i + 1;
        }
    char *z = malloc(len + 1);
    if (!z) {
        snprintf(err, errcap, "out of memory");
        return 0;
    }
    memcpy(z, text, len);
    z[len] = '\0';
    char reason[600] = "";
    ini_state s = {c, where, reason, sizeof reason, 0};
    int rc = ini_parse_string(z, on_ini, &s);
    free(z);
    return finish(rc, &s, where, err, errcap);
}

#define MAX_CFG_FILE ((size_t)1 << 20)

int train_cfg_read_file(train_cfg *c, const char *path, char *err, size_t errcap)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errcap, "%s: cannot read: %s", path, strerror(errno));
        return 0;
    }
    /* the whole file, then the same parse as a checkpoint's text */
    char *buf = malloc(MAX_CFG_FILE + 1);
    size_t len = buf ? fread(buf, 1, MAX_CFG_FILE + 1, f) : 0;
    int bad = !buf || ferror(f);
    fclose(f);
    if (bad || len > MAX_CFG_FILE) {
        snprintf(err, errcap, "%s: %s", path,
                 !buf ? "out of memory" : bad ? "cannot read" : "larger than 1 MiB");
        free(buf);
        return 0;
    }
    int ok = read_text(c, buf, len, path, err, errcap);
    free(buf);
    return ok;
}

int train_cfg_read_text(train_cfg *c, const char *text, size_t len, char *err, size_t errcap)
{
    return read_text(c, text, len, "checkpoint config", err, errcap);
}

int train_cfg_read_blob(train_cfg *c, long *episode, const char *blob, size_t len, char *err,
                        size_t errcap)
{
    static const char head[] = "episode ";
    const size_t hl = sizeof head - 1;
    const char *nl = len > hl ? memchr(blob, '\n', len) : NULL;
    size_t digits = nl ? (size_t)(nl - blob) - hl : 0;
    char num[24];
    if (!nl || (size_t)(nl - blob) <= hl || memcmp(blob, head, hl) != 0 || digits > 18) {
        snprintf(err, errcap, "no episode number in the checkpoint");
        return 0;
    }
    memcpy(num, blob + hl, digits);
    num[digits] = '\0';
    long long e = 0;
    if (strspn(num, "0123456789") != digits || !parse_int(num, 1, 1e18, &e)) {
        snprintf(err, errcap, "no episode number in the checkpoint");
        return 0;
    }
    *c = train_cfg_default();
    const char *text = nl + 1;
    if (!train_cfg_read_text(c, text, len - (size_t)(text - blob), err, errcap) ||
        !train_cfg_check(c, err, errcap))
        return 0;
    *episode = (long)e;
    return 1;
}

void train_cfg_write(FILE *f, const train_cfg *c)
{
    for (size_t i = 0; i < N_KEYS; i++) {
        const key *k = &keys[i];
        const char *p = (const char *)c + k->off;
        int fx = c->dqn.numeric == TQ_NUMERIC_FX;
        if (!fx && strcmp(k->name, "fx_reward_frac") == 0)
            continue; /* meaningless for this numeric format (train_cfg_check refuses it) */
        if (c->eps_late_from == 0 && strncmp(k->name, "epsilon_late_", 13) == 0)
            continue; /* off: the file stays the one of a run without the phase */
        if (c->dqn.n_step == 1 && strcmp(k->name, "n_step") == 0)
            continue; /* one-step targets: the file of a run before the key existed */
        if (c->eet_from == 0 && strcmp(k->name, "early_end_terminal_from") == 0)
            continue; /* the same */
        fprintf(f, "%s = ", k->name);
        switch (k->type) {
        case K_F32: fprintf(f, "%.9g\n", (double)*(const float *)(const void *)p); break;
        case K_U32: fprintf(f, "%u\n", (unsigned)*(const uint32_t *)(const void *)p); break;
        case K_INT: fprintf(f, "%d\n", *(const int *)(const void *)p); break;
        case K_FRAC: fprintf(f, "%d\n", -*(const int *)(const void *)p); break;
        case K_U64: fprintf(f, "%llu\n", *(const unsigned long long *)(const void *)p); break;
        case K_LONG: fprintf(f, "%ld\n", *(const long *)(const void *)p); break;
        case K_LOSS:
            fprintf(f, "%s\n",
                    *(const tq_loss_kind *)(const void *)p == TQ_LOSS_HUBER ? "huber" : "mse");
            break;
        case K_CHOICE:
            fprintf(f, "%s\n", choice_names(k)[*(const int *)(const void *)p != 0]);
            break;
        }
    }
}
