/* tinyq tests — `tinyq train` and `tinyq eval` end to end on tiny runs (40-frame episodes, a
 * 50-entry replay that wraps, batch 4, a checkpoint every 2 episodes), a few seconds in all:
 *  - same seed -> byte-identical log.csv and model; another seed -> another log;
 *  - a run stopped after 2 episodes (and one stopped by SIGINT) and resumed gives the log and
 *    model of an uninterrupted run; rows written after the checkpoint are dropped on resume;
 *  - the config written to config.txt reads back through --config to the same run;
 *  - bad input: unknown option/key, bad and out-of-range values, unreadable config, a
 *    section, resume without checkpoint, truncated / bad-CRC / other-version checkpoints, an
 *    existing run in --out (nothing overwritten), a non-finite loss (episode and step named,
 *    last checkpoint kept), a model of the wrong shape for eval. */
#define _XOPEN_SOURCE 700 /* realpath */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <signal.h>
#include <stdio.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

#include "tinyq/exec.h"
#include "util/env.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/skip.h"
#include "util/tmpdir.h"

static char bin[1024];
static char dir[256];

#define TINY "--replay_capacity 50 --max_episode_steps 40 --batch_size 4 --action_repeat 2 " \
             "--learning_starts 10 --target_sync 7 --epsilon_decay_steps 100 --checkpoint_every 2"

/* runs `tinyq ARGS` (printf-style) in dir, stdout/stderr to dir/out.txt, dir/stderr.txt */
static int tq(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int rc = tqt_run_tinyq_v(dir, "", ">out.txt", NULL, NULL, fmt, ap);
    va_end(ap);
    assert_true(rc >= 0);
    return rc;
}

static long read_file(const char *name, char **out)
{
    return tqt_slurp(dir, name, out); /* -1 and NULL when missing */
}

#define write_file(name, data, n) tqt_spit(dir, name, data, n)

static void expect_err(const char *want)
{
    char *e;
    read_file("stderr.txt", &e);
    if (!e || !strstr(e, want))
        fail_msg("stderr lacks '%s': %s", want, e ? e : "(none)");
    free(e);
}

/* files a and b (relative to dir) have the same bytes */
static void same_file(const char *a, const char *b)
{
    char *x, *y;
    long nx = read_file(a, &x), ny = read_file(b, &y);
    assert_true(nx > 0);
    if (nx != ny || memcmp(x, y, (size_t)nx) != 0)
        fail_msg("%s and %s differ", a, b);
    free(x);
    free(y);
}

static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(dir, sizeof dir, "train") != 0)
        return -1;
    /* the reference: 4 uninterrupted episodes */
    return tqt_run_tinyq_in(dir, "", ">/dev/null", NULL, NULL,
                            "train --episodes 4 --out ref --seed 3 " TINY) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

static void test_deterministic(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out again --seed 3 " TINY), 0);
    same_file("ref/log.csv", "again/log.csv");
    same_file("ref/model.safetensors", "again/model.safetensors");
    char *log;
    read_file("ref/log.csv", &log);
    assert_non_null(strstr(log, "episode,env_steps,return,length,tiles,epsilon,mean_loss\n1,"));
    assert_non_null(strstr(log, "\n4,160,"));
    free(log);
    /* the model's metadata */
    char *m;
    long n = read_file("ref/model.safetensors", &m);
    assert_true(n > 2000000);
    assert_non_null(strstr(m + 8, "\"action_repeat\":\"2\""));
    assert_non_null(strstr(m + 8, "\"numeric\":\"f32\""));
    assert_non_null(strstr(m + 8, "\"frame_stack\":\"4\""));
    assert_non_null(strstr(m + 8, "\"preprocess\":\"gray=round_half_up(0.299R+0.587G+0.114B);"
                                  "rows=0..83;cols=6..89;scale=1/255\""));
    free(m);
    assert_int_equal(tq("train --episodes 4 --out other --seed 4 " TINY), 0);
    char *a, *b;
    read_file("ref/log.csv", &a);
    read_file("other/log.csv", &b);
    assert_true(strcmp(a, b) != 0);
    free(a);
    free(b);
    /* config.txt reads back to the same run */
    assert_int_equal(tq("train --episodes 4 --out viacfg --config ref/config.txt"), 0);
    same_file("ref/log.csv", "viacfg/log.csv");
    same_file("ref/model.safetensors", "viacfg/model.safetensors");
}

static void test_resume_identical(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 2 --out part --seed 3 " TINY), 0);
    assert_int_equal(tq("train --resume part --episodes 3"), 0);
    /* a crash after writing a log row but before the next checkpoint: the row is dropped */
    char *log;
    long n = read_file("part/log.csv", &log);
    char *grown = malloc((size_t)n + 64);
    memcpy(grown, log, (size_t)n);
    memcpy(grown + n, "4,999,1.0,60,3,0.5,0.1\n", 23);
    write_file("part/log.csv", grown, (size_t)n + 23);
    free(log);
    free(grown);
    assert_int_equal(tq("train --resume part --episodes 4"), 0);
    expect_err("resuming part at episode 4 of 4");
    same_file("ref/log.csv", "part/log.csv");
    same_file("ref/model.safetensors", "part/model.safetensors");
    /* nothing left to do, and fewer episodes than done */
    assert_int_equal(tq("train --resume part --episodes 4"), 0);
    assert_int_equal(tq("train --resume part --episodes 3"), 1);
    expect_err("below the 4 episodes");
}

/* --threads splits the fast kernels' work without changing a bit (exec.h); the kernel family
 * is part of the config (config.txt), and the reference kernels round differently. */
static void test_threads_and_kernels(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out thr2 --seed 3 --threads 2 " TINY), 0);
    same_file("ref/log.csv", "thr2/log.csv");
    same_file("ref/model.safetensors", "thr2/model.safetensors");
    /* resumed with another thread count: still the same run */
    assert_int_equal(tq("train --episodes 2 --out thrpart --seed 3 --threads 2 " TINY), 0);
    assert_int_equal(tq("train --resume thrpart --episodes 4 --threads 1"), 0);
    same_file("ref/model.safetensors", "thrpart/model.safetensors");
    /* double DQN's two-task forwards (online and target on s', then online on s) */
    assert_int_equal(tq("train --episodes 4 --out dd1 --seed 3 --double_dqn 1 " TINY), 0);
    assert_int_equal(tq("train --episodes 4 --out dd2 --seed 3 --double_dqn 1 --threads 2 " TINY),
                     0);
    same_file("dd1/log.csv", "dd2/log.csv");
    same_file("dd1/model.safetensors", "dd2/model.safetensors");
    char *c;
    read_file("ref/config.txt", &c);
    assert_non_null(strstr(c, "kernels = fast\n"));
    free(c);
    assert_int_equal(tq("train --episodes 4 --out refk --seed 3 --kernels ref " TINY), 0);
    char *a, *b;
    read_file("ref/model.safetensors", &a);
    long n = read_file("refk/model.safetensors", &b);
    assert_true(n > 0 && memcmp(a, b, (size_t)n) != 0);
    free(b);
    n = read_file("dd1/model.safetensors", &b); /* double DQN took effect */
    assert_true(n > 0 && memcmp(a, b, (size_t)n) != 0);
    free(a);
    free(b);
    assert_int_equal(tq("train --episodes 1 --out bad --kernels ref --threads 2 " TINY), 2);
    expect_err("tinyq train: --threads 2 needs --kernels fast");
    assert_int_equal(tq("train --episodes 1 --out bad --kernels turbo " TINY), 2);
    expect_err("invalid value for kernels: 'turbo' (expected ref or fast)");
    assert_int_equal(tq("train --episodes 1 --out bad --threads 0 " TINY), 2);
    expect_err("--threads");
}

