/* tinyq tests — `tinyq infer` end to end (the program next to this test's directory:
 * BUILD/tinyq for BUILD/tests/test_infer), `tinyq report`, the usage of every command, and
 * the program's file helpers (tools/tinyq/fileio.c, linked into the tests). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <dirent.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../tools/tinyq/fileio.h"
#include "tinyq/exec.h"
#include "tinyq/net.h"
#include "tinyq/rng.h"
#include "tinyq/safetensors.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

#define SAMPLE_BYTES ((size_t)TQ_NET_IN_SIZE * 4)

static const char *tinyq_bin; /* BUILD/tinyq, set from argv[0] in main */
static char tmp_dir[256];
static float *params;        /* the network written to model.safetensors */

static void path_in_tmp(char *out, size_t cap, const char *name)
{
    snprintf(out, cap, "%s/%s", tmp_dir, name);
}

static void write_bytes(const char *name, const void *data, size_t n)
{
    char path[512], err[512];
    path_in_tmp(path, sizeof path, name);
    if (tq_file_write_atomic(err, path, data, n, sizeof err) != TQ_OK)
        fail_msg("%s", err);
}

/* Runs `tinyq ARGS`; stdout and stderr into *out, *err (free them). prefix goes before the
 * program (e.g. "cat x |"). Returns the exit status. */
static int run_tinyq(char **out, char **err, const char *prefix, const char *args)
{
    int rc = tqt_run_tinyq(tmp_dir, prefix, args, NULL, out, err);
    assert_true(rc >= 0);
    assert_non_null(*out);
    assert_non_null(*err);
    return rc;
}

/* `tinyq infer ARGS` */
static int run_infer(char **out, char **err, const char *prefix, const char *args)
{
    size_t cap = strlen(args) + 8;
    char *a = malloc(cap);
    assert_non_null(a);
    snprintf(a, cap, "infer %s", args);
    int rc = run_tinyq(out, err, prefix, a);
    free(a);
    return rc;
}

/* n samples of uniform [0, 1) gray values, little-endian */
static uint8_t *make_input(size_t n, uint64_t seed)
{
    uint8_t *b = malloc(n * SAMPLE_BYTES + 1);
    assert_non_null(b);
    tq_rng r;
    tq_rng_seed(&r, seed, 3);
    for (size_t i = 0; i < n * (size_t)TQ_NET_IN_SIZE; i++) {
        float v = tq_rng_f32(&r);
        uint32_t u;
        memcpy(&u, &v, 4);
        for (int k = 0; k < 4; k++)
            b[4 * i + (size_t)k] = (uint8_t)(u >> (8 * k));
    }
    return b;
}

static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(tmp_dir, sizeof tmp_dir, "infer") != 0)
        return -1;
    params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *params);
    if (!params)
        return -1;
    tq_rng r;
    tq_rng_seed(&r, 2024, 0);
    tq_net_init_f32(params, &r);
    for (size_t i = 0; i < TQ_NET_N_PARAMS; i++) /* non-zero biases too */
        if (params[i] == 0.0f)
            params[i] = 0.01f * (tq_rng_f32(&r) - 0.5f);
    size_t size = tq_st_net_save_size(), written;
    uint8_t *buf = malloc(size);
    if (!buf || tq_st_net_save(buf, &written, NULL, params, size) != TQ_OK)
        return -1;
    char path[512], err[512];
    path_in_tmp(path, sizeof path, "model.safetensors");
    tq_status st = tq_file_write_atomic(err, path, buf, written, sizeof err);
    free(buf);
    struct stat sb;
    if (stat(tinyq_bin, &sb) != 0) {
        fprintf(stderr, "test_infer: %s not found (build the program first: make test does)\n",
                tinyq_bin);
        return -1;
    }
    return st == TQ_OK ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    tqt_tmpdir_remove(tmp_dir);
    free(params);
    return 0;
}

/* ---- tinyq infer ------------------------------------------------------------------------ */

/* each line is the in-process batch-1 forward, printed %.9g, then the first argmax */
/* the lines `tinyq infer` must print for the n samples of in: the library's batch-1 forward
 * with ex, "%.9g " per Q-value, then the greedy action */
