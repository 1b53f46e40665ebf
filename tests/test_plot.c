/* tinyq tests — `tinyq plot`: the log.csv reader and the moving average (plot_data.c, compiled
 * in), the pictures the program draws (read back with libpng: sizes, the filter picture's
 * gray levels against the weights, the curves' colours) and its refusals of bad input. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>
#include <png.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../tools/tinyq/fileio.h"
#include "../tools/tinyq/plot_data.c"
#include "tinyq/net.h"
#include "tinyq/rng.h"
#include "tinyq/safetensors.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

static char tinyq_bin[4096];
static char tmp_dir[256];

/* ---- helpers ------------------------------------------------------------------------------ */

static void path_in_tmp(char *out, size_t cap, const char *name)
{
    snprintf(out, cap, "%s/%s", tmp_dir, name);
}

static void write_text(const char *rel, const char *text)
{
    char path[512], err[600];
    path_in_tmp(path, sizeof path, rel);
    if (tq_file_write_atomic(err, path, text, strlen(text), sizeof err) != TQ_OK)
        fail_msg("%s", err);
}

static int exists(const char *rel)
{
    char path[512];
    struct stat sb;
    path_in_tmp(path, sizeof path, rel);
    return stat(path, &sb) == 0;
}

/* Runs `tinyq plot ARGS` (ARGS may name paths relative to the temporary directory: the
 * program runs there). Returns the exit status; *err gets stderr (free it). */
static int run_plot(char **err, const char *args)
{
    char e[512];
    path_in_tmp(e, sizeof e, "stderr.txt");
    size_t cap = strlen(tmp_dir) + strlen(tinyq_bin) + strlen(args) + strlen(e) + 100;
    char *cmd = malloc(cap);
    assert_non_null(cmd);
    /* the program's leak checker (make asan) gets the fontconfig/pango suppressions */
    snprintf(cmd, cap, "cd '%s' && LSAN_OPTIONS=suppressions=lsan.supp '%s' plot %s "
             ">/dev/null 2>'%s'", tmp_dir, tinyq_bin, args, e);
    int rc = system(cmd);
    free(cmd);
    assert_true(rc != -1 && WIFEXITED(rc));
    *err = tqt_slurp_must(e, NULL);
    return WEXITSTATUS(rc);
}

/* `tinyq plot ARGS` must fail with status want_rc and a message containing want */
static void expect_plot_error(const char *args, int want_rc, const char *want)
{
    char *err;
    int rc = run_plot(&err, args);
    if (rc != want_rc || strncmp(err, "tinyq plot: ", 12) != 0 || !strstr(err, want))
        fail_msg("plot %s: exit %d (want %d), stderr '%s' (want '%s')", args, rc, want_rc, err,
                 want);
    free(err);
}

/* An RGB picture read back from a PNG (libpng's simplified API). */
typedef struct picture {
    int w, h;
    uint8_t *rgb;
} picture;

static picture read_png(const char *rel)
{
    char path[512];
    path_in_tmp(path, sizeof path, rel);
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&im, path))
        fail_msg("%s: %s", path, im.message);
    im.format = PNG_FORMAT_RGB;
    picture p = {(int)im.width, (int)im.height, malloc(PNG_IMAGE_SIZE(im))};
    assert_non_null(p.rgb);
    if (!png_image_finish_read(&im, NULL, p.rgb, 0, NULL))
        fail_msg("%s: %s", path, im.message);
    return p;
}

static const uint8_t *pixel(const picture *p, int x, int y)
{
    return p->rgb + ((size_t)y * (size_t)p->w + (size_t)x) * 3;
}

/* pixels within tol of colour (r, g, b) */
static size_t count_colour(const picture *p, int r, int g, int b, int tol)
{
    size_t n = 0;
    for (int y = 0; y < p->h; y++)
        for (int x = 0; x < p->w; x++) {
            const uint8_t *q = pixel(p, x, y);
            n += abs(q[0] - r) <= tol && abs(q[1] - g) <= tol && abs(q[2] - b) <= tol;
        }
    return n;
}

/* writes the network params as REL (safetensors) */
static void write_model(const char *rel, const float *params)
{
    size_t cap = tq_st_net_save_size(), written;
    uint8_t *buf = malloc(cap);
    assert_non_null(buf);
    assert_int_equal(tq_st_net_save(buf, &written, NULL, params, cap), TQ_OK);
    char path[512], err[600];
    path_in_tmp(path, sizeof path, rel);
    assert_int_equal(tq_file_write_atomic(err, path, buf, written, sizeof err), TQ_OK);
    free(buf);
}