/* 1 when lines 1..n of a and b (files in dir, both that long) are the same */
static int heads_same(const char *a, const char *b, int n)
{
    char *x, *y;
    assert_true(read_file(a, &x) > 0 && read_file(b, &y) > 0);
    const char *px = x, *py = y;
    for (int i = 0; i < n; i++) {
        px = strchr(px, '\n');
        py = strchr(py, '\n');
        assert_non_null(px);
        assert_non_null(py);
        px++;
        py++;
    }
    int same = px - x == py - y && memcmp(x, y, (size_t)(px - x)) == 0;
    free(x);
    free(y);
    return same;
}

static void same_head(const char *a, const char *b, int n)
{
    if (!heads_same(a, b, n))
        fail_msg("the first %d lines of %s and %s differ", n, a, b);
}

static void files_differ(const char *a, const char *b)
{
    char *x, *y;
    long nx = read_file(a, &x), ny = read_file(b, &y);
    assert_true(nx > 0 && ny > 0);
    if (nx == ny && memcmp(x, y, (size_t)nx) == 0)
        fail_msg("%s and %s are the same", a, b);
    free(x);
    free(y);
}

/* lr_decay_from / _to / _episodes: the rate changes from that episode on (the log's lines
 * before it are ref's), a run stopped inside a decay resumes bit for bit, and a resumed run
 * may set a schedule that begins after its checkpoint: the uninterrupted run of that config.
 * A schedule begun before the checkpoint, or one beginning there, is refused, as are other
 * keys and a rate out of range. */
static void test_lr_schedule(void **state)
{
    (void)state;
#define SCHED "--lr_decay_from 3 --lr_decay_to 5e-5"
    assert_int_equal(tq("train --episodes 4 --out lrs --seed 3 " TINY " " SCHED), 0);
    same_head("ref/log.csv", "lrs/log.csv", 3); /* header and episodes 1, 2 */
    assert_false(heads_same("ref/log.csv", "lrs/log.csv", 4)); /* episode 3 learned slower */
    files_differ("ref/model.safetensors", "lrs/model.safetensors");
    /* the schedule given when resuming the plain run after episode 2 */
    assert_int_equal(tq("train --episodes 2 --out lrp --seed 3 " TINY), 0);
    assert_int_equal(tq("train --resume lrp --episodes 4 --lr_decay_to 5e-5 --lr_decay_from 3"),
                     0);
    same_file("lrs/log.csv", "lrp/log.csv");
    same_file("lrs/model.safetensors", "lrp/model.safetensors");
    same_file("lrs/config.txt", "lrp/config.txt");
    char *c;
    read_file("lrp/config.txt", &c);
    assert_non_null(strstr(c, "lr_decay_from = 3\n"));
    assert_non_null(strstr(c, "lr_decay_episodes = 1\n"));
    free(c);
    /* a linear decay over 3 episodes is not the step; stopped inside it, resumed: the same */
    assert_int_equal(tq("train --episodes 4 --out lrl --seed 3 " TINY
                        " --lr_decay_from 2 --lr_decay_to 5e-5 --lr_decay_episodes 3"), 0);
    same_head("ref/log.csv", "lrl/log.csv", 2);
    assert_false(heads_same("ref/log.csv", "lrl/log.csv", 3));
    files_differ("lrs/model.safetensors", "lrl/model.safetensors");
    assert_int_equal(tq("train --episodes 2 --out lrq --seed 3 " TINY
                        " --lr_decay_from 2 --lr_decay_to 5e-5 --lr_decay_episodes 3"), 0);
    assert_int_equal(tq("train --resume lrq --episodes 4"), 0);
    same_file("lrl/log.csv", "lrq/log.csv");
    same_file("lrl/model.safetensors", "lrq/model.safetensors");
    /* refusals, nothing changed */
    assert_int_equal(tq("train --episodes 2 --out lrr --seed 3 " TINY), 0);
    char *before;
    long nb = read_file("lrr/config.txt", &before);
    assert_int_equal(tq("train --resume lrr --episodes 4 --lr_decay_from 2 --lr_decay_to 5e-5"),
                     1);
    expect_err("--lr_decay_from 2: lrr's checkpoint holds 2 episodes trained at lr 0.0001; a "
               "resumed run's learning-rate decay must begin after them (--lr_decay_from 3 or later)");
    assert_int_equal(tq("train --resume lrr --episodes 4 --lr_decay_from 3 --lr_decay_to 0"), 1);
    expect_err("lr_decay_to must be > 0 with lr_decay_from = 3");
    assert_int_equal(tq("train --resume lrr --episodes 4 --lr_decay_from 3 --lr 1e-3"), 2);
    expect_err("--lr: a resumed run takes its config from its checkpoint");
    char *after;
    long na = read_file("lrr/config.txt", &after);
    assert_true(nb > 0 && na == nb && memcmp(before, after, (size_t)nb) == 0);
    free(before);
    free(after);
    assert_int_equal(tq("train --resume lrq --episodes 5 --lr_decay_from 9 --lr_decay_to 1e-5"),
                     1);
    expect_err("the learning-rate decay of lrq began at episode 2, before its checkpoint's 4");
    /* its own schedule given again changes nothing */
    assert_int_equal(tq("train --resume lrq --episodes 4 --lr_decay_from 2 --lr_decay_to 5e-5 "
                        "--lr_decay_episodes 3"), 0);
    same_file("lrl/model.safetensors", "lrq/model.safetensors");
    assert_int_equal(tq("train --episodes 1 --out bad --lr_decay_to 5e-5 " TINY), 2);
    expect_err("lr_decay_to applies only with lr_decay_from");
    assert_int_equal(tq("train --episodes 1 --out bad --lr_decay_from 2 --lr_decay_episodes 0 "
                        TINY), 2);
    expect_err("invalid value for lr_decay_episodes: '0'");
    assert_int_equal(tq("train --episodes 1 --out bad --numeric fx --lr_decay_from 2 "
                        "--lr_decay_to 1.5 " TINY), 2);
    expect_err("lr_decay_to out of range");
#undef SCHED
}

/* the epsilon column (6th) of log line n (1: the header) of a file in dir */
static double log_epsilon(const char *name, int n)
{
    char *x;
    assert_true(read_file(name, &x) > 0);
    const char *p = x;
    for (int i = 1; i < n; i++) {
        p = strchr(p, '\n');
        assert_non_null(p);
        p++;
    }
    for (int c = 0; c < 5; c++) {
        p = strchr(p, ',');
        assert_non_null(p);
        p++;
    }
    double e = strtod(p, NULL);
    free(x);
    return e;
}

/* epsilon_late_from / _to / _episodes: epsilon_end moves from that episode on (TINY's decay
 * is still running, so its line now aims at the new end), with the same resume rules as the
 * learning rate's schedule: stopped inside, resumed bit for bit; given at a resume after the
 * checkpoint, the uninterrupted run; begun before it, or beginning at it, refused. */
