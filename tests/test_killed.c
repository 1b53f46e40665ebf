/* tinyq tests — `tinyq train` survives SIGKILL and full disks (issue 12), on the tiny runs of
 * test_train.c (40-frame episodes, a 50-entry replay that wraps, a checkpoint every 2
 * episodes), a few seconds in all:
 *  - killed: the run is SIGKILLed again and again, at seeded pseudo-random moments and right
 *    after the k-th temporary file (checkpoint.tmp.*, model.safetensors.tmp.*, log.csv.tmp.*)
 *    appears (inotify; a temporary file left behind proves the kill landed while it was being
 *    written), and resumed with --resume each time (started afresh while no checkpoint
 *    exists); every run that completes has the log.csv and model.safetensors bytes of an
 *    uninterrupted run and no temporary file left. TQ_KILLS (default 12) and TQ_KILL_SEED
 *    (default 12) set the number of kills and the seed: tools/kill-soak.sh runs 50.
 *  - full disk: under a file-size limit (RLIMIT_FSIZE, SIGXFSZ left at its default, so the
 *    program must ignore it itself) writing the checkpoint, the model, the log or the replay
 *    file fails with a message naming the file and exit 1; the previous checkpoint keeps its
 *    bytes and resuming from it gives the uninterrupted run. An --out below a regular file
 *    is an error naming the path. (The tests run as root, where permission bits are not
 *    enforced, so "unwritable" is a parent that is a regular file.) Pictures (PNG, PPM) and
 *    videos (GIF, MP4 through ffmpeg) of `tinyq rollout` too. */
#define _GNU_SOURCE /* inotify, dirent, setrlimit */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "util/env.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

static char bin[1024];
static char dir[256];
static double ref_seconds; /* wall time of the uninterrupted reference run */

#define EPISODES 6
#define TINY "--replay_capacity 50 --max_episode_steps 40 --batch_size 4 --action_repeat 2 " \
             "--learning_starts 10 --target_sync 7 --epsilon_decay_steps 100 --checkpoint_every 2"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static uint64_t rng;
static uint32_t rnd(void) /* xorshift64*, seeded: the kill schedule is reproducible */
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return (uint32_t)((rng * 0x2545f4914f6cdd1dull) >> 32);
}

/* starts `tinyq ARGS` in dir (stdout to /dev/null, stderr to dir/NAME.err) with an optional file-size
 * limit in bytes (< 0: none); returns the pid */
static pid_t spawn(const char *args, const char *name, long fsize)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "cd '%s' && exec '%s' %s >/dev/null 2>%s.err", dir, bin, args, name);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        if (fsize >= 0) {
            struct rlimit rl = {(rlim_t)fsize, (rlim_t)fsize};
            if (setrlimit(RLIMIT_FSIZE, &rl) != 0)
                _exit(126);
        }
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    return pid;
}

/* runs it to the end; returns the exit status, or 1000 + signal if killed by one */
static int run(const char *args, const char *name, long fsize)
{
    int status;
    pid_t pid = spawn(args, name, fsize);
    assert_int_equal(waitpid(pid, &status, 0), pid);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 1000 + WTERMSIG(status);
}

static long read_file(const char *name, char **out)
{
    return tqt_slurp(dir, name, out); /* -1 and NULL when missing */
}

static int exists(const char *name)
{
    char path[512];
    struct stat sb;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return stat(path, &sb) == 0;
}

static void same_file(const char *a, const char *b)
{
    char *x, *y;
    long nx = read_file(a, &x), ny = read_file(b, &y);
    if (nx <= 0 || nx != ny || memcmp(x, y, (size_t)nx) != 0)
        fail_msg("%s and %s differ (%ld and %ld bytes)", a, b, nx, ny);
    free(x);
    free(y);
}

static void expect_err(const char *name, const char *want)
{
    char file[128], *e;
    snprintf(file, sizeof file, "%s.err", name);
    read_file(file, &e);
    if (!e || !strstr(e, want))
        fail_msg("%s lacks '%s': %s", file, want, e ? e : "(none)");
    free(e);
}

static void sh(const char *fmt, const char *a)
{
    char cmd[1400], body[768];
    snprintf(body, sizeof body, fmt, a, a, a);
    snprintf(cmd, sizeof cmd, "cd '%s' && %s", dir, body);
    assert_int_equal(system(cmd), 0);
}