static void expected_lines(char *want, size_t size, const uint8_t *in, size_t n,
                           const tq_exec *ex)
{
    float *infer_ws = malloc(tq_net_infer_ws_size_f32() * sizeof *infer_ws);
    float *x = malloc(SAMPLE_BYTES);
    assert_non_null(infer_ws);
    assert_non_null(x);
    size_t len = 0;
    want[0] = '\0';
    for (size_t s = 0; s < n; s++) {
        memcpy(x, in + s * SAMPLE_BYTES, SAMPLE_BYTES); /* little-endian host assumed here */
        float q[TQ_NET_N_ACTIONS];
        assert_int_equal(tq_net_infer_ex_f32(q, infer_ws, params, x, ex), TQ_OK);
        int best = 0;
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
            len += (size_t)snprintf(want + len, size - len, "%.9g ", (double)q[a]);
            if (q[a] > q[best])
                best = a;
        }
        len += (size_t)snprintf(want + len, size - len, "%d\n", best);
    }
    free(infer_ws);
    free(x);
}

static void test_infer_matches_forward(void **state)
{
    (void)state;
    const size_t n = 3;
    uint8_t *in = make_input(n, 7);
    write_bytes("in3.f32", in, n * SAMPLE_BYTES);
    char *out, *err, args[1200], want[4096] = "";
    snprintf(args, sizeof args, "--model '%s/model.safetensors' --input '%s/in3.f32'", tmp_dir,
             tmp_dir);
    assert_int_equal(run_infer(&out, &err, "", args), 0);
    assert_string_equal(err, "");
    expected_lines(want, sizeof want, in, n, NULL);
    assert_string_equal(out, want);
    free(out);
    free(err);
    /* the same samples through a pipe (size unknown up front) */
    char prefix[600];
    snprintf(prefix, sizeof prefix, "cat '%s/in3.f32' |", tmp_dir);
    snprintf(args, sizeof args, "--model '%s/model.safetensors' --input /dev/stdin", tmp_dir);
    assert_int_equal(run_infer(&out, &err, prefix, args), 0);
    assert_string_equal(out, want);
    free(out);
    free(err);
    /* --kernels fast: the program's lines are the library's fast batch-1 forward */
    tq_exec fast;
    assert_int_equal(tq_exec_init(&fast, TQ_KERNELS_FAST, 1, NULL, NULL), TQ_OK);
    expected_lines(want, sizeof want, in, n, &fast);
    snprintf(args, sizeof args,
             "--model '%s/model.safetensors' --input '%s/in3.f32' --kernels fast", tmp_dir,
             tmp_dir);
    assert_int_equal(run_infer(&out, &err, "", args), 0);
    assert_string_equal(out, want);
    free(out);
    free(err);
    /* TQ_ISA=generic (threads.h): the library's fast forward without the x86 kernels; an
     * unknown name is refused */
    fast.isa = TQ_ISA_GENERIC;
    expected_lines(want, sizeof want, in, n, &fast);
    assert_int_equal(run_infer(&out, &err, "TQ_ISA=generic", args), 0);
    assert_string_equal(out, want);
    free(out);
    free(err);
    assert_int_equal(run_infer(&out, &err, "TQ_ISA=avx1", args), 2);
    assert_non_null(strstr(err, "tinyq infer: invalid value for TQ_ISA: 'avx1'"));
    assert_string_equal(out, "");
    free(out);
    free(err);
    free(in);
}

static void expect_refused(const char *prefix, const char *input_name, const char *msg)
{
    char *out, *err, args[1200];
    snprintf(args, sizeof args, "--model '%s/model.safetensors' --input %s", tmp_dir, input_name);
    assert_int_equal(run_infer(&out, &err, prefix, args), 1);
    if (!strstr(err, msg))
        fail_msg("stderr \"%s\" lacks \"%s\"", err, msg);
    assert_string_equal(out, "");
    free(out);
    free(err);
}

static void test_infer_refuses_bad_input_size(void **state)
{
    (void)state;
    uint8_t *in = make_input(2, 1);
    char name[600], msg[200];
    write_bytes("bad.f32", in, 2 * SAMPLE_BYTES - 4);
    snprintf(name, sizeof name, "'%s/bad.f32'", tmp_dir);
    snprintf(msg, sizeof msg, "bad.f32: %zu bytes is not a positive multiple of one sample "
             "(4x84x84 float32 = 112896 bytes)", 2 * SAMPLE_BYTES - 4);
    expect_refused("", name, msg);
    write_bytes("empty.f32", in, 0);
    snprintf(name, sizeof name, "'%s/empty.f32'", tmp_dir);
    expect_refused("", name, "empty.f32: 0 bytes is not a positive multiple");
    /* through a pipe: found at the end; a trailing partial sample is still refused */
    char prefix[600];
    snprintf(prefix, sizeof prefix, "head -c %zu '%s/bad.f32' |", SAMPLE_BYTES + 10, tmp_dir);
    char *out, *err, args[1200];
    snprintf(args, sizeof args, "--model '%s/model.safetensors' --input /dev/stdin", tmp_dir);
    assert_int_equal(run_infer(&out, &err, prefix, args), 1);
    assert_non_null(strstr(err, "112906 bytes is not a positive multiple of one sample"));
    free(out);
    free(err);
    free(in);
}