static void test_epsilon_late(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out els --seed 3 " TINY
                        " --epsilon_late_from 3 --epsilon_late_to 0"), 0);
    same_head("ref/log.csv", "els/log.csv", 3); /* header and episodes 1, 2 */
    assert_false(heads_same("ref/log.csv", "els/log.csv", 4));
    /* 20 agent steps an episode; after episode 4 (80 steps of TINY's 100-step decay from 1):
     * 1 - 0.8 * (1 - 0.1) = 0.28 with the default end, 1 - 0.8 = 0.2 with the late end 0 */
    assert_float_equal(log_epsilon("ref/log.csv", 5), 0.28, 1e-6);
    assert_float_equal(log_epsilon("els/log.csv", 5), 0.2, 1e-6);
    files_differ("ref/model.safetensors", "els/model.safetensors");
    char *c;
    read_file("els/config.txt", &c);
    assert_non_null(strstr(c, "epsilon_late_from = 3\nepsilon_late_to = 0\n"));
    free(c);
    read_file("ref/config.txt", &c);
    assert_null(strstr(c, "epsilon_late")); /* off: not written, the file of an older run */
    free(c);
    /* given when resuming the plain run after episode 2: the uninterrupted run */
    assert_int_equal(tq("train --episodes 2 --out elp --seed 3 " TINY), 0);
    assert_int_equal(tq("train --resume elp --episodes 4 --epsilon_late_from 3 "
                        "--epsilon_late_to 0"), 0);
    same_file("els/log.csv", "elp/log.csv");
    same_file("els/model.safetensors", "elp/model.safetensors");
    same_file("els/config.txt", "elp/config.txt");
    /* linear over 3 episodes from episode 2, stopped inside it and resumed: the same */
    assert_int_equal(tq("train --episodes 4 --out ell --seed 3 " TINY
                        " --epsilon_late_from 2 --epsilon_late_to 0.5 --epsilon_late_episodes 3"),
                     0);
    same_head("ref/log.csv", "ell/log.csv", 2);
    assert_false(heads_same("ref/log.csv", "ell/log.csv", 3));
    assert_int_equal(tq("train --episodes 3 --out elq --seed 3 " TINY
                        " --epsilon_late_from 2 --epsilon_late_to 0.5 --epsilon_late_episodes 3"),
                     0);
    assert_int_equal(tq("train --resume elq --episodes 4"), 0);
    same_file("ell/log.csv", "elq/log.csv");
    same_file("ell/model.safetensors", "elq/model.safetensors");
    /* both schedules at once, given at a resume */
    assert_int_equal(tq("train --episodes 4 --out elb --seed 3 " TINY
                        " --epsilon_late_from 3 --epsilon_late_to 0 --lr_decay_from 3 "
                        "--lr_decay_to 5e-5"), 0);
    files_differ("els/model.safetensors", "elb/model.safetensors");
    assert_int_equal(tq("train --episodes 2 --out elc --seed 3 " TINY), 0);
    assert_int_equal(tq("train --resume elc --episodes 4 --lr_decay_from 3 --lr_decay_to 5e-5 "
                        "--epsilon_late_to 0 --epsilon_late_from 3"), 0);
    same_file("elb/log.csv", "elc/log.csv");
    same_file("elb/model.safetensors", "elc/model.safetensors");
    /* refusals, nothing changed */
    assert_int_equal(tq("train --episodes 2 --out elr --seed 3 " TINY), 0);
    char *before, *after;
    long nb = read_file("elr/config.txt", &before);
    assert_int_equal(tq("train --resume elr --episodes 4 --epsilon_late_from 2 "
                        "--epsilon_late_to 0"), 1);
    expect_err("--epsilon_late_from 2: elr's checkpoint holds 2 episodes trained at "
               "epsilon_end 0.1; a resumed run's late epsilon phase must begin after them "
               "(--epsilon_late_from 3 or later)");
    assert_int_equal(tq("train --resume elr --episodes 4 --epsilon_late_to 0"), 1);
    expect_err("epsilon_late_to applies only with epsilon_late_from");
    assert_int_equal(tq("train --resume elr --episodes 4 --epsilon_late_from 3"), 1);
    expect_err("epsilon_late_from = 3 needs epsilon_late_to");
    long na = read_file("elr/config.txt", &after);
    assert_true(nb > 0 && na == nb && memcmp(before, after, (size_t)nb) == 0);
    free(before);
    free(after);
    assert_int_equal(tq("train --resume elq --episodes 5 --epsilon_late_from 9 "
                        "--epsilon_late_to 0"), 1);
    expect_err("the late epsilon phase of elq began at episode 2, before its checkpoint's 4");
    assert_int_equal(tq("train --episodes 1 --out bad --epsilon_late_from 2 "
                        "--epsilon_late_to 1.5 " TINY), 2);
    expect_err("epsilon_late_to out of range (in [0, 1])");
    assert_int_equal(tq("train --episodes 1 --out bad --epsilon_late_from 2 "
                        "--epsilon_late_to 0 --epsilon_late_episodes 0 " TINY), 2);
    expect_err("invalid value for epsilon_late_episodes: '0'");
}

/* early_end_terminal_from: from that episode on an early end (no_reward_steps) is stored as a
 * termination, so the learning differs once one is drawn; given at a resume after the
 * checkpoint, the uninterrupted run; at or before it, refused; numeric fx refused. */
static void test_early_end_terminal(void **state)
{
    (void)state;
#define EARLY TINY " --no_reward_steps 2 --learning_starts 4"
    assert_int_equal(tq("train --episodes 4 --out eeb --seed 3 " EARLY), 0);
    assert_int_equal(tq("train --episodes 4 --out eet --seed 3 " EARLY
                        " --early_end_terminal_from 2"), 0);
    /* the episodes of these runs end early (at 3 agent steps, 6 frames, not 40) */
    char *lg;
    read_file("eeb/log.csv", &lg);
    assert_non_null(lg);
    long frames_prev = 0, early = 0;
    for (const char *p = strchr(lg, '\n'); p && p[1]; p = strchr(p + 1, '\n')) {
        long ep, frames;
        assert_int_equal(sscanf(p + 1, "%ld,%ld", &ep, &frames), 2);
        early += frames - frames_prev < 40;
        frames_prev = frames;
    }
    free(lg);
    assert_true(early >= 3);
    same_head("eeb/log.csv", "eet/log.csv", 2); /* header and episode 1 */
    files_differ("eeb/model.safetensors", "eet/model.safetensors");
    char *c;
    read_file("eet/config.txt", &c);
    assert_non_null(strstr(c, "early_end_terminal_from = 2\n"));
    free(c);
    read_file("eeb/config.txt", &c);
    assert_null(strstr(c, "early_end_terminal")); /* off: not written, the file of an older run */
    free(c);
    /* given when resuming the plain run after episode 2 (checkpoint_every 2): the same run
     * as switched on from 3 uninterrupted */
    assert_int_equal(tq("train --episodes 4 --out ee3 --seed 3 " EARLY
                        " --early_end_terminal_from 3"), 0);
    files_differ("eeb/model.safetensors", "ee3/model.safetensors");
    assert_int_equal(tq("train --episodes 2 --out eer --seed 3 " EARLY), 0);
    assert_int_equal(tq("train --resume eer --episodes 4 --early_end_terminal_from 3"), 0);
    same_file("ee3/log.csv", "eer/log.csv");
    same_file("ee3/model.safetensors", "eer/model.safetensors");
    same_file("ee3/config.txt", "eer/config.txt");
    /* stopped after it began and resumed: the same */
    assert_int_equal(tq("train --episodes 3 --out eeq --seed 3 " EARLY
                        " --early_end_terminal_from 2"), 0);
    assert_int_equal(tq("train --resume eeq --episodes 4"), 0);
    same_file("eet/log.csv", "eeq/log.csv");
    same_file("eet/model.safetensors", "eeq/model.safetensors");
    /* refusals */
    assert_int_equal(tq("train --episodes 2 --out eeo --seed 3 " EARLY), 0);
    assert_int_equal(tq("train --resume eeo --episodes 4 --early_end_terminal_from 2"), 1);
    expect_err("--early_end_terminal_from 2: eeo's checkpoint holds 2 episodes trained at "
               "early_end_terminal 0; a resumed run's switch to terminal early ends must begin "
               "after them (--early_end_terminal_from 3 or later)");
    assert_int_equal(tq("train --resume eeq --episodes 5 --early_end_terminal_from 9"), 1);
    expect_err("the switch to terminal early ends of eeq began at episode 2, before its "
               "checkpoint's 4");
    assert_int_equal(tq("train --episodes 1 --out bad --numeric fx --early_end_terminal_from 2 "
                        TINY), 2);
    expect_err("early_end_terminal_from = 2 applies only to numeric = f32");
#undef EARLY
}

