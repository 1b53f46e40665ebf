/* tinyq program — the configuration of `tinyq train`: every key of the key = value config
 * file is also a command-line option (--key value), and a config can be written back as text
 * (kept in the checkpoint, so a resumed run reads exactly the same values). */
#ifndef TINYQ_TRAIN_CFG_H
#define TINYQ_TRAIN_CFG_H

#include <stddef.h>
#include <stdio.h>

#include "tinyq/dqn.h"

typedef struct train_cfg {
    tq_dqn_config dqn;
    unsigned long long seed; /* agent RNG seed; training episode e (from 1) runs on track seed
                                seed + e - 1 */
    long max_episode_steps;  /* environment frames before a truncation, 0..100000000 (0 none) */
    int renderer;            /* 0 soft, 1 osmesa */
    int kernels;             /* TQ_KERNELS_REF (0) or TQ_KERNELS_FAST (1, default) */
    long model_every;        /* episodes between model.safetensors writes, >= 1 */
    long checkpoint_every;   /* episodes between checkpoints, >= 1 */
    long lr_decay_from;      /* first episode of the learning-rate decay, 0 (off) or >= 1 */
    float lr_decay_to;       /* learning rate at the decay's end, > 0 when lr_decay_from is */
    long lr_decay_episodes;  /* episodes of the linear decay from lr to lr_decay_to, >= 1 */
    long eps_late_from;      /* first episode of the late epsilon phase, 0 (off) or >= 1 */
    float eps_late_to;       /* epsilon_end at the late phase's end, in [0, 1] */
    long eps_late_episodes;  /* episodes of the linear change epsilon_end -> eps_late_to, >= 1 */
    int eps_late_to_set;     /* epsilon_late_to was given (it needs epsilon_late_from) */
    long eet_from;           /* first episode whose early ends are terminations
                                (early_end_terminal), 0 (never) or >= 1 */
    int fx_key_set;          /* fx_reward_frac was given (refused unless numeric = fx) */
    int kernels_set;         /* kernels was given */
} train_cfg;

/* Defaults: the paper's agent (tq_dqn_default_config), seed 0, 1000 steps, soft renderer,
 * fast kernels, model every 10 episodes, checkpoint every episode, no learning-rate decay. */
train_cfg train_cfg_default(void);

/* Number of keys, and key k's name / one-line help (unit and range). */
size_t train_cfg_n_keys(void);
const char *train_cfg_key(size_t k);
const char *train_cfg_help(size_t k);

/* Sets key = value. Returns 1 on success; 0 with a message in err ("unknown key 'x'",
 * "invalid value for lr: 'abc' (expected a number)") otherwise. */
int train_cfg_set(train_cfg *c, const char *key, const char *value, char *err, size_t errcap);

/* Range checks of the whole config; 0 with a message naming the key otherwise. */
int train_cfg_check(const train_cfg *c, char *err, size_t errcap);

/* Reads a key = value file (libinih: '#' and ';' comments, no sections). 0 with a message
 * naming the file and line otherwise (unreadable file, unknown key, bad value, a section, a
 * NUL byte, a file over 1 MiB). */
int train_cfg_read_file(train_cfg *c, const char *path, char *err, size_t errcap);

/* Parses key = value text (as written by train_cfg_write) from memory. */
int train_cfg_read_text(train_cfg *c, const char *text, size_t len, char *err, size_t errcap);

/* Reads the caller blob of tinyq train's checkpoints: "episode E\n" (E >= 1, decimal) then
 * the config as key = value text, over the defaults, range-checked (train_cfg_check). 0 with a
 * message otherwise ("no episode number in the checkpoint", or the config's problem). */
int train_cfg_read_blob(train_cfg *c, long *episode, const char *blob, size_t len, char *err,
                        size_t errcap);

/* Adam's learning rate in episode e (from 1): lr before lr_decay_from (or when it is 0), then
 * linear to lr_decay_to over lr_decay_episodes episodes (episode lr_decay_from already one
 * step down; 1: a step), lr_decay_to after. */
float train_cfg_lr_at(const train_cfg *c, long episode);

/* epsilon_end in episode e (from 1), the late exploration phase: epsilon_end before
 * epsilon_late_from (or when it is 0), then linear to epsilon_late_to over
 * epsilon_late_episodes episodes in the same way as the learning rate's decay. */
float train_cfg_eps_end_at(const train_cfg *c, long episode);

/* cfg.dqn.early_end_terminal in episode e (from 1): 1 from early_end_terminal_from on (when it
 * is not 0), 0 before. */
int train_cfg_eet_at(const train_cfg *c, long episode);

/* The keys a resumed run may change (the learning-rate schedule, the late epsilon phase and
 * early_end_terminal_from): 1 for such a key's name. */
int train_cfg_key_resumable(const char *key);

/* Writes every key as "key = value\n", floats so that they read back exactly. */
void train_cfg_write(FILE *f, const train_cfg *c);

#endif /* TINYQ_TRAIN_CFG_H */