static void test_infer_refuses_nonfinite_input(void **state)
{
    (void)state;
    uint8_t *in = make_input(2, 2);
    uint8_t *v = in + SAMPLE_BYTES + 4 * 5; /* sample 1, element 5 = +inf */
    v[0] = 0, v[1] = 0, v[2] = 0x80, v[3] = 0x7f;
    write_bytes("inf.f32", in, 2 * SAMPLE_BYTES);
    char name[600];
    snprintf(name, sizeof name, "'%s/inf.f32'", tmp_dir);
    char *out, *err, args[1200];
    snprintf(args, sizeof args, "--model '%s/model.safetensors' --input %s", tmp_dir, name);
    assert_int_equal(run_infer(&out, &err, "", args), 1);
    assert_non_null(strstr(err, "inf.f32: sample 1, element 5 is not finite"));
    assert_non_null(strchr(out, '\n')); /* sample 0 was fine and printed */
    assert_ptr_equal(strchr(out, '\n'), out + strlen(out) - 1);
    free(out);
    free(err);
    free(in);
}

static void test_infer_refuses_bad_model(void **state)
{
    (void)state;
    uint8_t *in = make_input(1, 3);
    write_bytes("in1.f32", in, SAMPLE_BYTES);
    char model[512], errbuf[512];
    path_in_tmp(model, sizeof model, "model.safetensors");
    uint8_t *m;
    size_t n;
    assert_int_equal(tq_file_read(&m, &n, errbuf, model, 1 << 24, sizeof errbuf), TQ_OK);
    write_bytes("trunc.safetensors", m, n - 1);
    char *hit = NULL;
    for (size_t i = 0; i + 18 < n && !hit; i++)
        if (memcmp(m + i, "\"shape\":[256,2592]", 18) == 0)
            hit = (char *)m + i;
    assert_non_null(hit);
    hit[16] = '1';
    write_bytes("shape.safetensors", m, n);
    free(m);

    static const struct {
        const char *model, *msg;
    } cases[] = {
        {"shape.safetensors", "tinyq infer: %s/shape.safetensors: tensor 'fc1.weight': shape "
                              "[256, 2591] expected [256, 2592]\n"},
        {"trunc.safetensors", "tinyq infer: %s/trunc.safetensors: tensor 'fc2.bias': "
                              "data_offsets [2709696, 2709716] past the end of the 2709715-byte "
                              "data section (truncated file?)\n"},
        {"nothere.safetensors", "tinyq infer: %s/nothere.safetensors: No such file or "
                                "directory\n"},
        {".", "tinyq infer: %s/.: is a directory\n"},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        char *out, *err, args[1200], want[1200];
        snprintf(args, sizeof args, "--model '%s/%s' --input '%s/in1.f32'", tmp_dir,
                 cases[k].model, tmp_dir);
        snprintf(want, sizeof want, cases[k].msg, tmp_dir);
        assert_int_equal(run_infer(&out, &err, "", args), 1);
        assert_string_equal(err, want);
        assert_string_equal(out, "");
        free(out);
        free(err);
    }
    free(in);
}

static void test_infer_usage_errors(void **state)
{
    (void)state;
    /* each refusal names the problem, then shows the usage */
    static const char *const bad[][2] = {
        {"", "tinyq infer: missing --model FILE\n"},
        {"--model x", "tinyq infer: missing --input FILE\n"},
        {"--input x", "tinyq infer: missing --model FILE\n"},
        {"--model x --input y z", "tinyq infer: unexpected argument 'z'\n"},
        {"--bogus", "unrecognized option '--bogus'"},
        {"--model", "option '--model' requires an argument"},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        char *out, *err;
        assert_int_equal(run_infer(&out, &err, "", bad[k][0]), 2);
        if (!strstr(err, bad[k][1]))
            fail_msg("infer %s: stderr \"%s\" lacks \"%s\"", bad[k][0], err, bad[k][1]);
        assert_non_null(strstr(err, "usage: tinyq infer --model FILE --input FILE"));
        assert_string_equal(out, "");
        free(out);
        free(err);
    }
    char *out, *err;
    assert_int_equal(run_infer(&out, &err, "", "--help"), 0);
    assert_non_null(strstr(out, "usage: tinyq infer"));
    free(out);
    free(err);
}