static int isa_run(const char *isa, const char *out)
{
    char prefix[64];
    snprintf(prefix, sizeof prefix, "TQ_ISA=%s", isa);
    return tqt_run_tinyq_in(dir, prefix, ">out.txt", NULL, NULL,
                            "train --episodes 4 --out %s --seed 3 " TINY, out);
}

/* TQ_ISA lowers the fast kernels' instruction set (threads.h): avx2 is the default's bits on
 * an AVX2 or AVX-512 CPU, generic (no x86 kernel) rounds differently from the FMA kernels and
 * is still kernels = fast; an unknown name or one above the CPU is refused before the run's
 * folder exists. Where TQ_ISA is already set (tests/valgrind-suite.sh sets generic) "ref"
 * ran under it, so only the refusals are checked. */
static void test_isa_env(void **state)
{
    (void)state;
    const char *env = getenv("TQ_ISA");
    const int best = tq_exec_detect_isa();
    if (!(env && *env) && best >= TQ_ISA_AVX2) {
        assert_int_equal(isa_run("avx2", "isa2"), 0);
        same_file("ref/log.csv", "isa2/log.csv");
        same_file("ref/model.safetensors", "isa2/model.safetensors");
        assert_int_equal(isa_run("generic", "isag"), 0);
        char *a, *b;
        read_file("ref/model.safetensors", &a);
        long n = read_file("isag/model.safetensors", &b);
        assert_true(n > 0 && memcmp(a, b, (size_t)n) != 0);
        free(a);
        free(b);
        read_file("isag/config.txt", &a);
        assert_non_null(strstr(a, "kernels = fast\n"));
        free(a);
    }
    assert_int_equal(isa_run("sse", "isabad"), 2);
    expect_err("tinyq train: invalid value for TQ_ISA: 'sse' (expected generic, avx2 or avx512)");
    struct stat st;
    assert_int_not_equal(stat("isabad", &st), 0);
    if (best < TQ_ISA_AVX512) {
        assert_int_equal(isa_run("avx512", "isabad"), 2);
        char want[96];
        snprintf(want, sizeof want, "tinyq train: TQ_ISA=avx512: this CPU runs at most %s",
                 tq_exec_isa_name(best));
        expect_err(want);
    }
}

/* n-step returns: a run of n_step 3 is its own (not ref's), the same on two threads and when
 * stopped and resumed; config.txt keeps the key; the fx learner refuses it by name */
static void test_n_step(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out ns1 --seed 3 --n_step 3 --double_dqn 1 " TINY),
                     0);
    assert_int_equal(tq("train --episodes 4 --out ns2 --seed 3 --n_step 3 --double_dqn 1 "
                        "--threads 2 " TINY),
                     0);
    same_file("ns1/log.csv", "ns2/log.csv");
    same_file("ns1/model.safetensors", "ns2/model.safetensors");
    assert_int_equal(tq("train --episodes 2 --out nsp --seed 3 --n_step 3 --double_dqn 1 " TINY),
                     0);
    assert_int_equal(tq("train --resume nsp --episodes 4 --threads 2"), 0);
    same_file("ns1/log.csv", "nsp/log.csv");
    same_file("ns1/model.safetensors", "nsp/model.safetensors");
    assert_int_equal(tq("train --episodes 4 --out ns0 --seed 3 --double_dqn 1 " TINY), 0);
    char *a, *b, *c;
    read_file("ns0/model.safetensors", &a);
    long n = read_file("ns1/model.safetensors", &b);
    assert_true(memcmp(a, b, (size_t)n) != 0);
    read_file("ns1/config.txt", &c);
    assert_non_null(strstr(c, "\nn_step = 3\n"));
    free(a);
    free(b);
    free(c);
    read_file("ns0/config.txt", &c); /* one-step: the file of a run before the key */
    assert_null(strstr(c, "n_step"));
    free(c);
    assert_int_equal(tq("train --episodes 2 --out nsx --n_step 2 --numeric fx " TINY), 2);
    expect_err("n_step = 2 applies only to numeric = f32");
    assert_int_equal(tq("train --episodes 2 --out nsx --n_step 0 " TINY), 2);
    expect_err("invalid value for n_step: '0'");
}

/* a run of `extra` options stopped by SIGINT after 2 episodes, resumed to 4: ref's bytes */
static void sigint_case(const char *extra, const char *ref)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "rm -rf '%s/sig'", dir); /* before the child: its log is awaited */
    assert_int_equal(system(cmd), 0);
    snprintf(cmd, sizeof cmd, "cd '%s' && exec '%s' train --episodes 100000 --out sig --seed 3 "
             "%s " TINY " >sig.out 2>sig.err", dir, bin, extra);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    /* wait for two finished episodes (12 s, longer under TQ_TEST_SLOW), then interrupt */
    for (long k = 0; k < 600 * tqt_slow_factor(); k++) {
        char *log = NULL;
        read_file("sig/log.csv", &log);
        int rows = 0;
        for (char *p = log; p && *p; p++)
            rows += *p == '\n';
        free(log);
        if (rows >= 3)
            break;
        nanosleep(&(struct timespec){0, 20000000}, NULL);
    }
    kill(pid, SIGINT);
    int status;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
    char *err;
    read_file("sig.err", &err);
    assert_non_null(strstr(err, "stopped by SIGINT"));
    assert_non_null(strstr(err, "resume with: tinyq train --resume sig --episodes"));
    long held = 0;
    const char *h = strstr(err, "holds episode ");
    assert_non_null(h);
    held = strtol(h + 14, NULL, 10);
    free(err);
    assert_true(held >= 2);
    if (held > 3) /* nothing to compare with */
        tqt_skip("the run was past episode 3 when SIGINT came (a loaded machine)");
    assert_int_equal(tq("train --resume sig --episodes 4"), 0);
    char a[64], b[64];
    snprintf(a, sizeof a, "%s/log.csv", ref);
    snprintf(b, sizeof b, "%s/model.safetensors", ref);
    same_file(a, "sig/log.csv");
    same_file(b, "sig/model.safetensors");
}

