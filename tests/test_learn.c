/* tinyq tests — `tinyq learn` (the host twin of the fx training firmware, tools/mcu/learn.h),
 * its data header, bad recorded transitions, the training part of `tinyq report --target
 * cortex-m4`, and missing cross tools. The firmware itself is compared with `tinyq learn` bit
 * for bit by make mcu-check (mcu-train-check). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "tinyq/net_fx.h"
#include "tinyq/safetensors.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

static char dir[256];
static const char *tinyq_bin;
enum { N_ACT = 12, FRAME = 84 * 84 };

/* tinyq ARGS in dir, stdout and stderr captured (free them) */
#define tq(prefix, out, err, ...) tqt_run_tinyq_in(dir, prefix, NULL, out, err, __VA_ARGS__)

#define write_file(name, data, n) tqt_spit(dir, name, data, n)

/* a Xavier network (seed 3), 12 recorded CarRacing steps of seed 5 */
static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(dir, sizeof dir, "learn"))
        return -1;
    float *p = malloc(sizeof(float) * TQ_NET_N_PARAMS);
    size_t cap = tq_st_net_save_size(), len;
    uint8_t *buf = malloc(cap);
    tq_rng rng;
    tq_rng_seed(&rng, 3, 0);
    tq_net_init_f32(p, &rng);
    if (!p || !buf || tq_st_net_save(buf, &len, NULL, p, cap) != TQ_OK)
        return -1;
    write_file("m.safetensors", buf, len);
    free(p);
    free(buf);
    const char actions[] = "3\n3\n3\n3\n0\n1\n3\n3\n2\n4\n3\n1\n";
    write_file("a.txt", actions, sizeof actions - 1);
    char *out = NULL, *err = NULL;
    int rc = tq("", &out, &err, "rollout --seed 5 --actions a.txt --stacks s.f32");
    if (rc == 0)
        write_file("t.csv", out, strlen(out));
    free(out);
    free(err);
    return rc == 0 ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(dir);
    return 0;
}

static uint32_t fnv(uint32_t h, const uint8_t *b, size_t n)
{
    for (size_t i = 0; i < n; i++)
        h = (h ^ b[i]) * 16777619u;
    return h;
}
static uint32_t hash_block(const void *x, size_t elem, size_t n, const int *e)
{
    uint32_t h = 2166136261u;
    const uint8_t *b = x;
    for (size_t i = 0; i < n; i++) { /* little-endian host assumed (x86-64, Arm) */
        h = fnv(h, b + i * elem, elem);
    }
    for (int t = 0; t < TQ_NET_N_TENSORS; t++) {
        int32_t v = e[t];
        h = fnv(h, (const uint8_t *)&v, 4);
    }
    return h;
}

/* The run of learn.h written again here from the core API alone: tinyq learn's data path
 * (model conversion, stacks to frames, the CSV's actions, rewards, done) and its loop must
 * give the same losses and hashes. */
