/* tinyq tests — `tinyq select`: the staged choice among models by validation tracks. Each
 * stage's mean is the mean `tinyq eval` prints for the same model and tracks; the models kept
 * for a stage are the best so far by their mean over all tracks run; the incumbent runs every
 * stage and is replaced only by a higher mean over the same tracks; bad input (a model file
 * that cannot be read, a --keep that does not fit the stages) is refused before any episode,
 * with a message and nothing on stdout. The models: the published one (tools/models), two
 * untrained networks (tinyq export --xavier) and the published one in fixed point (an fx
 * model: the evaluation agent re-made for another numeric format and back). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "util/program.h"
#include "util/tmpdir.h"

static char dir[256], published[1024];

#define STEPS "--max-steps 120"
/* long enough for the published model to pull away from untrained networks (at 120 frames an
 * untrained one that only accelerates scores as much) */
#define STEPS_LONG "--max-steps 250"

static int setup(void **state)
{
    (void)state;
    char cwd[768];
    assert_non_null(getcwd(cwd, sizeof cwd));
    snprintf(published, sizeof published, "%s/tools/models/carracing-dqn.safetensors", cwd);
    return tqt_tmpdir_make(dir, sizeof dir, "select");
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

#define tq(out, err, ...) tqt_run_tinyq_in(dir, "", NULL, out, err, __VA_ARGS__)

/* the score_mean `tinyq eval` prints for model on n tracks from seed, as text (32 bytes) */
static void eval_mean_steps(char *mean, const char *model, int n, long seed, const char *steps)
{
    char *out, *err;
    assert_int_equal(tq(&out, &err, "eval --model '%s' --episodes %d --seed %ld %s", model, n,
                        seed, steps),
                     0);
    const char *p = strstr(out, "score_mean ");
    assert_non_null(p);
    assert_int_equal(sscanf(p, "score_mean %31s", mean), 1);
    free(out);
    free(err);
}

static void eval_mean(char *mean, size_t cap, const char *model, int n, long seed)
{
    assert_true(cap >= 32);
    eval_mean_steps(mean, model, n, seed, STEPS);
}

/* the line of stage `stage` for model (NULL if none); its mean and total mean as text */
static const char *stage_line(const char *out, int stage, const char *model, char *mean,
                              char *total)
{
    char head[64];
    snprintf(head, sizeof head, "stage %d seeds ", stage);
    for (const char *p = out; (p = strstr(p, head)) != NULL; p++) {
        const char *eol = strchr(p, '\n');
        const char *m = strstr(p, " model ");
        if (!m || (eol && m > eol))
            continue;
        m += 7;
        size_t len = strlen(model);
        if (strncmp(m, model, len) != 0 || m[len] != ' ')
            continue;
        assert_int_equal(sscanf(m + len, " mean %31s total_mean %31s", mean, total), 2);
        return p;
    }
    return NULL;
}

static int count_lines(const char *out, const char *head)
{
    int n = 0;
    for (const char *p = out; (p = strstr(p, head)) != NULL; p++)
        n += p == out || p[-1] == '\n';
    return n;
}

static void make_models(void)
{
    char *out, *err;
    assert_int_equal(tq(&out, &err, "export --xavier 1 --numeric f32 --format safetensors "
                                    "--out x1.safetensors"),
                     0);
    free(out), free(err);
    assert_int_equal(tq(&out, &err, "export --xavier 2 --numeric f32 --format safetensors "
                                    "--out x2.safetensors"),
                     0);
    free(out), free(err);
    assert_int_equal(tq(&out, &err, "export --model '%s' --numeric fx --format safetensors "
                                    "--out pub-fx.safetensors",
                        published),
                     0);
    free(out), free(err);
}

static void test_stages_follow_eval(void **state)
{
    (void)state;
    make_models();
    const char *models[4] = {"x1.safetensors", "x2.safetensors", published, "pub-fx.safetensors"};
    char *out, *err;
    assert_int_equal(tq(&out, &err, "select --seed 5000000 --stages 2,1 --keep 2 " STEPS
                                    " x1.safetensors x2.safetensors '%s' pub-fx.safetensors",
                        published),
                     0);
    assert_int_equal(count_lines(out, "stage 1 "), 4);
    assert_int_equal(count_lines(out, "stage 2 "), 2);
    double m1[4];
    for (int i = 0; i < 4; i++) { /* stage 1: every model, eval's mean on the same tracks */
        char mean[32], total[32], want[32];
        assert_non_null(stage_line(out, 1, models[i], mean, total));
        eval_mean(want, sizeof want, models[i], 2, 5000000);
        assert_string_equal(mean, want);
        assert_string_equal(total, want);
        m1[i] = atof(mean);
    }
    /* stage 2: the two best of stage 1 (ties: the earlier), on track 5000002 */
    int best = 0, second = -1;
    for (int i = 1; i < 4; i++)
        if (m1[i] > m1[best])
            best = i;
    for (int i = 0; i < 4; i++)
        if (i != best && (second < 0 || m1[i] > m1[second]))
            second = i;
    double total2[4] = {0};
    for (int i = 0; i < 4; i++) {
        char mean[32], total[32];
        const char *line = stage_line(out, 2, models[i], mean, total);
        if (i != best && i != second) {
            assert_null(line);
            continue;
        }
        assert_non_null(line);
        char want[32];
        eval_mean(want, sizeof want, models[i], 1, 5000002);
        assert_string_equal(mean, want);
        eval_mean(want, sizeof want, models[i], 3, 5000000);
        assert_string_equal(total, want);
        total2[i] = atof(total);
    }
    const int w = total2[best] >= total2[second] ? best : second;
    char want[1200];
    snprintf(want, sizeof want, "winner %s total_mean ", models[w]);
    assert_non_null(strstr(out, want));
    assert_null(strstr(out, "incumbent")); /* none given: no comparison */
    free(out);
    free(err);
}

static void test_incumbent(void **state)
{
    (void)state;
    make_models();
    char *out, *err;
    /* the published model defends against two untrained networks: kept */
    assert_int_equal(tq(&out, &err, "select --seed 5000000 --stages 2,1 --keep 1 --incumbent '%s' "
                                    STEPS_LONG " x1.safetensors x2.safetensors",
                        published),
                     0);
    assert_int_equal(count_lines(out, "stage 1 "), 3);
    assert_int_equal(count_lines(out, "stage 2 "), 2); /* one candidate and the incumbent */
    double wm = 0, im = 0, d = 0, se = -1;
    const char *p = strstr(out, "winner ");
    assert_non_null(p);
    assert_non_null(p = strstr(p, "total_mean "));
    assert_int_equal(sscanf(p, "total_mean %lf", &wm), 1);
    assert_non_null(p = strstr(out, "incumbent "));
    assert_non_null(p = strstr(p, "total_mean "));
    assert_int_equal(sscanf(p, "total_mean %lf", &im), 1);
    assert_non_null(p = strstr(out, "paired_difference "));
    assert_int_equal(sscanf(p, "paired_difference %lf stderr %lf", &d, &se), 2);
    char want[32];
    eval_mean_steps(want, published, 3, 5000000, STEPS_LONG);
    assert_true(im == atof(want));
    assert_true(im > wm);
    assert_true(d < 0 && se >= 0);
    assert_true(d - (wm - im) < 1e-3 && (wm - im) - d < 1e-3);
    assert_non_null(strstr(out, "result keeps\n"));
    free(out);
    free(err);
    /* an untrained incumbent loses to the published model */
    assert_int_equal(tq(&out, &err, "select --seed 5000000 --stages 1,1 --keep 1 --incumbent "
                                    "x1.safetensors " STEPS_LONG " x2.safetensors '%s'",
                        published),
                     0);
    assert_non_null(strstr(out, "result replaces\n"));
    free(out);
    free(err);
}

static void test_bad_input(void **state)
{
    (void)state;
    make_models();
    char *out, *err;
    /* a model that cannot be read, last on the line: named, and no episode run */
    assert_int_equal(tq(&out, &err, "select --seed 1 " STEPS " x1.safetensors no-such.safetensors"),
                     1);
    assert_string_equal(out, "");
    assert_non_null(strstr(err, "tinyq select: "));
    assert_non_null(strstr(err, "no-such.safetensors"));
    free(out), free(err);
    const char *bad[][2] = {
        {"--seed 1 --stages 10,10 --keep 3,2 x1.safetensors", "--keep gives 2 number(s) for 2"},
        {"--seed 1 --stages 1,1,1 --keep 1,2 x1.safetensors", "--keep must not grow"},
        {"--seed 1 --stages 1,,1 x1.safetensors", "invalid value for --stages: '1,,1'"},
        {"--seed 1 --stages 1,1,1,1,1,1,1,1,1 x1.safetensors", "invalid value for --stages"},
        {"--seed 18446744073709551615 x1.safetensors", "passes the last seed"},
        {"--stages 1 x1.safetensors", "--seed S and at least one MODEL are required"},
        {"--seed 1", "--seed S and at least one MODEL are required"},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        int rc = tq(&out, &err, "select %s", bad[k][0]);
        if (rc != 2 || out[0] != '\0' || !strstr(err, bad[k][1]))
            fail_msg("tinyq select %s: status %d, stdout '%s', stderr '%s' (want 2, '%s')",
                     bad[k][0], rc, out, err, bad[k][1]);
        free(out), free(err);
    }
}

int main(int argc, char **argv)
{
    (void)argc;
    tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stages_follow_eval),
        cmocka_unit_test(test_incumbent),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests_name("select", tests, setup, teardown);
}