/* temporary files (NAME.tmp.XXXXXX) in dir/sub: how many; the first name into first */
static int count_tmp(const char *sub, char *first, size_t cap)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", dir, sub);
    DIR *d = opendir(path);
    int n = 0;
    if (first && cap)
        first[0] = '\0';
    for (struct dirent *e; d && (e = readdir(d)) != NULL;)
        if (strstr(e->d_name, ".tmp.")) {
            if (n++ == 0 && first)
                snprintf(first, cap, "%s", e->d_name);
        }
    if (d)
        closedir(d);
    return n;
}

static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(dir, sizeof dir, "killed") != 0)
        return -1;
    double t = now_s();
    if (run("train --episodes 6 --out ref --seed 3 " TINY, "ref", -1) != 0)
        return -1;
    ref_seconds = now_s() - t;
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

/* ---- killed at random moments ------------------------------------------------------------ */

static void test_killed_and_resumed(void **state)
{
    (void)state;
    long kills_wanted = tqt_env_long("TQ_KILLS", 12, 0);
    rng = (uint64_t)tqt_env_long("TQ_KILL_SEED", 12, LONG_MIN) * 0x9e3779b97f4a7c15ull + 1;
    char kdir[512];
    snprintf(kdir, sizeof kdir, "%s/k", dir);
    sh("rm -rf k && mkdir k", "");
    long kills = 0, timed = 0, at_tmp = 0, completions = 0, restarts = 0, resumes = 0;
    long left_ck = 0, left_model = 0, left_log = 0;
    int killed_last = 1, had_ck = 0;
    long last_resumed = 0;
    while (kills < kills_wanted || killed_last) {
        int resume = exists("k/checkpoint");
        /* a checkpoint, once there, is never lost (the old one stays until the new is whole) */
        if (had_ck && !resume)
            fail_msg("the checkpoint is gone after kill %ld", kills);
        had_ck = resume;
        const char *args = resume ? "train --resume k --episodes 6"
                                  : "train --episodes 6 --out k --seed 3 " TINY;
        if (!resume) {
            sh("rm -rf k && mkdir k", ""); /* nothing to resume: start again */
            restarts++;
        } else {
            resumes++;
        }
        int in = inotify_init1(IN_CLOEXEC | IN_NONBLOCK);
        assert_true(in >= 0);
        assert_true(inotify_add_watch(in, kdir, IN_CREATE) >= 0);
        /* the kill: none (enough kills done), after a pseudo-random delay, or right after the
         * target-th temporary file is created */
        int mode = kills >= kills_wanted ? 0 : 1 + (int)(rnd() % 2);
        double delay = mode == 1 ? ref_seconds * (double)(rnd() % 1000) / 1000.0 : 0;
        int target = mode == 2 ? 1 + (int)(rnd() % 4) : 0, seen = 0, sent = 0;
        pid_t pid = spawn(args, "k", -1);
        double t0 = now_s();
        int status = 0;
        for (;;) {
            pid_t w = waitpid(pid, &status, WNOHANG);
            assert_true(w >= 0);
            if (w == pid)
                break;
            if (mode == 1 && !sent && now_s() - t0 >= delay) {
                kill(pid, SIGKILL);
                sent = 1;
            }
            struct pollfd p = {in, POLLIN, 0};
            poll(&p, 1, mode == 2 && !sent ? 2 : 1);
            char buf[4096] __attribute__((aligned(__alignof__(struct inotify_event))));
            ssize_t n;
            while ((n = read(in, buf, sizeof buf)) > 0)
                for (char *q = buf; q < buf + n;) {
                    struct inotify_event *ev = (struct inotify_event *)q;
                    if (ev->len && strstr(ev->name, ".tmp.") && ++seen == target && !sent) {
                        kill(pid, SIGKILL);
                        sent = 1;
                    }
                    q += sizeof *ev + ev->len;
                }
        }
        close(in);
        char *e;
        read_file("k.err", &e);
        const char *at = e ? strstr(e, "resuming k at episode ") : NULL;
        if (at) { /* and it never goes back */
            long ep = strtol(at + 22, NULL, 10);
            if (ep < last_resumed)
                fail_msg("resumed at episode %ld after a resume at %ld", ep, last_resumed);
            last_resumed = ep;
        }
        free(e);
        if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) {
            kills++;
            killed_last = 1;
            if (mode == 1)
                timed++;
            else
                at_tmp++;
            char tmp[256];
            if (count_tmp("k", tmp, sizeof tmp) > 0) { /* killed while writing tmp */
                left_ck += strncmp(tmp, "checkpoint.", 11) == 0;
                left_model += strncmp(tmp, "model.", 6) == 0;
                left_log += strncmp(tmp, "log.csv.", 8) == 0 || strncmp(tmp, "timing.", 7) == 0;
            }
            continue;
        }
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
            char *msg;
            read_file("k.err", &msg);
            fail_msg("%s: status %d after %ld kills: %s", args, status, kills, msg ? msg : "");
        }
        /* a completed run: the uninterrupted run's bytes, nothing temporary left */
        killed_last = 0;
        completions++;
        same_file("ref/log.csv", "k/log.csv");
        same_file("ref/model.safetensors", "k/model.safetensors");
        char tmp[256];
        if (count_tmp("k", tmp, sizeof tmp) != 0)
            fail_msg("a temporary file is left in the finished run: %s", tmp);
        if (kills < kills_wanted) {
            sh("rm -f k/checkpoint", ""); /* the next run starts afresh */
            had_ck = 0;
            last_resumed = 0;
        }
    }
    fprintf(stderr,
            "killed %ld times (%ld at a random moment, %ld at a temporary file; left behind "
            "while being written: checkpoint %ld, model %ld, log %ld), %ld fresh starts, %ld "
            "resumes, %ld completed runs identical to the uninterrupted one\n",
            kills, timed, at_tmp, left_ck, left_model, left_log, restarts, resumes,
            completions);
    /* the schedule hit the checkpoint's write at least once (else the test proves less) */
    assert_true(left_ck >= 1);
}