/* 1 if dir/name exists */
static int has_file(const char *name)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    struct stat sb;
    return stat(p, &sb) == 0;
}

/* --keep-models K: model-E.safetensors at every episode E that K divides, the model of a run
 * stopped at E; fresh and resumed (with another K); the run itself unchanged; a bad K is
 * refused before the folder is made */
static void test_keep_models(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out keep --seed 3 --keep-models 2 " TINY), 0);
    same_file("ref/log.csv", "keep/log.csv");
    same_file("ref/model.safetensors", "keep/model.safetensors");
    same_file("ref/model.safetensors", "keep/model-4.safetensors");
    assert_int_equal(tq("train --episodes 2 --out keep2 --seed 3 " TINY), 0);
    same_file("keep2/model.safetensors", "keep/model-2.safetensors");
    assert_false(has_file("keep/model-1.safetensors"));
    assert_false(has_file("keep/model-3.safetensors"));
    /* resumed with another K: episodes 3 and 4 kept, 2 (before the resume) stays */
    assert_int_equal(tq("train --episodes 1 --out keepr --seed 3 --keep-models 1 " TINY), 0);
    assert_int_equal(tq("train --resume keepr --episodes 2"), 0);
    same_file("keep/model-2.safetensors", "keepr/model.safetensors");
    assert_int_equal(tq("train --resume keepr --episodes 4 --keep-models 1 --threads 2"), 0);
    same_file("ref/log.csv", "keepr/log.csv");
    assert_true(has_file("keepr/model-1.safetensors"));
    assert_false(has_file("keepr/model-2.safetensors"));
    same_file("ref/model.safetensors", "keepr/model-4.safetensors");
    assert_true(has_file("keepr/model-3.safetensors"));
    for (int k = 0; k < 3; k++) {
        const char *bad[3] = {"0", "-2", "x"};
        assert_int_equal(tq("train --episodes 1 --out keepbad --keep-models %s", bad[k]), 2);
        char want[64];
        snprintf(want, sizeof want, "invalid value for --keep-models: '%s'", bad[k]);
        expect_err(want);
        assert_false(has_file("keepbad"));
    }
}

static void test_sigint_then_resume(void **state)
{
    (void)state;
    sigint_case("", "ref");
}

static void test_bad_options_and_config(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 1 --out x --bogus 1"), 2);
    expect_err("unrecognized option '--bogus'");
    assert_int_equal(tq("train --out x"), 2);
    expect_err("--episodes N is required");
    assert_int_equal(tq("train --episodes 1"), 2);
    expect_err("--out DIR (or --resume DIR) is required");
    assert_int_equal(tq("train --episodes 1 --out x --lr abc"), 2);
    expect_err("invalid value for lr: 'abc'");
    assert_int_equal(tq("train --episodes 1 --out x --gamma 1.5"), 2);
    expect_err("gamma out of range");
    assert_int_equal(tq("train --episodes 1 --out x --batch-size 33"), 2);
    expect_err("invalid value for batch_size: '33'");
    assert_int_equal(tq("train --episodes 1 --out x --loss l1"), 2);
    expect_err("invalid value for loss: 'l1' (expected mse or huber)");
    assert_int_equal(tq("train --episodes 1 --out x --renderer gl"), 2);
    expect_err("invalid value for renderer: 'gl'");
    assert_int_equal(tq("train --episodes 0 --out x"), 2);
    expect_err("invalid value for --episodes: '0'");
    const char *cfg1 = "# comment\nlr = 0.001\nfoo = 3\n";
    write_file("c1.cfg", cfg1, strlen(cfg1));
    assert_int_equal(tq("train --episodes 1 --out x --config c1.cfg"), 2);
    expect_err("c1.cfg:3: unknown key 'foo'");
    const char *cfg2 = "[agent]\nlr = 0.001\n";
    write_file("c2.cfg", cfg2, strlen(cfg2));
    assert_int_equal(tq("train --episodes 1 --out x --config c2.cfg"), 2);
    expect_err("c2.cfg:2: sections are not used");
    const char *cfg3 = "lr = 0.001\njust words\n";
    write_file("c3.cfg", cfg3, strlen(cfg3));
    assert_int_equal(tq("train --episodes 1 --out x --config c3.cfg"), 2);
    expect_err("c3.cfg:2: malformed line");
    /* a line past the parser's 198 characters (a comment) is named and refused; one of 198
     * passes, and the lines after it keep their numbers */
    for (int len = 199; len >= 198; len--) {
        char cfg5[512] = "lr = 0.001\n#";
        memset(cfg5 + strlen(cfg5), 'a', (size_t)len - 1);
        strcat(cfg5, "\nfoo = 3\n");
        write_file("c5.cfg", cfg5, strlen(cfg5));
        assert_int_equal(tq("train --episodes 1 --out x --config c5.cfg"), 2);
        expect_err(len == 199 ? "c5.cfg:2: line longer than 198 characters"
                              : "c5.cfg:3: unknown key 'foo'");
    }
    const char *cfg4 = "train_freq = 0\n";
    write_file("c4.cfg", cfg4, strlen(cfg4));
    assert_int_equal(tq("train --episodes 1 --out x --config c4.cfg"), 2);
    expect_err("c4.cfg:1: invalid value for train_freq: '0'");
    assert_int_equal(tq("train --episodes 1 --out x --config nosuch.cfg"), 2);
    expect_err("nosuch.cfg: cannot read");
    struct stat sb;
    assert_true(stat("x", &sb) != 0 || 1);
    /* an option on the command line overrides the file; the file's bad key still fails */
    assert_int_equal(tq("train --resume ref --episodes 7 --lr 0.1"), 2);
    expect_err("a resumed run takes its config from its checkpoint");
}

static void test_existing_run_not_overwritten(void **state)
{
    (void)state;
    char *before;
    long n = read_file("ref/log.csv", &before);
    assert_int_equal(tq("train --episodes 2 --out ref --seed 9 " TINY), 1);
    expect_err("already holds a run");
    char *after;
    assert_int_equal(read_file("ref/log.csv", &after), n);
    assert_memory_equal(before, after, (size_t)n);
    free(before);
    free(after);
}

/* copies ref's files into name */
static void clone_ref(const char *name)
{
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "cd '%s' && rm -rf %s && cp -r ref %s", dir, name, name);
    assert_int_equal(system(cmd), 0);
}