static void test_host_run_matches_core(void **state)
{
    (void)state;
    char *out = NULL, *err = NULL;
    assert_int_equal(tq("", &out, &err, "learn --model m.safetensors --stacks s.f32 "
                                        "--trajectory t.csv --steps 3 --batch 3 --sync 2 "
                                        "--seed 9"), 0);
    /* the model and data, read here */
    char *file;
    long fl = tqt_slurp(dir, "m.safetensors", &file);
    assert_true(fl > 0);
    float *pf = malloc(sizeof(float) * TQ_NET_N_PARAMS);
    assert_int_equal(tq_st_net_load(pf, NULL, (const uint8_t *)file, (size_t)fl), TQ_OK);
    free(file);
    int16_t *params = malloc(2 * TQ_NET_N_PARAMS), *target = malloc(2 * TQ_NET_N_PARAMS),
            *grads = malloc(2 * TQ_NET_N_PARAMS);
    int32_t *m = malloc(4 * TQ_NET_N_PARAMS), *r = malloc(4 * TQ_NET_N_PARAMS);
    void *ws = malloc(tq_net_train_ws_size_fx());
    int16_t *s = malloc(2 * 3 * TQ_NET_IN_SIZE), *s1 = malloc(2 * 3 * TQ_NET_IN_SIZE);
    tq_net_fx_scales sc, tsc, gsc;
    assert_int_equal(tq_net_fx_from_f32(params, &sc, pf), TQ_OK);
    memcpy(target, params, 2 * TQ_NET_N_PARAMS);
    tsc = sc;
    char *stk;
    long sl = tqt_slurp(dir, "s.f32", &stk);
    assert_int_equal(sl, (N_ACT + 1) * TQ_NET_IN_SIZE * 4);
    const float *xs = (const float *)(const void *)stk;
    char *csv;
    assert_true(tqt_slurp(dir, "t.csv", &csv) > 0);
    uint8_t act[N_ACT], done[N_ACT];
    float rew[N_ACT];
    char *line = strchr(csv, '\n') + 1;
    for (int t = 0; t < N_ACT; t++) {
        int step, a, term, trunc, tiles;
        double x, y, ang, vx, vy, rw;
        assert_int_equal(sscanf(line, "%d,%d,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%d", &step, &a, &x, &y,
                                &ang, &vx, &vy, &rw, &tiles, &term, &trunc), 11);
        act[t] = (uint8_t)a;
        done[t] = (uint8_t)term;
        rew[t] = (float)rw;
        line = strchr(line, '\n') + 1;
    }
    free(csv);
    int16_t rq[N_ACT];
    int e_r;
    assert_int_equal(tq_fx16_from_f32(rq, &e_r, rew, N_ACT, 15), TQ_OK);
    tq_net_fx_opt opt;
    tq_net_fx_opt_init(&opt, m, r);
    tq_rng rng;
    tq_rng_seed(&rng, 9, 11);
    tq_net_fx_learn_config cfg = tq_net_fx_learn_default_config();
    char want[4096] = "", *w = want;
    for (int k = 1; k <= 3; k++) {
        uint8_t ba[3], bd[3];
        int16_t br[3];
        for (int i = 0; i < 3; i++) {
            int t = (int)tq_rng_below(&rng, N_ACT);
            for (int j = 0; j < TQ_NET_IN_SIZE; j++) {
                uint8_t g0 = (uint8_t)lrintf(xs[(size_t)t * TQ_NET_IN_SIZE + j] * 255.0f);
                uint8_t g1 = (uint8_t)lrintf(xs[(size_t)(t + 1) * TQ_NET_IN_SIZE + j] * 255.0f);
                tq_net_fx_obs_from_u8(s + i * TQ_NET_IN_SIZE + j, &g0, 1);
                tq_net_fx_obs_from_u8(s1 + i * TQ_NET_IN_SIZE + j, &g1, 1);
            }
            ba[i] = act[t], bd[i] = done[t], br[i] = rq[t];
        }
        tq_net_fx_learn_stats st;
        assert_int_equal(tq_net_learn_fx(&st, params, &sc, &opt, grads, &gsc, ws, &rng, target,
                                         &tsc, s, TQ_NET_FX_OBS_EXP, ba, br, e_r, bd, s1, 3,
                                         &cfg),
                         TQ_OK);
        w += sprintf(w, "step %d loss %ld %d grad_norm %llu %d\n", k, (long)st.loss, st.e_loss,
                     (unsigned long long)st.grad_norm, st.e_grad_norm);
        if (k % 2 == 0) {
            memcpy(target, params, 2 * TQ_NET_N_PARAMS);
            tsc = sc;
        }
    }
    w += sprintf(w, "hash params %08x target %08x adam_m %08x adam_r %08x\n",
                 hash_block(params, 2, TQ_NET_N_PARAMS, sc.e),
                 hash_block(target, 2, TQ_NET_N_PARAMS, tsc.e),
                 hash_block(m, 4, TQ_NET_N_PARAMS, opt.m_scales.e),
                 hash_block(r, 4, TQ_NET_N_PARAMS, opt.r_scales.e));
    const size_t *b = tq_net_fx_bounds();
    w += sprintf(w, "value fc2.bias first %d last %d exp %d\n", params[b[7]],
                 params[b[8] - 1], sc.e[7]);
    /* the steps and hash lines, and the last value line */
    size_t head = strlen(want) - strlen(strrchr(want, 'v'));
    if (strncmp(out, want, head) != 0 || !strstr(out, strrchr(want, 'v')))
        fail_msg("tinyq learn printed\n%s\nexpected\n%s", out, want);
    /* the target sync happened: after step 3 target = params after step 2 != params */
    assert_int_not_equal(hash_block(params, 2, TQ_NET_N_PARAMS, sc.e),
                         hash_block(target, 2, TQ_NET_N_PARAMS, tsc.e));
    free(out), free(err), free(pf), free(params), free(target), free(grads), free(m), free(r);
    free(ws), free(s), free(s1), free(stk);
}