/* a kill after the last checkpoint and before the model's write: the resume, with nothing
 * left to train, still writes the model (the random schedule rarely lands in that window) */
static void test_killed_before_last_model(void **state)
{
    (void)state;
    sh("rm -rf %s && cp -r ref %s && rm %s/model.safetensors", "nomodel");
    assert_int_equal(run("train --resume nomodel --episodes 6", "nomodel", -1), 0);
    same_file("ref/model.safetensors", "nomodel/model.safetensors");
    same_file("ref/log.csv", "nomodel/log.csv");
}

/* ---- full disk, unwritable folder ------------------------------------------------------- */

/* the checkpoint of a 2-episode run in dir/NAME (model every episode), saved in NAME.ck0 */
static void two_episodes(const char *name)
{
    char args[1024];
    snprintf(args, sizeof args, "train --episodes 2 --out %s --seed 3 --model_every 1 " TINY,
             name);
    assert_int_equal(run(args, name, -1), 0);
    sh("cp %s/checkpoint %s.ck0", name);
}

/* resuming NAME to 6 episodes without a limit gives the reference, the checkpoint was kept */
static void kept_and_resumable(const char *name)
{
    char a[256], b[256], args[512];
    snprintf(a, sizeof a, "%s/checkpoint", name);
    snprintf(b, sizeof b, "%s.ck0", name);
    same_file(a, b); /* the failed run did not touch it */
    if (count_tmp(name, a, sizeof a) != 0)
        fail_msg("%s: a temporary file is left: %s", name, a);
    snprintf(args, sizeof args, "train --resume %s --episodes 6", name);
    assert_int_equal(run(args, name, -1), 0);
    snprintf(a, sizeof a, "%s/log.csv", name);
    same_file("ref/log.csv", a);
    snprintf(a, sizeof a, "%s/model.safetensors", name);
    same_file("ref/model.safetensors", a);
}