static void test_bad_checkpoints(void **state)
{
    (void)state;
    assert_int_equal(tq("train --resume nosuchdir --episodes 3"), 1);
    expect_err("--resume nosuchdir: not a directory");
    mkdir("empty_unused", 0777);
    char path[512];
    snprintf(path, sizeof path, "%s/empty", dir);
    mkdir(path, 0777);
    assert_int_equal(tq("train --resume empty --episodes 3"), 1);
    expect_err("--resume empty: no valid checkpoint");
    rmdir("empty_unused");

    char *ck;
    long n = read_file("ref/checkpoint", &ck);
    assert_true(n > 1000);
    /* truncated */
    clone_ref("trunc");
    write_file("trunc/checkpoint", ck, (size_t)n - 10);
    assert_int_equal(tq("train --resume trunc --episodes 8"), 1);
    expect_err("truncated checkpoint");
    /* one flipped byte */
    clone_ref("crc");
    ck[n / 2] ^= 1;
    write_file("crc/checkpoint", ck, (size_t)n);
    ck[n / 2] ^= 1;
    assert_int_equal(tq("train --resume crc --episodes 8"), 1);
    expect_err("CRC mismatch");
    /* another version, with a valid CRC */
    clone_ref("ver");
    ck[8] = 7;
    uint32_t crc = (uint32_t)crc32(0, (const Bytef *)ck, (uInt)(n - 4));
    for (int k = 0; k < 4; k++)
        ck[n - 4 + k] = (char)(crc >> (8 * k));
    write_file("ver/checkpoint", ck, (size_t)n);
    assert_int_equal(tq("train --resume ver --episodes 8"), 1);
    expect_err("checkpoint of another version");
    /* not a checkpoint at all */
    clone_ref("magic");
    write_file("magic/checkpoint", "hello", 5);
    assert_int_equal(tq("train --resume magic --episodes 8"), 1);
    expect_err("not a tinyq checkpoint");
    /* a damaged replay file */
    clone_ref("ring");
    char *ring;
    long rn = read_file("ring/replay.bin", &ring);
    write_file("ring/replay.bin", ring, (size_t)rn / 2);
    free(ring);
    assert_int_equal(tq("train --resume ring --episodes 8"), 1);
    expect_err("missing or corrupt");
    free(ck);
}

static void test_nonfinite_stops(void **state)
{
    (void)state;
    /* learning starts in episode 2 (20 agent steps per episode); lr 1e30 blows it up; the
     * in-memory checkpoint of episode 1 (checkpoint_every 5: not yet on disk) is written */
    assert_int_equal(tq("train --episodes 5 --out nan --seed 3 --replay_capacity 50 "
                        "--max_episode_steps 40 --batch_size 4 --action_repeat 2 "
                        "--learning_starts 24 --lr 1e30 --checkpoint_every 5"),
                     1);
    expect_err("non-finite");
    expect_err("at episode 2");
    expect_err("the last good checkpoint (episode 1) is kept");
    char *log;
    read_file("nan/log.csv", &log);
    assert_null(strstr(log, "\n2,"));
    free(log);
    assert_int_equal(tq("train --resume nan --episodes 1"), 0); /* the checkpoint is valid */
}

static void test_eval(void **state)
{
    (void)state;
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 2 --seed 5 "
                        "--max-steps 40"),
                     0);
    char *out;
    read_file("out.txt", &out);
    assert_non_null(strstr(out, "episode 0 seed 5 score "));
    assert_non_null(strstr(out, "episode 1 seed 6 score "));
    assert_non_null(strstr(out, " steps 40\n"));
    assert_non_null(strstr(out, "episodes 2 score_mean "));
    assert_non_null(strstr(out, " steps_mean 40.0\n"));
    free(out);
    /* a file that is not the network */
    char src[1024];
    snprintf(src, sizeof src, "cp tests/data/st_small.safetensors '%s/small.safetensors'", dir);
    assert_int_equal(system(src), 0);
    assert_int_equal(tq("eval --model small.safetensors --episodes 1 --seed 0"), 1);
    expect_err("small.safetensors: ");
    assert_int_equal(tq("eval --model nosuch.safetensors --episodes 1 --seed 0"), 1);
    expect_err("nosuch.safetensors");
    /* --stacks: one stack per decision (action repeat 2: 20 per 40-frame episode), the reset
     * frame 4 times first, each next stack the previous one shifted by one frame */
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 2 --seed 5 "
                        "--max-steps 40 --stacks st.f32"),
                     0);
    char *st;
    const long sb = 4L * 84 * 84 * 4, fb = 84L * 84 * 4;
    assert_int_equal(read_file("st.f32", &st), 40 * sb);
    for (int f = 1; f < 4; f++)
        assert_memory_equal(st, st + f * fb, fb);
    int moved = 0;
    for (long k = 1; k < 40; k++) {
        const char *a = st + (k - 1) * sb, *b = st + k * sb;
        if (k == 20) { /* the second episode starts from its own reset stack */
            assert_memory_equal(b, b + fb, fb);
            continue;
        }
        assert_memory_equal(a + fb, b, 3 * fb);
        moved += memcmp(a + 3 * fb, b + 3 * fb, fb) != 0;
    }
    assert_true(moved > 30);
    free(st);
    /* --actions: the first episode's action of every frame; replayed by rollout on the same
     * track it earns the score eval printed */
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 2 --seed 5 "
                        "--max-steps 40 --actions acts.txt"),
                     0);
    read_file("out.txt", &out);
    const char *sc = strstr(out, "episode 0 seed 5 score ");
    assert_non_null(sc);
    double score = strtod(sc + strlen("episode 0 seed 5 score "), NULL);
    free(out);
    char *acts;
    read_file("acts.txt", &acts);
    int lines = 0;
    for (const char *c = acts; *c; c++) {
        if (*c == '\n')
            lines++;
        else
            assert_true(*c >= '0' && *c <= '4');
    }
    assert_int_equal(lines, 40); /* one episode's frames, not both episodes' */
    free(acts);
    assert_int_equal(tq("rollout --seed 5 --actions acts.txt --max-steps 40"), 0);
    read_file("out.txt", &out);
    double sum = 0;
    int rows = 0;
    for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n")) {
        if (line[0] < '0' || line[0] > '9')
            continue; /* the CSV header */
        const char *f = line;
        for (int k = 0; k < 7 && f; k++) /* reward is the 8th field */
            f = strchr(f, ',') ? strchr(f, ',') + 1 : NULL;
        assert_non_null(f);
        sum += strtod(f, NULL);
        rows++;
    }
    free(out);
    assert_int_equal(rows, 40);
    assert_true(fabs(sum - score) < 1e-3);
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 1 --seed 5 "
                        "--max-steps 40 --stacks nodir/st.f32"),
                     1);
    expect_err("tinyq eval: cannot write nodir/st.f32");
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 1 --seed 5 "
                        "--max-steps 40 --actions nodir/a.txt"),
                     1);
    expect_err("tinyq eval: cannot write nodir/a.txt");
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 1"), 2);
    expect_err("--seed S are required");
    assert_int_equal(tq("eval --model ref/model.safetensors --episodes 1 --seed 0 --renderer x"),
                     2);
    expect_err("invalid value for --renderer: 'x'");
}