/* conv1.weight (16,4,8,8) at the start of the parameter block */
static float *conv1_weight(float *params)
{
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    assert_string_equal(t[0].name, "conv1.weight");
    assert_int_equal(t[0].count, TQ_FILT_N * TQ_FILT_C * TQ_FILT_K * TQ_FILT_K);
    return params + t[0].offset;
}

/* A Xavier-initialised network whose filter 2 (index 1) is a known pattern: channel c, row r,
 * column q holds (q - r) * (c + 1) / 28, so its largest |weight| is 1 (c = 3, r/q at 0 and 7). */
static float *make_params(void)
{
    float *params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *params);
    assert_non_null(params);
    tq_rng r;
    tq_rng_seed(&r, 7, 0);
    tq_net_init_f32(params, &r);
    float *w = conv1_weight(params) + 1 * TQ_FILT_C * TQ_FILT_K * TQ_FILT_K;
    for (int c = 0; c < TQ_FILT_C; c++)
        for (int rr = 0; rr < TQ_FILT_K; rr++)
            for (int q = 0; q < TQ_FILT_K; q++)
                w[(c * TQ_FILT_K + rr) * TQ_FILT_K + q] = (float)(q - rr) * (float)(c + 1) / 28.0f;
    return params;
}

/* a log of n episodes whose returns climb from -50 by 1 per episode, loss from episode 3 */
static void write_log(const char *rel, int n)
{
    size_t cap = 80 + (size_t)n * 80;
    char *s = malloc(cap);
    assert_non_null(s);
    size_t len = (size_t)snprintf(s, cap, "%s\n", TQ_RUNLOG_HEADER);
    unsigned long steps = 0;
    for (int e = 1; e <= n; e++) {
        steps += 100;
        char loss[32] = "";
        if (e >= 3)
            snprintf(loss, sizeof loss, "%.6f", 1.0 / e);
        len += (size_t)snprintf(s + len, cap - len, "%d,%lu,%.3f,100,%d,%.4f,%s\n", e, steps,
                                -50.0 + e, e % 7, e < 10 ? 1.0 - 0.1 * e : 0.1, loss);
    }
    write_text(rel, s);
    free(s);
}

static int setup(void **state)
{
    (void)state;
    if (tqt_tmpdir_make(tmp_dir, sizeof tmp_dir, "plot") != 0)
        return -1;
    /* LeakSanitizer (make asan): fontconfig and pango keep their caches for the process, and
     * PLplot never closes the driver it dlopen()s through libltdl at each plinit (the short
     * stacks of those allocations only show libltdl) */
    char path[512];
    path_in_tmp(path, sizeof path, "lsan.supp");
    FILE *f = fopen(path, "w");
    if (!f)
        return -1;
    fputs("leak:libfontconfig.so\nleak:libpango\nleak:libcairo.so\nleak:libglib-2.0.so\n"
          "leak:libgobject-2.0.so\nleak:libharfbuzz.so\nleak:libplplot.so\nleak:libltdl.so\n", f);
    fclose(f);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    if (!getenv("TQ_KEEP_TMP"))
        tqt_tmpdir_remove(tmp_dir);
    return 0;
}

/* ---- the log reader ----------------------------------------------------------------------- */

static void test_runlog_parse_values(void **state)
{
    (void)state;
    /* CRLF on one line, an empty mean_loss, no newline at the end */
    static const char text[] = TQ_RUNLOG_HEADER "\n"
                               "1,250,-12.5,250,3,1,\r\n"
                               "2,1250,8.25e1,1000,120,0.9875,0\n"
                               "3,1300,-0.5,50,0,0.1,0.03125";
    tq_runlog_row *rows;
    size_t n;
    char err[256];
    assert_int_equal(tq_runlog_parse(&rows, &n, err, text, sizeof text - 1, "log.csv",
                                     sizeof err), TQ_OK);
    assert_int_equal(n, 3);
    assert_int_equal(rows[0].episode, 1);
    assert_int_equal(rows[0].env_steps, 250);
    assert_true(rows[0].ret == -12.5);
    assert_int_equal(rows[0].length, 250);
    assert_int_equal(rows[0].tiles, 3);
    assert_true(rows[0].epsilon == 1.0);
    assert_int_equal(rows[0].has_loss, 0);
    assert_int_equal(rows[1].env_steps, 1250);
    assert_true(rows[1].ret == 82.5);
    assert_int_equal(rows[1].tiles, 120);
    assert_true(rows[1].epsilon == 0.9875);
    assert_int_equal(rows[1].has_loss, 1);
    assert_true(rows[1].mean_loss == 0.0);
    assert_int_equal(rows[2].episode, 3);
    assert_true(rows[2].mean_loss == 0.03125);
    free(rows);
    /* only the header: valid, no rows */
    assert_int_equal(tq_runlog_parse(&rows, &n, err, TQ_RUNLOG_HEADER "\n",
                                     strlen(TQ_RUNLOG_HEADER) + 1, "log.csv", sizeof err), TQ_OK);
    assert_int_equal(n, 0);
    assert_non_null(rows);
    free(rows);
}