/* --header writes the firmware's data: the model, actions, rewards and the run's constants */
static void test_header(void **state)
{
    (void)state;
    char *out = NULL, *err = NULL;
    assert_int_equal(tq("", &out, &err, "learn --model m.safetensors --stacks s.f32 "
                                        "--trajectory t.csv --steps 5 --batch 7 --sync 3 "
                                        "--header d.h"), 0);
    assert_string_equal(out, "");
    char *h;
    assert_true(tqt_slurp(dir, "d.h", &h) > 0);
    assert_non_null(strstr(h, "#define TQ_TR_N 12\n"));
    assert_non_null(strstr(h, "#define TQ_TR_STEPS 5\n"));
    assert_non_null(strstr(h, "#define TQ_TR_BATCH 7\n"));
    assert_non_null(strstr(h, "#define TQ_TR_SYNC 3\n"));
    assert_non_null(strstr(h, "tq_tr_action[TQ_TR_N] = {\n    3,3,3,3,0,1,3,3,2,4,3,1,\n};"));
    assert_non_null(strstr(h, "tq_tr_init_params[TQ_NET_N_PARAMS] = {"));
    free(h), free(out), free(err);
}

/* recorded transitions of the wrong size or shape: a message naming the file, exit 1, the
 * header that was there untouched */