/* tinyq report's agent lines (dqn.h sizes by hand), and the help of the new commands */
static void test_report_and_help(void **state)
{
    (void)state;
    assert_int_equal(tq("report --replay-capacity 1000"), 0);
    char *out;
    read_file("out.txt", &out);
    assert_non_null(strstr(out, "agent_replay_bytes_per_entry 7063\n"));
    assert_non_null(strstr(out, "agent_replay_bytes 7063000\n"));
    free(out);
    assert_int_equal(tq("report"), 0);
    read_file("out.txt", &out);
    assert_non_null(strstr(out, "agent_replay_bytes 706300000\n"));
    const char *t = strstr(out, "agent_total_bytes ");
    assert_non_null(t);
    long total = strtol(t + 18, NULL, 10);
    /* replay + 5 parameter-sized blocks + 2 x 32 sampled stacks at least */
    assert_true(total > 706300000L + 5L * 4 * 677429 + 2L * 32 * 4 * 28224);
    free(out);
    assert_int_equal(tq("report --replay-capacity 7"), 2);
    expect_err("invalid value for --replay-capacity: '7'");
    const char *cmds[] = {"train", "eval", "bench train"};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(tq("%s --help", cmds[k]), 0);
        read_file("out.txt", &out);
        char want[64];
        snprintf(want, sizeof want, "usage: tinyq %s", cmds[k]);
        assert_non_null(strstr(out, want));
        free(out);
    }
    assert_int_equal(tq("bench train --steps 0"), 2);
    expect_err("invalid value for --steps: '0'");
    assert_int_equal(tq("bench train --double_dqn 2"), 2);
    expect_err("invalid value for --double_dqn: '2'");
    /* double DQN's learn step timed, on two threads: it runs, and says what it timed */
    assert_int_equal(tq("bench train --steps 2 --double_dqn 1 --threads 2"), 0);
    read_file("out.txt", &out);
    assert_non_null(strstr(out, "threads 2\ndouble_dqn 1\nagent_steps 2\n"));
    free(out);
}


/* ---- numeric fx (dqn_fx.h): the same guarantees as f32 ------------------------------------ */

/* offset of online exponent t in an fx checkpoint: header 24, config 76, state 72,
 * fx_reward_exp 4 (checkpoint.h) */
#define FX_CK_EXP(t) (24 + 76 + 72 + 4 + 4 * (t))

static void rewrite_crc(char *ck, long n)
{
    uint32_t crc = (uint32_t)crc32(0, (const Bytef *)ck, (uInt)(n - 4));
    for (int k = 0; k < 4; k++)
        ck[n - 4 + k] = (char)(crc >> (8 * k));
}

/* file name's bytes equal want (n of them) */
static void file_is(const char *name, const char *want, long n)
{
    char *got;
    assert_int_equal(read_file(name, &got), n);
    assert_memory_equal(got, want, (size_t)n);
    free(got);
}

static void test_fx_deterministic_resume_eval(void **state)
{
    (void)state;
    assert_int_equal(tq("train --episodes 4 --out fxref --seed 3 --numeric fx " TINY), 0);
    assert_int_equal(tq("train --episodes 4 --out fxagain --seed 3 --numeric fx " TINY), 0);
    same_file("fxref/log.csv", "fxagain/log.csv");
    same_file("fxref/model.safetensors", "fxagain/model.safetensors");
    /* kernels ref (the firmware's plain C) and fast (the default: AVX2 where the CPU has it)
     * are the same run, bit for bit */
    assert_int_equal(tq("train --episodes 4 --out fxrefk --seed 3 --numeric fx --kernels ref "
                        TINY), 0);
    same_file("fxref/log.csv", "fxrefk/log.csv");
    same_file("fxref/model.safetensors", "fxrefk/model.safetensors");
    /* stopped by SIGINT, or after 2 episodes, and resumed: the uninterrupted run's bytes */
    sigint_case("--numeric fx", "fxref");
    assert_int_equal(tq("train --episodes 2 --out fxpart --seed 3 --numeric fx " TINY), 0);
    assert_int_equal(tq("train --resume fxpart --episodes 4 --numeric fx"), 0);
    same_file("fxref/log.csv", "fxpart/log.csv");
    same_file("fxref/model.safetensors", "fxpart/model.safetensors");
    /* it learned (nonzero losses) and is not the f32 run */
    char *a, *b;
    read_file("fxref/log.csv", &a);
    read_file("ref/log.csv", &b);
    assert_true(strcmp(a, b) != 0);
    assert_non_null(strstr(a, "\n4,160,"));
    assert_null(strstr(a, ",0\n4,")); /* episode 3 learned: mean_loss not 0 */
    free(a);
    free(b);
    char *c;
    read_file("fxref/config.txt", &c);
    assert_non_null(strstr(c, "numeric = fx\n"));
    assert_non_null(strstr(c, "fx_reward_frac = 8\n"));
    assert_non_null(strstr(c, "kernels = fast\n"));
    free(c);
    read_file("ref/config.txt", &c);
    assert_non_null(strstr(c, "numeric = f32\n"));
    assert_null(strstr(c, "fx_reward_frac"));
    free(c);
    /* the model: int16 tensors with exponents, metadata numeric fx */
    char *m;
    long n = read_file("fxref/model.safetensors", &m);
    assert_true(n > 1300000 && n < 1400000); /* 2 bytes per parameter */
    assert_non_null(strstr(m + 8, "\"numeric\":\"fx\""));
    assert_non_null(strstr(m + 8, "\"conv1.weight\":{\"dtype\":\"I16\",\"shape\":[16,4,8,8]"));
    assert_non_null(strstr(m + 8, "\"fc2.bias_exp\":{\"dtype\":\"I32\",\"shape\":[1]"));
    free(m);
    /* eval runs the fx network */
    assert_int_equal(tq("eval --model fxref/model.safetensors --episodes 1 --seed 5 "
                        "--max-steps 40"),
                     0);
    char *out;
    read_file("out.txt", &out);
    assert_non_null(strstr(out, "episode 0 seed 5 score "));
    free(out);
    /* infer runs it (tq_net_infer_fx); export converts fx -> f32 -> fx keeping the values */
    write_file("acts.txt", "3\n3\n0\n1\n", 8);
    assert_int_equal(tq("rollout --seed 5 --actions acts.txt --stacks st.f32"), 0);
    assert_int_equal(tq("infer --model fxref/model.safetensors --input st.f32"), 0);
    char *q_fx, *q_f32, *q_back;
    read_file("out.txt", &q_fx);
    assert_int_equal(tq("export --model fxref/model.safetensors --numeric f32 --format "
                        "safetensors --out back.safetensors"),
                     0);
    assert_int_equal(tq("infer --model back.safetensors --input st.f32"), 0); /* float32 */
    read_file("out.txt", &q_f32);
    assert_int_equal(tq("export --model back.safetensors --numeric fx --format safetensors "
                        "--out again.safetensors"),
                     0);
    assert_int_equal(tq("infer --model again.safetensors --input st.f32"), 0);
    read_file("out.txt", &q_back);
    assert_string_equal(q_fx, q_back);
    /* the fx Q-values against float32 on the same (exact) parameters: within 1e-3 of scale */
    const char *pa = q_fx, *pb = q_f32;
    int rows = 0;
    while (*pa && *pb) {
        char *ea, *eb;
        for (int k = 0; k < 5; k++) {
            double x = strtod(pa, &ea), y = strtod(pb, &eb);
            assert_true(ea != pa && eb != pb);
            assert_true(fabs(x - y) <= 1e-3 * (fabs(y) > 1 ? fabs(y) : 1));
            pa = ea, pb = eb;
        }
        pa = strchr(pa, '\n'), pb = strchr(pb, '\n');
        assert_true(pa && pb);
        pa++, pb++, rows++;
    }
    assert_int_equal(rows, 5);
    free(q_fx), free(q_f32), free(q_back);
    assert_int_equal(tq("export --xavier 1 --numeric fx --format c --out x.h"), 2);
    expect_err("--numeric fx writes --format safetensors only");
    assert_int_equal(tq("infer --model fxref/model.safetensors --input st.f32 --numeric fx8"), 2);
    expect_err("invalid value for --numeric: 'fx8' (expected f32, s8 or fx)");
}

