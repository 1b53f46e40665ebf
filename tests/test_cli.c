/* tinyq tests — every subcommand (`tinyq --help` lists them; bench's by name) rejects an
 * unknown option with its usage and an out-of-range value with a message naming the option
 * and the value, each with exit status 2 and nothing on stdout. Table-driven: the table must
 * cover every command `tinyq --help` lists, so a new command without a row fails. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/program.h"
#include "util/tmpdir.h"

static char dir[256];

typedef struct row {
    const char *cmd;   /* the subcommand (and bench's benchmark) */
    const char *range; /* options with an out-of-range value */
    const char *want;  /* what the message must say about it */
} row;

static const row rows[] = {
    {"bench nn", "--batch 33", "invalid value for --batch: '33'"},
    {"bench env", "--steps 0", "invalid value for --steps: '0'"},
    {"bench render", "--steps 0", "invalid value for --steps: '0'"},
    {"bench train", "--steps 0", "invalid value for --steps: '0'"},
    {"bench fx", "--batch 0", "invalid value for --batch: '0'"},
    {"eval", "--model m --episodes 0 --seed 1", "invalid value for --episodes: '0'"},
    /* no "no limit": a greedy policy that stops the car would run forever */
    {"eval", "--model m --episodes 1 --seed 1 --max-steps 0", "--max-steps 0 (no limit) is refused"},
    {"eval", "--model m --episodes 1 --seed 1 --max-steps 100000001",
     "invalid value for --max-steps: '100000001'"},
    {"export", "--xavier 1 --numeric s9 --format c --out x.h", "invalid value for --numeric: 's9'"},
    {"infer", "--model m --input i --kernels turbo", "invalid value for --kernels: 'turbo'"},
    {"learn", "--model m --stacks s --trajectory t --batch 33", "invalid value for --batch: '33'"},
    {"plot", "run --out ''", "invalid value for --out: ''"},
    {"report", "--replay-capacity 7", "invalid value for --replay-capacity: '7'"},
    {"rollout", "--seed -5 --actions a", "invalid value for --seed: '-5'"},
    {"select", "--seed 1 --stages 0 m", "invalid value for --stages: '0'"},
    {"track", "--seed 99999999999999999999", "invalid value for --seed: '99999999999999999999'"},
    {"train", "--episodes 1 --out x --gamma 1.5", "gamma out of range"},
};
#define N_ROWS (sizeof rows / sizeof rows[0])

static int setup(void **state)
{
    (void)state;
    return tqt_tmpdir_make(dir, sizeof dir, "cli");
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

/* runs tinyq ARGS in dir; returns the status; *out and *err what it wrote (free them) */
#define tq(out, err, ...) tqt_run_tinyq_in(dir, "", NULL, out, err, __VA_ARGS__)

static void test_table_covers_every_command(void **state)
{
    (void)state;
    char *out, *err;
    assert_int_equal(tq(&out, &err, "--help"), 0);
    const char *p = strstr(out, "commands:\n");
    assert_non_null(p);
    int n = 0;
    for (p = strchr(p, '\n') + 1; *p == ' '; p = strchr(p, '\n') + 1) {
        char name[32];
        assert_int_equal(sscanf(p, " %31s", name), 1);
        size_t len = strlen(name);
        int found = 0;
        for (size_t k = 0; k < N_ROWS; k++)
            found |= strncmp(rows[k].cmd, name, len) == 0 &&
                     (rows[k].cmd[len] == '\0' || rows[k].cmd[len] == ' ');
        if (!found)
            fail_msg("tinyq --help lists '%s', which has no row in test_cli.c", name);
        n++;
    }
    assert_true(n >= 8);
    free(out);
    free(err);
}

static void test_unknown_option_and_range(void **state)
{
    (void)state;
    for (size_t k = 0; k < N_ROWS; k++) {
        char *out, *err, want[128];
        /* an unknown option: the command's usage */
        int rc = tq(&out, &err, "%s --no-such-option 1", rows[k].cmd);
        snprintf(want, sizeof want, "usage: tinyq %s", rows[k].cmd);
        if (rc != 2 || out[0] != '\0' || !strstr(err, want) || !strstr(err, "--no-such-option"))
            fail_msg("tinyq %s --no-such-option 1: status %d, stdout '%s', stderr '%s' (want "
                     "status 2, '%s' and the option named)",
                     rows[k].cmd, rc, out, err, want);
        free(out);
        free(err);
        /* an out-of-range value: a message naming it */
        rc = tq(&out, &err, "%s %s", rows[k].cmd, rows[k].range);
        snprintf(want, sizeof want, "tinyq %s: ", rows[k].cmd);
        if (rc != 2 || out[0] != '\0' || strncmp(err, want, strlen(want)) != 0 ||
            !strstr(err, rows[k].want))
            fail_msg("tinyq %s %s: status %d, stdout '%s', stderr '%s' (want status 2, '%s')",
                     rows[k].cmd, rows[k].range, rc, out, err, rows[k].want);
        free(out);
        free(err);
    }
}

int main(int argc, char **argv)
{
    (void)argc;
    tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_covers_every_command),
        cmocka_unit_test(test_unknown_option_and_range),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