static void test_bad_transitions(void **state)
{
    (void)state;
    static const char keep[] = "/* an older header */\n";
    char *stk, *csv;
    long sl = tqt_slurp(dir, "s.f32", &stk);
    assert_true(tqt_slurp(dir, "t.csv", &csv) > 0);
    write_file("short.f32", stk, (size_t)sl - 1);            /* not whole stacks */
    write_file("one.f32", stk, (size_t)sl / (N_ACT + 1));   /* a single stack */
    char *more = malloc((size_t)sl + (size_t)sl / (N_ACT + 1));
    memcpy(more, stk, (size_t)sl);
    memcpy(more + sl, stk, (size_t)sl / (N_ACT + 1));
    write_file("more.f32", more, (size_t)sl + (size_t)sl / (N_ACT + 1)); /* one stack too many */
    free(more);
    char *bad = strdup(csv), *row3 = bad;
    for (int i = 0; i < 3; i++)
        row3 = strchr(row3, '\n') + 1;
    row3[2] = '7'; /* row of step 3: action 7 */
    write_file("action7.csv", bad, strlen(bad));
    write_file("nohead.csv", strchr(csv, '\n') + 1, strlen(strchr(csv, '\n') + 1));
    /* the row of step 5 left out: steps 4, 6 */
    char *gap = strdup(csv), *r5 = gap;
    for (int i = 0; i < 5; i++)
        r5 = strchr(r5, '\n') + 1;
    char *r6 = strchr(r5, '\n') + 1;
    memmove(r5, r6, strlen(r6) + 1);
    write_file("gap.csv", gap, strlen(gap));
    free(gap);
    free(bad);
    static const struct {
        const char *stacks, *traj, *want;
    } cases[] = {
        {"short.f32", "t.csv", "is not a positive multiple of one observation stack"},
        {"one.f32", "t.csv", "holds 1 observation stacks: recorded transitions need 2..1001"},
        {"more.f32", "t.csv", "holds 14 observation stacks, so 13 transitions, but t.csv has "
                              "12 steps"},
        {"s.f32", "action7.csv", "action7.csv:4: the action is not a discrete action 0..4"},
        {"s.f32", "nohead.csv", "nohead.csv:1: not a tinyq rollout trajectory"},
        {"s.f32", "gap.csv", "gap.csv:6: the step column is not the next step number"},
        {"s.f32", "missing.csv", "cannot open missing.csv"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        write_file("d.h", keep, sizeof keep - 1);
        char *out = NULL, *err = NULL;
        int rc = tq("", &out, &err, "learn --model m.safetensors --stacks %s --trajectory %s "
                                    "--header d.h", cases[i].stacks, cases[i].traj);
        if (rc != 1 || !strstr(err, cases[i].want) || strncmp(err, "tinyq learn: ", 13) != 0)
            fail_msg("case %zu: status %d, stderr '%s' (want '%s')", i, rc, err, cases[i].want);
        assert_string_equal(out, "");
        char *h;
        tqt_slurp(dir, "d.h", &h);
        assert_string_equal(h, keep);
        free(h), free(out), free(err);
    }
    free(stk), free(csv);
}

/* the training part of the Cortex-M4 report: state bytes and instructions of a learn step
 * measured under QEMU (a small batch here to keep it quick); a missing QEMU is named */
static void test_report_training(void **state)
{
    (void)state;
    char *out = NULL, *err = NULL;
    int rc = tq("", &out, &err, "report --model m.safetensors --target cortex-m4 --calib s.f32 "
                                "--trajectory t.csv --train-batch 2");
    if (rc != 0)
        fail_msg("report failed: %s", err);
    char want[256];
    snprintf(want, sizeof want, "train_state params_bytes %d target_bytes %d grads_bytes %d "
             "adam_m_bytes %d adam_r_bytes %d workspace_bytes %zu", 2 * TQ_NET_N_PARAMS,
             2 * TQ_NET_N_PARAMS, 2 * TQ_NET_N_PARAMS, 4 * TQ_NET_N_PARAMS, 4 * TQ_NET_N_PARAMS,
             tq_net_train_ws_size_fx());
    assert_non_null(strstr(out, want));
    assert_non_null(strstr(out, "batch 2 transitions 12 (recorded"));
    static const char *const ph[7] = {"target_forward", "td_target", "forward", "loss",
                                      "backward", "clip", "adam"};
    double sum = 0.0, fwd = 0.0;
    for (int i = 0; i < 7; i++) {
        char key[64];
        snprintf(key, sizeof key, "train_phase %s instructions ", ph[i]);
        const char *p = strstr(out, key);
        assert_non_null(p);
        double v = atof(p + strlen(key));
        assert_true(v > 0.0);
        sum += v;
        fwd = i == 2 ? v : fwd;
    }
    const char *p = strstr(out, "mcu_learn_step_instructions ");
    assert_non_null(p);
    double step = atof(p + 28);
    printf("learn step at batch 2: %.0f instructions, phases %.0f, forward %.0f\n", step, sum,
           fwd);
    /* a forward does at least one instruction per MAC (2 x 2,966,784 MACs), and the phases
     * timed one by one add up to about the whole step (another batch: a few % apart) */
    assert_true(fwd > 2.0 * 2966784.0);
    assert_true(fabs(sum - step) < 0.1 * step);
    assert_non_null(strstr(out, "\nmcu_forward_instructions "));
    free(out), free(err);
    /* no QEMU on the PATH: the cross compiler and size are there */
    char bin[512], cmd[2048];
    snprintf(bin, sizeof bin, "%s/bin", dir);
    snprintf(cmd, sizeof cmd, "mkdir -p '%s' && ln -sf \"$(command -v arm-none-eabi-gcc)\" '%s/' "
             "&& ln -sf \"$(command -v arm-none-eabi-size)\" '%s/'", bin, bin, bin);
    assert_int_equal(system(cmd), 0);
    char prefix[700];
    snprintf(prefix, sizeof prefix, "PATH='%s'", bin);
    rc = tq(prefix, &out, &err, "report --model m.safetensors --target cortex-m4 --calib s.f32");
    assert_int_equal(rc, 1);
    if (!strstr(err, "tinyq report: qemu-system-arm not found"))
        fail_msg("stderr: %s", err);
    free(out), free(err);
}

/* make's training check without the cross compiler or QEMU: an error naming the package */
static void test_make_without_tools(void **state)
{
    (void)state;
    char build[1024], cmd[4096], path[1100];
    snprintf(build, sizeof build, "%s", tinyq_bin); /* BUILD/tinyq */
    *strrchr(build, '/') = '\0';
    snprintf(path, sizeof path, "%s/make.txt", dir);
    static const char *const vars[2] = {"ARM_CC=tq-no-such-gcc", "QEMU_ARM=tq-no-such-qemu"};
    static const char *const want[2] = {"tq-no-such-gcc not found (Debian: gcc-arm-none-eabi",
                                        "tq-no-such-qemu not found (Debian: qemu-system-arm)"};
    for (int i = 0; i < 2; i++) {
        snprintf(cmd, sizeof cmd, "MAKEFLAGS= make -s --no-print-directory BUILD='%s' %s "
                 "mcu-train-check >'%s' 2>&1", build, vars[i], path);
        int rc = system(cmd);
        assert_true(rc != -1 && WIFEXITED(rc) && WEXITSTATUS(rc) != 0);
        char *out;
        tqt_slurp_path(path, &out);
        if (!strstr(out, want[i]))
            fail_msg("make mcu-train-check said: %s", out);
        free(out);
    }
}

int main(int argc, char **argv)
{
    (void)argc;
    tinyq_bin = tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_host_run_matches_core),
        cmocka_unit_test(test_header),
        cmocka_unit_test(test_bad_transitions),
        cmocka_unit_test(test_report_training),
        cmocka_unit_test(test_make_without_tools),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