/* ---- the other non-simulator commands: report, bench (usage only), the dispatcher -------- */

/* `tinyq ARGS` exits with rc; stdout (or stderr when rc != 0) contains want */
static void expect_run(const char *args, int rc, const char *want)
{
    char *out, *err;
    assert_int_equal(run_tinyq(&out, &err, "", args), rc);
    const char *where = rc == 0 ? out : err;
    if (!strstr(where, want))
        fail_msg("tinyq %s: %s \"%s\" lacks \"%s\"", args, rc == 0 ? "stdout" : "stderr",
                 where, want);
    if (rc == 0)
        assert_string_equal(err, "");
    else
        assert_string_equal(out, ""); /* errors go to stderr only */
    free(out);
    free(err);
}

/* tinyq report prints the pinned memory map (tests/test_net.c) and the README's totals */
static void test_report(void **state)
{
    (void)state;
    static const char *const lines[] = {
        "network_params 677429\n",          "max_batch 32\n",
        "params_bytes 2709716\n",           "grads_bytes 2709716\n",
        "adam_bytes 5419432\n",             "activations_bytes_batch32 1183744\n",
        "scratch_bytes_batch32 2100768\n",  "activations_bytes_batch1 36992\n",
        "scratch_bytes_batch1 45056\n",     "train_total_bytes 16833092\n",
        "infer_total_bytes 2791764\n",      "tensor fc1.weight 256x2592 12336 663552\n",
    };
    for (size_t k = 0; k < sizeof lines / sizeof lines[0]; k++)
        expect_run("report", 0, lines[k]);
    expect_run("report --help", 0, "usage: tinyq report");
    expect_run("report --bogus", 2, "tinyq report: unknown option '--bogus'");
    expect_run("report extra", 2, "tinyq report: unexpected argument 'extra'");
}

/* every subcommand and benchmark has --help; bad usage names the problem and exits 2 (the
 * benchmarks themselves are not run) */