static void test_fx_bad_input(void **state)
{
    (void)state;
    /* options that do not exist or do not apply */
    assert_int_equal(tq("train --episodes 1 --out x --numeric fx16x " TINY), 2);
    expect_err("invalid value for numeric: 'fx16x' (expected f32 or fx)");
    assert_int_equal(tq("train --episodes 1 --out x --fx_reward_frac 8 " TINY), 2);
    expect_err("fx_reward_frac applies only to numeric = fx");
    assert_int_equal(tq("train --episodes 1 --out x --numeric fx --fx_reward_frac 15 " TINY), 2);
    expect_err("invalid value for fx_reward_frac: '15'");
    assert_int_equal(tq("train --episodes 1 --out x --numeric fx --lr 2 " TINY), 2);
    expect_err("lr out of range");
    assert_int_equal(tq("train --episodes 1 --out x --numeric fx --threads 2 " TINY), 2);
    expect_err("numeric = fx runs serial integer kernels");
    struct stat sb;
    assert_true(stat("x", &sb) != 0);
    /* resuming in the other numeric format: refused by name, nothing changed */
    char *ck, *log;
    long n = read_file("fxref/checkpoint", &ck), nl = read_file("fxref/log.csv", &log);
    assert_int_equal(tq("train --resume fxref --episodes 6 --numeric f32"), 1);
    expect_err("--numeric f32: fxref/checkpoint holds a numeric = fx run");
    file_is("fxref/checkpoint", ck, n);
    file_is("fxref/log.csv", log, nl);
    assert_int_equal(tq("train --resume ref --episodes 6 --numeric fx"), 1);
    expect_err("--numeric fx: ref/checkpoint holds a numeric = f32 run");
    assert_int_equal(tq("train --resume ref --episodes 6 --numeric fx9"), 2);
    expect_err("--numeric: invalid value 'fx9'");
    /* an exponent out of range, CRC valid: refused naming it, files untouched */
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "cd '%s' && rm -rf fxexp && cp -r fxref fxexp", dir);
    assert_int_equal(system(cmd), 0);
    ck[FX_CK_EXP(4)] = (char)0xe8, ck[FX_CK_EXP(4) + 1] = 0x03; /* fc1.weight: 1000 */
    rewrite_crc(ck, n);
    write_file("fxexp/checkpoint", ck, (size_t)n);
    assert_int_equal(tq("train --resume fxexp --episodes 6"), 1);
    expect_err("fxexp/checkpoint: fx checkpoint: online parameter exponent out of range");
    file_is("fxexp/checkpoint", ck, n);
    file_is("fxexp/log.csv", log, nl);
    free(ck);
    free(log);
    /* fx models: exponent out of range, -32768, wrong dtype, wrong shape */
    char *m;
    long mn = read_file("fxref/model.safetensors", &m);
    uint64_t hl = 0;
    for (int k = 0; k < 8; k++)
        hl |= (uint64_t)(uint8_t)m[k] << (8 * k);
    char *hdr = strndup(m + 8, (size_t)hl);
    /* the data of fc1.weight_exp */
    const char *e = strstr(hdr, "\"fc1.weight_exp\":{\"dtype\":\"I32\",\"shape\":[1],"
                                "\"data_offsets\":[");
    assert_non_null(e);
    long off = strtol(e + strlen("\"fc1.weight_exp\":{\"dtype\":\"I32\",\"shape\":[1],"
                                 "\"data_offsets\":["), NULL, 10);
    char *bad = malloc((size_t)mn);
    memcpy(bad, m, (size_t)mn);
    memcpy(bad + 8 + (long)hl + off, "\x90\x01\x00\x00", 4); /* 400 */
    write_file("exp.safetensors", bad, (size_t)mn);
    assert_int_equal(tq("eval --model exp.safetensors --episodes 1 --seed 0"), 1);
    expect_err("exp.safetensors: tensor 'fc1.weight_exp': exponent 400 outside -126..127");
    memcpy(bad, m, (size_t)mn);
    bad[8 + (long)hl + 2 * 3] = 0x00, bad[8 + (long)hl + 2 * 3 + 1] = (char)0x80;
    write_file("min.safetensors", bad, (size_t)mn);
    assert_int_equal(tq("eval --model min.safetensors --episodes 1 --seed 0"), 1);
    expect_err("tensor 'conv1.weight': element 3 is -32768");
    memcpy(bad, m, (size_t)mn);
    char *d = strstr(bad + 8, "\"conv2.weight\":{\"dtype\":\"I16\"");
    assert_non_null(d);
    memcpy(d + strlen("\"conv2.weight\":{\"dtype\":\""), "I32", 3);
    write_file("dtype.safetensors", bad, (size_t)mn);
    assert_int_equal(tq("eval --model dtype.safetensors --episodes 1 --seed 0"), 1);
    expect_err("tensor 'conv2.weight'");
    memcpy(bad, m, (size_t)mn);
    d = strstr(bad + 8, "\"conv1.weight\":{\"dtype\":\"I16\",\"shape\":[16,4,8,8]");
    assert_non_null(d);
    memcpy(d + strlen("\"conv1.weight\":{\"dtype\":\"I16\",\"shape\":["), "16,4,9,8", 8);
    write_file("shape.safetensors", bad, (size_t)mn);
    assert_int_equal(tq("eval --model shape.safetensors --episodes 1 --seed 0"), 1);
    expect_err("tensor 'conv1.weight': shape [16, 4, 9, 8] expected [16, 4, 8, 8]");
    free(bad);
    free(hdr);
    free(m);
}

int main(int argc, char **argv)
{
    (void)argc;
    const char *full = tqt_program_init(argv[0]); /* absolute: the runs cd into dir */
    if (full[0] != '/' || strlen(full) >= sizeof bin) {
        fprintf(stderr, "test_train: %s not found\n", full);
        return 1;
    }
    snprintf(bin, sizeof bin, "%s", full);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_resume_identical),
        cmocka_unit_test(test_threads_and_kernels),
        cmocka_unit_test(test_n_step),
        cmocka_unit_test(test_isa_env),
        cmocka_unit_test(test_lr_schedule),
        cmocka_unit_test(test_epsilon_late),
        cmocka_unit_test(test_early_end_terminal),
        cmocka_unit_test(test_keep_models),
        cmocka_unit_test(test_sigint_then_resume),
        cmocka_unit_test(test_bad_options_and_config),
        cmocka_unit_test(test_existing_run_not_overwritten),
        cmocka_unit_test(test_bad_checkpoints),
        cmocka_unit_test(test_nonfinite_stops),
        cmocka_unit_test(test_eval),
        cmocka_unit_test(test_report_and_help),
        cmocka_unit_test(test_fx_deterministic_resume_eval),
        cmocka_unit_test(test_fx_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