static void test_full_disk(void **state)
{
    (void)state;
    /* the checkpoint (11 MB) of episode 4 does not fit under 4 MB; the model (2.7 MB) does */
    two_episodes("fck");
    assert_int_equal(run("train --resume fck --episodes 6", "fck", 4 << 20), 1);
    expect_err("fck", "tinyq train: fck/checkpoint: write failed: File too large");
    kept_and_resumable("fck");
    /* the model of episode 3 does not fit under 1 MB (no checkpoint at odd episodes) */
    two_episodes("fmodel");
    assert_int_equal(run("train --resume fmodel --episodes 6", "fmodel", 1 << 20), 1);
    expect_err("fmodel", "tinyq train: fmodel/model.safetensors: write failed: File too large");
    kept_and_resumable("fmodel");
    /* the replay file's slots lie beyond 100 KB: resume's rewrite of them fails */
    two_episodes("fring");
    assert_int_equal(run("train --resume fring --episodes 6", "fring", 100 << 10), 1);
    expect_err("fring", "tinyq train: fring/replay.bin: write: File too large");
    kept_and_resumable("fring");
    /* config.txt (551 bytes) is the first file a fresh run writes; the limit stays above the
     * command line (~250 bytes), which valgrind writes to a file of its own before tinyq
     * starts (a 100-byte limit killed memcheck by SIGXFSZ, tests/valgrind-suite.sh) */
    assert_int_equal(run("train --episodes 2 --out fcfg --seed 3 " TINY, "fcfg", 400), 1);
    expect_err("fcfg", "tinyq train: fcfg/config.txt: write failed: File too large");
    assert_int_equal(count_tmp("fcfg", NULL, 0), 0);
    /* the log (56 bytes of header, ~40 a row) outgrows 600 bytes near episode 14, before the
     * first checkpoint (episode 20) and model */
    assert_int_equal(run("train --episodes 20 --out flog --seed 3 " TINY " --checkpoint_every "
                         "100 --model_every 100 --max_episode_steps 10",
                         "flog", 600),
                     1);
    expect_err("flog", "tinyq train: writing flog/log.csv: File too large");
    assert_int_equal(count_tmp("flog", NULL, 0), 0);
    /* a folder that cannot be created: its parent is a regular file */
    sh("echo x >%s.file", "plain");
    assert_int_equal(run("train --episodes 2 --out plain.file/run " TINY, "plain", -1), 1);
    expect_err("plain", "tinyq train: plain.file: exists and is not a directory");
}

/* pictures and video past a file-size limit (2 KB): an error naming the file, exit 1, and
 * no partial file; the MP4 only where ffmpeg is installed (tinyq ignores SIGXFSZ but gives
 * ffmpeg the default back: ignoring it, ffmpeg exits 0 with a truncated file) */
static void test_full_disk_pictures(void **state)
{
    (void)state;
    sh("printf '3\\n3\\n3\\n' >%s.txt", "acts");
    assert_int_equal(run("rollout --seed 1 --actions acts.txt --png png", "png", 2048), 1);
    expect_err("png", "tinyq rollout: cannot write PNG 'png/obs_0.png': File too large");
    assert_int_equal(count_tmp("png", NULL, 0) + exists("png/obs_0.png"), 0);
    assert_int_equal(run("rollout --seed 1 --actions acts.txt --frames ppm", "ppm", 2048), 1);
    expect_err("ppm", "tinyq rollout: cannot write 'ppm/obs_0.ppm': File too large");
    assert_int_equal(run("rollout --seed 1 --actions acts.txt --video v.gif", "gif", 2048), 1);
    expect_err("gif", "v.gif");
    assert_false(exists("v.gif"));
    if (system("command -v ffmpeg >/dev/null 2>&1") == 0) {
        assert_int_equal(run("rollout --seed 1 --actions acts.txt --video v.mp4", "mp4", 2048),
                         1);
        expect_err("mp4", "tinyq rollout: ffmpeg failed to write 'v.mp4'");
        assert_false(exists("v.mp4"));
    }
}

int main(int argc, char **argv)
{
    if (argc > 1) /* one test by name (tools/kill-soak.sh) */
        cmocka_set_test_filter(argv[1]);
    const char *full = tqt_program_init(argv[0]); /* absolute: the runs cd into dir */
    if (full[0] != '/' || strlen(full) >= sizeof bin) {
        fprintf(stderr, "test_killed: %s not found\n", full);
        return 1;
    }
    snprintf(bin, sizeof bin, "%s", full);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_killed_and_resumed),
        cmocka_unit_test(test_killed_before_last_model),
        cmocka_unit_test(test_full_disk),
        cmocka_unit_test(test_full_disk_pictures),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