static void test_usage_of_every_command(void **state)
{
    (void)state;
    static const char *const cmds[] = {"bench", "infer", "report", "rollout", "track",
                                       "bench env", "bench render", "bench nn", "bench fx"};
    for (size_t k = 0; k < sizeof cmds / sizeof cmds[0]; k++) {
        char args[64], want[64];
        snprintf(args, sizeof args, "%s --help", cmds[k]);
        snprintf(want, sizeof want, "usage: tinyq %s", cmds[k]);
        expect_run(args, 0, want);
    }
    expect_run("--help", 0, "usage: tinyq <command>");
    /* the command list is alphabetical */
    char *out, *err;
    assert_int_equal(run_tinyq(&out, &err, "", "--help"), 0);
    const char *line = strstr(out, "commands:\n");
    assert_non_null(line);
    char prev[32] = "";
    int n = 0;
    for (line = strchr(line, '\n') + 1; *line == ' '; line = strchr(line, '\n') + 1, n++) {
        char name[32];
        assert_int_equal(sscanf(line, "%31s", name), 1);
        if (strcmp(prev, name) >= 0)
            fail_msg("tinyq --help lists '%s' after '%s'", name, prev);
        snprintf(prev, sizeof prev, "%s", name);
    }
    assert_true(n >= 5);
    free(out);
    free(err);
    expect_run("", 2, "usage: tinyq <command>");
    expect_run("", 2, "tinyq: missing the command");
    expect_run("bench", 2, "tinyq bench: missing the benchmark to run");
    expect_run("nosuch", 2, "tinyq: unknown command 'nosuch'");
    expect_run("bench", 2, "usage: tinyq bench <what>");
    expect_run("bench nosuch", 2, "tinyq bench: unknown benchmark 'nosuch'");
    expect_run("bench nn --iters", 2, "tinyq bench nn: option '--iters' requires a value");
    expect_run("bench nn --iters 0", 2, "invalid value for --iters: '0'");
    expect_run("bench nn --iters 5x", 2, "invalid value for --iters: '5x'");
    expect_run("bench nn --bogus", 2, "tinyq bench nn: unknown option '--bogus'");
    expect_run("bench nn 5", 2, "tinyq bench nn: unexpected argument '5'");
    expect_run("bench env 5", 2, "tinyq bench env: unexpected argument '5'");
    expect_run("bench render 5", 2, "tinyq bench render: unexpected argument '5'");
    expect_run("bench env --bogus", 2, "tinyq bench env: unrecognized option '--bogus'");
    expect_run("bench env --envs 0", 2, "tinyq bench env: invalid value for --envs: '0'");
    expect_run("bench env --threads 17", 2,
               "tinyq bench env: invalid value for --threads: '17'");
    /* E environments on each of T threads: E * T * N steps in all, every one counted */
    expect_run("bench env --steps 3 --envs 2 --threads 2 --no-render", 0, "env_steps 12\n");
    expect_run("bench env --steps 3 --envs 2 --threads 2 --no-render", 0, "env_resets 4\n");
    expect_run("bench nn --kernels avx", 2,
               "tinyq bench nn: invalid value for --kernels: 'avx' (ref or fast)");
    expect_run("bench nn --kernels", 2, "tinyq bench nn: option '--kernels' requires a value");
    expect_run("bench nn --threads 0", 2, "invalid value for --threads: '0'");
    expect_run("bench nn --threads 99", 2, "invalid value for --threads: '99'");
    expect_run("bench nn --batch 0", 2, "invalid value for --batch: '0'");
    expect_run("bench nn --threads 2 --kernels ref", 2,
               "tinyq bench nn: --threads 2 needs --kernels fast");
    /* two threads (the forwards side by side, as training runs them, then the rest split):
     * the last step's loss has the bits of one thread's */
    {
        char *o1, *o2, *e1, *e2;
        assert_int_equal(run_tinyq(&o1, &e1, "", "bench nn --threads 1 --iters 3"), 0);
        assert_int_equal(run_tinyq(&o2, &e2, "", "bench nn --threads 2 --iters 3"), 0);
        const char *l1 = strstr(o1, "train_loss "), *l2 = strstr(o2, "train_loss ");
        assert_non_null(l1);
        assert_non_null(l2);
        size_t n1 = strcspn(l1, "\n"), n2 = strcspn(l2, "\n");
        if (n1 != n2 || memcmp(l1, l2, n1) != 0)
            fail_msg("bench nn: 1 thread %.*s, 2 threads %.*s", (int)n1, l1, (int)n2, l2);
        free(o1), free(o2), free(e1), free(e2);
    }
    expect_run("bench fx --steps", 2, "tinyq bench fx: option '--steps' requires a value");
    expect_run("bench fx --steps 0", 2, "invalid value for --steps: '0'");
    expect_run("bench fx --batch 33", 2, "invalid value for --batch: '33'");
    expect_run("bench fx --seed -1", 2, "invalid value for --seed: '-1'");
    expect_run("bench fx --bogus", 2, "tinyq bench fx: unknown option '--bogus'");
    expect_run("bench fx 5", 2, "tinyq bench fx: unexpected argument '5'");
    expect_run("infer --kernels x --model m --input i", 2,
               "tinyq infer: invalid value for --kernels: 'x' (ref or fast)");
    /* option numbers are parsed strictly (main.c): no sign or space before a u64 */
    expect_run("track --seed ' -1'", 2, "invalid value for --seed: ' -1'");
    expect_run("track --seed -1", 2, "invalid value for --seed: '-1'");
    expect_run("track --seed +1", 2, "invalid value for --seed: '+1'");
    expect_run("track --seed 18446744073709551616", 2, "invalid value for --seed");
    expect_run("bench nn --iters ' 5'", 2, "invalid value for --iters: ' 5'");
}

/* ---- fileio ----------------------------------------------------------------------------- */

static int count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            n++;
    closedir(d);
    return n;
}