static void test_runlog_parse_errors(void **state)
{
    (void)state;
#define H TQ_RUNLOG_HEADER "\n"
    static const struct {
        const char *text;
        const char *want;
    } cases[] = {
        {"", "log.csv: empty file"},
        {"episode,return\n1,5\n", "log.csv:1: header 'episode,return', expected"},
        {"episode,env_steps,return,length,tiles,epsilon,mean_loss,x\n", "log.csv:1: header"},
        {H "1,100,5,100,3,1\n", "log.csv:2: 6 cells, expected 7"},
        {H "1,100,5,100,3,1,,\n", "log.csv:2: more than 7 cells"},
        {H "1,100,abc,100,3,1,\n", "log.csv:2: column 'return': 'abc' is not a finite"},
        {H "1,100,nan,100,3,1,\n", "column 'return': 'nan'"},
        {H "1,100,inf,100,3,1,\n", "column 'return': 'inf'"},
        {H "1,100,1e999,100,3,1,\n", "column 'return': '1e999'"},
        {H "1,100, 5,100,3,1,\n", "column 'return': ' 5'"},
        {H "1,100,0x10,100,3,1,\n", "column 'return': '0x10'"},
        {H "1,100,5,100,3,1,nan\n", "column 'mean_loss': 'nan'"},
        {H "1,-100,5,100,3,1,\n", "column 'env_steps': '-100' is not a non-negative integer"},
        {H "1,100,5,1.5,3,1,\n", "column 'length': '1.5'"},
        {H "1,100,5,100,,1,\n", "column 'tiles': ''"},
        {H "1,100,5,100,3,,\n", "column 'epsilon': ''"},
        {H "x,100,5,100,3,1,\n", "column 'episode': 'x'"},
        {H "1,18446744073709551616,5,100,3,1,\n", "column 'env_steps'"},
        {H "1,100,5,100,3,1.5,\n", "column 'epsilon': 1.5 is outside 0..1"},
        {H "1,100,5,100,3,-0.1,\n", "column 'epsilon': -0.1 is outside 0..1"},
        {H "2,100,5,100,3,1,\n", "log.csv:2: episode 2, expected 1"},
        {H "1,100,5,100,3,1,\n3,200,5,100,3,1,\n", "log.csv:3: episode 3, expected 2"},
        {H "1,100,5,100,3,1,\n\n2,200,5,100,3,1,\n", "log.csv:3: blank line"},
        {H "1,100,5,1\x01\xff,3,1,\n", "column 'length': '1?" "?'"},
    };
#undef H
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        tq_runlog_row *rows = (tq_runlog_row *)&rows;
        size_t n = 99;
        char err[256] = "";
        tq_status st = tq_runlog_parse(&rows, &n, err, cases[k].text, strlen(cases[k].text),
                                       "log.csv", sizeof err);
        if (st != TQ_ERR_FORMAT || rows != NULL || n != 0 || !strstr(err, cases[k].want))
            fail_msg("case %zu: status %d, err '%s', want '%s'", k, st, err, cases[k].want);
    }
    /* a NUL byte inside a cell (the length counts it) */
    static const char nul[] = TQ_RUNLOG_HEADER "\n1,100,5\0,100,3,1,\n";
    tq_runlog_row *rows;
    size_t n;
    char err[256];
    assert_int_equal(tq_runlog_parse(&rows, &n, err, nul, sizeof nul - 1, "log.csv", sizeof err),
                     TQ_ERR_FORMAT);
    assert_non_null(strstr(err, "column 'return': '5?'"));
}

static void test_moving_average(void **state)
{
    (void)state;
    const double x[6] = {1, 2, 3, 4, 5, 100};
    double out[6];
    tq_moving_average(out, x, 6, 3);
    const double want[6] = {1, 1.5, 2, 3, 4, 109.0 / 3};
    for (int i = 0; i < 6; i++)
        assert_float_equal(out[i], want[i], 1e-12);
    tq_moving_average(out, x, 6, 1);
    for (int i = 0; i < 6; i++)
        assert_true(out[i] == x[i]);
    tq_moving_average(out, x, 6, 50); /* window longer than the data: running mean */
    assert_float_equal(out[5], 115.0 / 6, 1e-12);
}

