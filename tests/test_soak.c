/* tinyq tests — the soak's replay checker (tools/soak/replay_check.c, run by tools/soak.sh):
 *  - on a short `tinyq train` run whose replay (50 entries) wrapped, with checkpoints every 2
 *    episodes (so entries come from replay.bin and from the checkpoint), it passes every check;
 *  - a replay.bin slot whose distance-to-episode-start is changed (CRC fixed, so only the
 *    checker can see it: its stack would reach into the previous episode) is caught;
 *  - a log.csv whose episode lengths disagree with the replay is caught. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "tinyq/checkpoint.h"
#include "tinyq/replay.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

#define RING_HEADER 32
#define RING_SLOT (8 + TQ_REPLAY_RECORD_BYTES + 4)

static char dir[256];
static char check[1100];

static int run_check(const char *run, char **out)
{
    char cmd[2400];
    snprintf(cmd, sizeof cmd, "cd '%s' && '%s' %s 500 >check.txt 2>&1", dir, check, run);
    int rc = system(cmd);
    assert_true(tqt_slurp(dir, "check.txt", out) >= 0);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

static void copy_run(const char *to)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "cd '%s' && rm -rf %s && cp -r run %s", dir, to, to);
    assert_int_equal(system(cmd), 0);
}

static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(dir, sizeof dir, "soak") != 0)
        return -1;
    return tqt_run_tinyq_in(dir, "", ">/dev/null", NULL, NULL,
                            "train --episodes 6 --out run --seed 4 --replay_capacity 50 "
                            "--max_episode_steps 40 --batch_size 4 --action_repeat 3 "
                            "--learning_starts 10 --checkpoint_every 2") == 0
               ? 0
               : -1;
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

static void test_clean_run_passes(void **state)
{
    (void)state;
    char *out;
    int rc = run_check("run", &out);
    if (rc != 0)
        fail_msg("replay_check failed: %s", out);
    assert_non_null(strstr(out, "6 episodes in log.csv: 90 entries"));
    assert_non_null(strstr(out, "50 stored entries [40, 90)"));
    assert_non_null(strstr(out, "no episode mixing"));
    free(out);
}

/* a copy of the run as `to`, with file `name` read into *buf (its size returned) */
static size_t copy_and_read(const char *to, const char *name, char **buf, char *path, size_t cap)
{
    copy_run(to);
    snprintf(path, cap, "%s/%s/%s", dir, to, name);
    long n = tqt_slurp_path(path, buf);
    assert_true(n > 0);
    return (size_t)n;
}

/* writes buf back to path, runs the checker on `run`: it must fail saying `want` */
static void write_and_expect(const char *path, char *buf, size_t n, const char *run,
                             const char *want)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, n, f), n);
    fclose(f);
    free(buf);
    char *out;
    assert_int_equal(run_check(run, &out), 1);
    if (!strstr(out, want))
        fail_msg("replay_check output lacks '%s': %s", want, out);
    free(out);
}

/* entry 45 (episode 4's first frame: episodes hold 1 + 14 entries) gets distance 3 */
static void test_wrong_distance_caught(void **state)
{
    (void)state;
    char path[512], *buf;
    size_t n = copy_and_read("bad_dist", "replay.bin", &buf, path, sizeof path);
    uint8_t *slot = (uint8_t *)buf + RING_HEADER + (size_t)(45 % 50) * RING_SLOT;
    assert_int_equal(slot[0], 45); /* this slot holds entry 45 */
    assert_int_equal(slot[8 + TQ_PP_FRAME + 2], 0);
    slot[8 + TQ_PP_FRAME + 2] = 3;
    uint32_t crc = tq_crc32(0, slot, 8 + TQ_REPLAY_RECORD_BYTES);
    for (int k = 0; k < 4; k++)
        slot[8 + TQ_REPLAY_RECORD_BYTES + k] = (uint8_t)(crc >> (8 * k));
    write_and_expect(path, buf, n, "bad_dist", "check 2 failed: entry 45");
}

static void test_log_disagreeing_caught(void **state)
{
    (void)state;
    char path[512], *log;
    size_t n = copy_and_read("bad_log", "log.csv", &log, path, sizeof path);
    /* the last episode "6,240,RET,40,": 39 frames (13 agent steps, one entry fewer) */
    char *row = strstr(log, "\n6,240,");
    assert_non_null(row);
    row[4] = '3', row[5] = '9';
    char *len = strstr(row + 1, ",40,");
    assert_non_null(len);
    len[2] = '9', len[1] = '3';
    write_and_expect(path, log, n, "bad_log", "check 1 failed: log.csv gives 89 replay entries");
}

int main(int argc, char **argv)
{
    (void)argc;
    const char *tq = tqt_program_init(argv[0]);
    snprintf(check, sizeof check, "%.*stools/replay_check",
             (int)(strlen(tq) - strlen("tinyq")), tq);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_clean_run_passes),
        cmocka_unit_test(test_wrong_distance_caught),
        cmocka_unit_test(test_log_disagreeing_caught),
    };
    return cmocka_run_group_tests_name("soak", tests, setup, teardown);
}