static void test_file_read_limits(void **state)
{
    (void)state;
    char dir[512], path[600], err[512];
    uint8_t *d;
    size_t n;
    path_in_tmp(dir, sizeof dir, "fileio");
    assert_int_equal(mkdir(dir, 0777), 0);
    snprintf(path, sizeof path, "%s/hundred", dir);
    uint8_t bytes[100];
    for (int i = 0; i < 100; i++)
        bytes[i] = (uint8_t)i;
    assert_int_equal(tq_file_write_atomic(err, path, bytes, 100, sizeof err), TQ_OK);
    assert_int_equal(tq_file_read(&d, &n, err, path, 100, sizeof err), TQ_OK);
    assert_int_equal(n, 100);
    assert_memory_equal(d, bytes, 100);
    free(d);
    assert_int_equal(tq_file_read(&d, &n, err, path, 99, sizeof err), TQ_ERR_SIZE);
    assert_null(d);
    assert_non_null(strstr(err, "hundred: 100 bytes, over the limit of 99 bytes"));
    /* an endless stream stops at the limit */
    assert_int_equal(tq_file_read(&d, &n, err, "/dev/zero", 100000, sizeof err), TQ_ERR_SIZE);
    assert_string_equal(err, "/dev/zero: more than the limit of 100000 bytes");
    assert_int_equal(tq_file_read(&d, &n, err, "/dev/null", 10, sizeof err), TQ_OK);
    assert_int_equal(n, 0);
    assert_non_null(d);
    free(d);
    assert_int_equal(tq_file_read(&d, &n, err, dir, 10, sizeof err), TQ_ERR_IO);
    assert_non_null(strstr(err, "fileio: is a directory"));
    /* messages are cut to the buffer, never overrun */
    char tiny[6];
    assert_int_equal(tq_file_read(&d, &n, tiny, "/nonexistent/x", 10, sizeof tiny), TQ_ERR_IO);
    assert_string_equal(tiny, "/none");
}

static void test_file_write_atomic(void **state)
{
    (void)state;
    char dir[512], path[600], err[512];
    path_in_tmp(dir, sizeof dir, "atomic");
    assert_int_equal(mkdir(dir, 0777), 0);
    snprintf(path, sizeof path, "%s/f", dir);
    assert_int_equal(tq_file_write_atomic(err, path, "old", 3, sizeof err), TQ_OK);
    assert_int_equal(tq_file_write_atomic(err, path, "newer", 5, sizeof err), TQ_OK);
    char *s = tqt_slurp_must(path, NULL);
    assert_string_equal(s, "newer");
    free(s);
    assert_int_equal(count_entries(dir), 1); /* no temporary left behind */
    /* rename over a directory fails: the directory stays, the temporary is removed */
    char sub[700];
    snprintf(sub, sizeof sub, "%s/sub", dir);
    assert_int_equal(mkdir(sub, 0777), 0);
    assert_int_equal(tq_file_write_atomic(err, sub, "x", 1, sizeof err), TQ_ERR_IO);
    assert_non_null(strstr(err, "sub: rename failed"));
    assert_int_equal(count_entries(dir), 2);
    /* no such directory */
    char missing[700];
    snprintf(missing, sizeof missing, "%s/no/f", dir);
    assert_int_equal(tq_file_write_atomic(err, missing, "x", 1, sizeof err), TQ_ERR_IO);
    assert_non_null(strstr(err, "no/f: cannot create a temporary file"));
}

static void test_dir_make(void **state)
{
    (void)state;
    char dir[512], path[700], err[512];
    path_in_tmp(dir, sizeof dir, "mkdirs");
    snprintf(path, sizeof path, "%s/a/b/c", dir);
    assert_int_equal(tq_dir_make(err, path, sizeof err), TQ_OK);
    struct stat sb;
    assert_int_equal(stat(path, &sb), 0);
    assert_true(S_ISDIR(sb.st_mode));
    assert_int_equal(tq_dir_make(err, path, sizeof err), TQ_OK); /* existing: fine */
    /* a file in the way is refused, with its name */
    snprintf(path, sizeof path, "%s/a/file", dir);
    assert_int_equal(tq_file_write_atomic(err, path, "x", 1, sizeof err), TQ_OK);
    snprintf(path, sizeof path, "%s/a/file/d", dir);
    assert_int_equal(tq_dir_make(err, path, sizeof err), TQ_ERR_IO);
    assert_non_null(strstr(err, "a/file: exists and is not a directory"));
    assert_int_equal(tq_dir_make(err, "", sizeof err), TQ_ERR_ARG);
}

int main(int argc, char **argv)
{
    (void)argc;
    tinyq_bin = tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_infer_matches_forward),
        cmocka_unit_test(test_infer_refuses_bad_input_size),
        cmocka_unit_test(test_infer_refuses_nonfinite_input),
        cmocka_unit_test(test_infer_refuses_bad_model),
        cmocka_unit_test(test_infer_usage_errors),
        cmocka_unit_test(test_report),
        cmocka_unit_test(test_usage_of_every_command),
        cmocka_unit_test(test_file_read_limits),
        cmocka_unit_test(test_file_write_atomic),
        cmocka_unit_test(test_dir_make),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