/* ---- the pictures ------------------------------------------------------------------------- */

static void test_plot_pictures(void **state)
{
    (void)state;
    char d[512];
    path_in_tmp(d, sizeof d, "run");
    assert_int_equal(mkdir(d, 0777), 0);
    float *params = make_params();
    write_model("run/model.safetensors", params);
    write_log("run/log.csv", 120);
    char *err;
    int rc = run_plot(&err, "run --out pics/a");
    if (rc != 0)
        fail_msg("tinyq plot failed (%d): %s", rc, err);
    assert_non_null(strstr(err, "wrote pics/a/filters.png"));
    free(err);

    /* Fig. 9: every weight of filter 2 is a 6x6-pixel square whose gray is 127.5 + 127.5 w/s,
     * s = 1 the filter's largest |weight|: kernel row 0 at the top, channel 0 (t-3) first */
    picture f = read_png("pics/a/filters.png");
    assert_int_equal(f.w, TQ_FILT_W);
    assert_int_equal(f.h, TQ_FILT_H);
    const float *w = conv1_weight(params) + 1 * TQ_FILT_C * TQ_FILT_K * TQ_FILT_K;
    const int px = TQ_FILT_CELL / TQ_FILT_K;
    double worst = 0.0;
    for (int c = 0; c < TQ_FILT_C; c++)
        for (int r = 0; r < TQ_FILT_K; r++)
            for (int q = 0; q < TQ_FILT_K; q++) {
                int x = TQ_FILT_X0(1) + q * px + px / 2, y = TQ_FILT_Y0(c) + r * px + px / 2;
                const uint8_t *p = pixel(&f, x, y);
                double want = 127.5 + 127.5 * w[(c * TQ_FILT_K + r) * TQ_FILT_K + q];
                for (int k = 0; k < 3; k++)
                    worst = fmax(worst, fabs(p[k] - want));
            }
    if (worst > 3.0)
        fail_msg("filter 2: gray off its weight by %.1f levels", worst);
    /* a random filter (1) on its own scale: its largest |weight| is white or black */
    const float *w0 = conv1_weight(params);
    int best = 0;
    for (int i = 1; i < TQ_FILT_C * TQ_FILT_K * TQ_FILT_K; i++)
        if (fabsf(w0[i]) > fabsf(w0[best]))
            best = i;
    int c = best / 64, r = best / 8 % 8, q = best % 8;
    const uint8_t *p = pixel(&f, TQ_FILT_X0(0) + q * px + px / 2, TQ_FILT_Y0(c) + r * px + px / 2);
    assert_true(w0[best] > 0 ? p[0] >= 252 : p[0] <= 3);
    free(f.rgb);

    /* Fig. 7: the episodes in gray (170) and their average in blue (31, 119, 180) */
    picture s = read_png("pics/a/score.png");
    assert_int_equal(s.w, TQ_PLOT_W);
    assert_int_equal(s.h, TQ_PLOT_H);
    assert_true(count_colour(&s, 31, 119, 180, 8) > 1000);  /* a 3-pixel line ~800 px long */
    assert_true(count_colour(&s, 170, 170, 170, 8) > 300);
    free(s.rgb);
    /* Fig. 8: the loss in red (214, 39, 40) */
    picture l = read_png("pics/a/loss.png");
    assert_int_equal(l.w, TQ_PLOT_W);
    assert_true(count_colour(&l, 214, 39, 40, 8) > 500);
    free(l.rgb);

    /* one episode, no loss yet: pictures still drawn; default --out is DIR */
    write_log("run/log.csv", 1);
    rc = run_plot(&err, "run");
    if (rc != 0)
        fail_msg("tinyq plot (1 episode) failed (%d): %s", rc, err);
    free(err);
    assert_true(exists("run/score.png") && exists("run/loss.png") && exists("run/filters.png"));
    l = read_png("run/loss.png");
    assert_int_equal(count_colour(&l, 214, 39, 40, 8), 0);
    free(l.rgb);
    free(params);
}

/* ---- bad input ---------------------------------------------------------------------------- */

static void test_plot_bad_input(void **state)
{
    (void)state;
    char d[512];
    path_in_tmp(d, sizeof d, "bad");
    assert_int_equal(mkdir(d, 0777), 0);
    float *params = make_params();

    expect_plot_error("bad", 1, "bad/log.csv: No such file or directory");
    write_log("bad/log.csv", 5);
    expect_plot_error("bad", 1, "bad/model.safetensors: No such file or directory");
    write_model("bad/model.safetensors", params);

    /* an earlier picture in --out stays as it was when plot fails */
    char o[512];
    path_in_tmp(o, sizeof o, "out");
    assert_int_equal(mkdir(o, 0777), 0);
    write_text("out/score.png", "earlier");

    write_text("bad/log.csv", "\x89PNG\r\n\x1a\n\x01\x02garbage");
    expect_plot_error("bad --out out", 1, "bad/log.csv:1: header '?PNG', expected");
    write_text("bad/log.csv", "episode,return\n1,3\n");
    expect_plot_error("bad --out out", 1, "bad/log.csv:1: header 'episode,return'");
    write_text("bad/log.csv", TQ_RUNLOG_HEADER "\n1,100,5,100,3,1,\n2,200,5,100,3\n");
    expect_plot_error("bad --out out", 1, "bad/log.csv:3: 5 cells, expected 7");
    write_text("bad/log.csv", TQ_RUNLOG_HEADER "\n1,100,-3.5x,100,3,1,\n");
    expect_plot_error("bad --out out", 1, "bad/log.csv:2: column 'return': '-3.5x'");
    write_text("bad/log.csv", TQ_RUNLOG_HEADER "\n");
    expect_plot_error("bad --out out", 1, "bad/log.csv: no episode rows yet");
    write_log("bad/log.csv", 5);

    /* a model of the wrong shape: conv1.weight (16, 4, 8, 7) */
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    tq_st_net_spec(spec, NULL, params);
    spec[0].shape[3] = 7;
    size_t cap, written;
    assert_int_equal(tq_st_save_size(&cap, NULL, spec, TQ_NET_N_TENSORS), TQ_OK);
    uint8_t *buf = malloc(cap);
    assert_non_null(buf);
    assert_int_equal(tq_st_save(buf, &written, NULL, spec, cap, TQ_NET_N_TENSORS), TQ_OK);
    char path[512], err[600];
    path_in_tmp(path, sizeof path, "bad/model.safetensors");
    assert_int_equal(tq_file_write_atomic(err, path, buf, written, sizeof err), TQ_OK);
    expect_plot_error("bad --out out", 1,
                      "bad/model.safetensors: tensor 'conv1.weight': shape [16, 4, 8, 7] "
                      "expected [16, 4, 8, 8]");
    /* a truncated model */
    assert_int_equal(tq_file_write_atomic(err, path, buf, 100, sizeof err), TQ_OK);
    expect_plot_error("bad --out out", 1, "bad/model.safetensors: ");
    free(buf);

    char *s;
    path_in_tmp(path, sizeof path, "out/score.png");
    s = tqt_slurp_must(path, NULL);
    assert_string_equal(s, "earlier");
    free(s);
    assert_false(exists("out/loss.png") || exists("out/filters.png"));
    assert_false(exists("bad/score.png"));

    /* --out that is a file */
    write_model("bad/model.safetensors", params);
    expect_plot_error("bad --out out/score.png", 1, "out/score.png: exists and is not a directory");
    free(params);

    /* usage */
    expect_plot_error("", 2, "missing the run directory DIR");
    expect_plot_error("bad other", 2, "unexpected argument 'other'");
    char *e2;
    assert_int_equal(run_plot(&e2, "--bogus bad"), 2);
    assert_non_null(strstr(e2, "usage: tinyq plot DIR"));
    free(e2);
    assert_int_equal(run_plot(&e2, "bad --out"), 2);
    assert_non_null(strstr(e2, "requires an argument"));
    free(e2);
}

int main(int argc, char **argv)
{
    (void)argc;
    tqt_tinyq_path(tinyq_bin, sizeof tinyq_bin, argv[0]);
    if (tinyq_bin[0] != '/') { /* the program runs in the temporary directory */
        char cwd[2048], rel[2000];
        if (!getcwd(cwd, sizeof cwd) || strlen(tinyq_bin) >= sizeof rel)
            return 1;
        memcpy(rel, tinyq_bin, strlen(tinyq_bin) + 1);
        snprintf(tinyq_bin, sizeof tinyq_bin, "%.2047s/%.1999s", cwd, rel);
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_runlog_parse_values),
        cmocka_unit_test(test_runlog_parse_errors),
        cmocka_unit_test(test_moving_average),
        cmocka_unit_test(test_plot_pictures),
        cmocka_unit_test(test_plot_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
