/* tinyq tests — quant.h (float <-> int8, calibration) and the int8 commands: tinyq infer
 * --numeric s8, tinyq export (int8 safetensors round trip, C headers, stacks) and their bad
 * input. Calibration and checks use real observation stacks recorded by `tinyq rollout
 * --stacks` (seed 0 to calibrate, seed 1 to check), with a Xavier-initialised network. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include "tinyq/net.h"
#include "tinyq/net_s8.h"
#include "tinyq/quant.h"
#include "tinyq/rng.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

#define STACK_FLOATS ((size_t)TQ_NET_IN_SIZE)

static char dir[64];
static const char *tinyq_bin; /* absolute path of BUILD/tinyq */
static const char *run_prefix = ""; /* before the program on the command line (env settings) */
static float *calib_x, *check_x;
static size_t calib_n, check_n;

/* `tinyq ARGS` with stdout to OUT (a path or /dev/null), stderr into err */
static int run(const char *args, const char *out, char *err, size_t cap)
{
    char to[700], *e = NULL;
    snprintf(to, sizeof to, ">'%s'", out);
    int rc = tqt_run_tinyq(dir, run_prefix, args, to, NULL, &e);
    snprintf(err, cap, "%s", e ? e : "");
    free(e);
    return rc;
}

static const char *p_of(char *p, size_t cap, const char *name)
{
    snprintf(p, cap, "%s/%s", dir, name);
    return p;
}

/* writes the patched file image t (n bytes) as dir/name, frees it, and checks that `tinyq infer`
 * refuses it (exit 1) with a message holding both why1 and why2 */
static void infer_refuses(uint8_t *t, size_t n, const char *name, const char *why1,
                          const char *why2)
{
    char p[600], args[1400], err[4096];
    tqt_spit_path(p_of(p, sizeof p, name), t, n);
    free(t);
    snprintf(args, sizeof args, "infer --model '%s' --input '%s/s1.f32'", p, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, why1));
    assert_non_null(strstr(err, why2));
}

/* the data of tensor name in a safetensors file image f (header length, then JSON) */
static uint8_t *tensor_data(uint8_t *f, const char *name)
{
    char key[64];
    snprintf(key, sizeof key, "\"%s\"", name);
    char *k = strstr((char *)f + 8, key);
    assert_non_null(k);
    unsigned long long off0;
    char *offs = strstr(k, "data_offsets\":[");
    assert_non_null(offs);
    assert_int_equal(sscanf(offs + 15, "%llu", &off0), 1);
    uint64_t hlen = 0;
    for (int i = 7; i >= 0; i--)
        hlen = hlen << 8 | f[i];
    return f + 8 + hlen + off0;
}

static float *stacks(const char *path, size_t *n)
{
    size_t bytes;
    uint8_t *b = (uint8_t *)tqt_slurp_must(path, &bytes);
    assert_true(bytes % (STACK_FLOATS * 4) == 0);
    float *x = malloc(bytes);
    assert_non_null(x);
    memcpy(x, b, bytes); /* the test host is little-endian like the file */
    free(b);
    *n = bytes / (STACK_FLOATS * 4);
    return x;
}

static int setup(void **state)
{
    (void)state;
    char args[1024], err[4096], path[600];
    if (tqt_tmpdir_make(dir, sizeof dir, "quant") != 0)
        return -1;
    for (int seed = 0; seed < 2; seed++) {
        snprintf(args, sizeof args, "rollout --seed %d --actions "
                 "tests/data/conformance/seed_%d/actions.txt --max-steps %d --stacks '%s/s%d.f32'",
                 seed, seed, seed ? 150 : 200, dir, seed);
        if (run(args, "/dev/null", err, sizeof err) != 0)
            return -1;
    }
    snprintf(path, sizeof path, "%s/s0.f32", dir);
    calib_x = stacks(path, &calib_n);
    snprintf(path, sizeof path, "%s/s1.f32", dir);
    check_x = stacks(path, &check_n);
    snprintf(args, sizeof args, "export --xavier 7 --numeric f32 --format safetensors "
             "--out '%s/x7.safetensors'", dir);
    return run(args, "/dev/null", err, sizeof err) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    free(calib_x);
    free(check_x);
    tqt_tmpdir_remove(dir);
    return 0;
}

static void test_multiplier(void **state)
{
    (void)state;
    int32_t m, s;
    static const double reals[] = {1e-9, 3.1e-5, 0.001, 0.25, 0.5, 0.7071, 0.999999999, 1.0,
                                   1.5, 100.0};
    for (size_t i = 0; i < sizeof reals / sizeof reals[0]; i++) {
        assert_int_equal(tq_quant_multiplier(&m, &s, reals[i]), TQ_OK);
        assert_true(m >= (1 << 30));
        double got = ldexp((double)m, s - 31);
        assert_true(fabs(got - reals[i]) <= reals[i] * ldexp(1.0, -30));
    }
    assert_int_equal(tq_quant_multiplier(&m, &s, 0.0), TQ_OK);
    assert_int_equal(m, 0);
    assert_int_equal(tq_quant_multiplier(&m, &s, -0.5), TQ_ERR_RANGE);
    assert_int_equal(tq_quant_multiplier(&m, &s, NAN), TQ_ERR_RANGE);
    assert_int_equal(tq_quant_multiplier(&m, &s, 1e6), TQ_ERR_RANGE);
}

static void test_input(void **state)
{
    (void)state;
    float x[256];
    int8_t q[256];
    for (int g = 0; g < 256; g++)
        x[g] = (float)g / 255.0f;
    assert_int_equal(tq_quant_input_s8(q, x, 256), TQ_OK);
    for (int g = 0; g < 256; g++)
        assert_int_equal(q[g], g - 128);
    x[7] = 1.0001f;
    assert_int_equal(tq_quant_input_s8(q, x, 256), TQ_ERR_RANGE);
    x[7] = NAN;
    assert_int_equal(tq_quant_input_s8(q, x, 256), TQ_ERR_RANGE);
}

/* ---- GPTQ against the Optimal Brain Quantizer it is a fast form of ------------------------
 * The reference rounds column i, then moves the error onto the columns not yet rounded with
 * the inverse of the damped Hessian restricted to them, inverted afresh by Gauss-Jordan at
 * every step (Frantar & Alistarh 2022, OBQ; GPTQ's Cholesky rows give the same updates). */

/* inverse of the k x k matrix a (row-major, overwritten) into inv; 0 if singular */
static int gauss_jordan(double *inv, double *a, int k)
{
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            inv[i * k + j] = i == j;
    for (int c = 0; c < k; c++) {
        int piv = c;
        for (int r = c + 1; r < k; r++)
            piv = fabs(a[r * k + c]) > fabs(a[piv * k + c]) ? r : piv;
        if (a[piv * k + c] == 0.0)
            return 0;
        for (int j = 0; j < k; j++) {
            double t = a[c * k + j];
            a[c * k + j] = a[piv * k + j], a[piv * k + j] = t;
            t = inv[c * k + j];
            inv[c * k + j] = inv[piv * k + j], inv[piv * k + j] = t;
        }
        double d = a[c * k + c];
        for (int j = 0; j < k; j++)
            a[c * k + j] /= d, inv[c * k + j] /= d;
        for (int r = 0; r < k; r++)
            if (r != c) {
                double f = a[r * k + c];
                for (int j = 0; j < k; j++)
                    a[r * k + j] -= f * a[c * k + j], inv[r * k + j] -= f * inv[c * k + j];
            }
    }
    return 1;
}

static void obq_ref(int8_t *q, const double *hfull, const float *w, const float *scale, int rows,
                    int n)
{
    double mean = 0.0, *hd = malloc(sizeof(double) * n * n), *sub = malloc(sizeof(double) * n * n),
           *inv = malloc(sizeof(double) * n * n), *W = malloc(sizeof(double) * rows * n);
    assert_true(hd && sub && inv && W);
    for (int i = 0; i < n; i++)
        mean += hfull[i * n + i];
    mean /= n;
    for (int i = 0; i < n * n; i++)
        hd[i] = hfull[i];
    for (int i = 0; i < n; i++)
        hd[i * n + i] = (hd[i * n + i] == 0.0 ? 1.0 : hd[i * n + i]) + 0.01 * mean;
    for (int i = 0; i < rows * n; i++)
        W[i] = w[i];
    for (int i = 0; i < n; i++) {
        int k = n - i; /* the columns i..n-1 not yet rounded */
        for (int a = 0; a < k; a++)
            for (int b = 0; b < k; b++)
                sub[a * k + b] = hd[(i + a) * n + i + b];
        assert_true(gauss_jordan(inv, sub, k));
        for (int r = 0; r < rows; r++) {
            double v = llround(W[r * n + i] / scale[r]);
            v = v > 127 ? 127 : v < -127 ? -127 : v;
            q[r * n + i] = (int8_t)v;
            double e = (W[r * n + i] - v * scale[r]) / inv[0];
            for (int j = 1; j < k; j++)
                W[r * n + i + j] -= e * inv[j];
        }
    }
    free(hd), free(sub), free(inv), free(W);
}

/* sum over rows of e^T H e, e = w - q * scale: the output error GPTQ minimises */
static double out_err(const double *h, const float *w, const int8_t *q, const float *scale,
                      int rows, int n)
{
    double tot = 0.0;
    for (int r = 0; r < rows; r++)
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++)
                tot += (w[r * n + i] - q[r * n + i] * (double)scale[r]) * h[i * n + j] *
                       (w[r * n + j] - q[r * n + j] * (double)scale[r]);
    return tot;
}

static void test_gptq(void **state)
{
    (void)state;
    tq_rng rng;
    tq_rng_seed(&rng, 42, 3);
    enum { ROWS = 5, N = 24, SAMPLES = 60 };
    static float w[ROWS * N], scale[ROWS], x[SAMPLES][N];
    static double hfull[N * N], hl[N * N], ws[N * N + ROWS * N + N];
    static int8_t q[ROWS * N], qr[ROWS * N], qn[ROWS * N];
    for (int rep = 0; rep < 20; rep++) {
        for (int i = 0; i < ROWS * N; i++)
            w[i] = (float)((double)tq_rng_f32(&rng) * 2.0 - 1.0);
        for (int r = 0; r < ROWS; r++)
            scale[r] = (float)(0.05 + 0.1 * (double)tq_rng_f32(&rng)); /* coarse: rounding matters */
        for (int s = 0; s < SAMPLES; s++) /* correlated inputs; column 3 never seen */
            for (int i = 0; i < N; i++)
                x[s][i] = i == 3 ? 0.0f
                                 : (float)((double)tq_rng_f32(&rng) +
                                           (i ? 0.7 * x[s][i - 1] : 0.0));
        memset(hl, 0, sizeof hl);
        for (int s = 0; s < SAMPLES; s++)
            for (int i = 0; i < N; i++)
                for (int j = 0; j <= i; j++)
                    hl[i * N + j] += (double)x[s][i] * x[s][j];
        for (int i = 0; i < N; i++)
            for (int j = 0; j < N; j++)
                hfull[i * N + j] = i >= j ? hl[i * N + j] : hl[j * N + i];
        assert_int_equal(tq_quant_gptq_layer(q, ws, hl, w, scale, ROWS, N), TQ_OK);
        obq_ref(qr, hfull, w, scale, ROWS, N);
        for (int i = 0; i < ROWS * N; i++)
            if (q[i] != qr[i])
                fail_msg("rep %d: gptq q[%d] = %d, OBQ reference %d", rep, i, q[i], qr[i]);
        for (int i = 0; i < ROWS * N; i++) { /* round to nearest */
            long v = lround(w[i] / scale[i / N]);
            qn[i] = (int8_t)(v > 127 ? 127 : v < -127 ? -127 : v);
        }
        assert_true(memcmp(q, qn, sizeof q) != 0);
        assert_true(out_err(hfull, w, q, scale, ROWS, N) < out_err(hfull, w, qn, scale, ROWS, N));
    }
    /* no Hessian, passes not done */
    static tq_quant_calib c;
    static tq_net_s8 m;
    tq_net_s8_scales sc;
    float *params = calloc(TQ_NET_N_PARAMS, sizeof(float));
    assert_non_null(params);
    tq_quant_calib_init(&c);
    assert_int_equal(tq_quant_gptq_s8(&m, ws, params, &sc, &c), TQ_ERR_STATE);
    free(params);
    assert_int_equal(tq_quant_gptq_layer(q, ws, hl, w, scale, 0, N), TQ_ERR_ARG);
}

/* calibrate on seed 0's stacks, check on seed 1's: the int8 network agrees with float32 */
static void test_calibrated_accuracy(void **state)
{
    (void)state;
    float *params = malloc(TQ_NET_N_PARAMS * sizeof(float));
    float *ws = malloc(tq_quant_calib_ws_size_f32() * sizeof(float));
    float *iws = malloc(tq_net_infer_ws_size_f32() * sizeof(float));
    int8_t *ws8 = malloc(tq_net_infer_ws_size_s8()), *xq = malloc(STACK_FLOATS);
    static tq_quant_calib c;
    static tq_net_s8 m;
    tq_net_s8_scales s;
    assert_true(params && ws && iws && ws8 && xq);
    tq_rng rng;
    tq_rng_seed(&rng, 7, 0);
    tq_net_init_f32(params, &rng);
    tq_quant_config cfg = tq_quant_default_config();
    tq_quant_calib_init(&c);
    assert_int_equal(tq_quant_calib_next_pass(&c), TQ_ERR_STATE); /* nothing seen yet */
    for (size_t i = 0; i < calib_n; i++)
        assert_int_equal(tq_quant_calib_observe(&c, ws, params, calib_x + i * STACK_FLOATS),
                         TQ_OK);
    assert_int_equal(tq_quant_net_s8(&m, &s, params, &c, &cfg), TQ_ERR_STATE); /* one pass */
    assert_int_equal(tq_quant_calib_next_pass(&c), TQ_OK);
    for (size_t i = 0; i < calib_n; i++)
        assert_int_equal(tq_quant_calib_observe(&c, ws, params, calib_x + i * STACK_FLOATS),
                         TQ_OK);
    assert_int_equal(tq_quant_net_s8(&m, &s, params, &c, &cfg), TQ_OK);
    assert_int_equal(tq_quant_check(&m, &s, NULL, NULL), TQ_OK);
    double max_err = 0.0, qmin = 1e30, qmax = -1e30;
    size_t agree = 0;
    for (size_t i = 0; i < check_n; i++) {
        const float *x = check_x + i * STACK_FLOATS;
        float qf[5], qs[5];
        int32_t q8[5];
        assert_int_equal(tq_net_infer_f32(qf, iws, params, x), TQ_OK);
        assert_int_equal(tq_quant_input_s8(xq, x, STACK_FLOATS), TQ_OK);
        assert_int_equal(tq_net_infer_s8(q8, ws8, &m, xq), TQ_OK);
        tq_quant_q_f32(qs, q8, &s);
        int bf = 0;
        for (int a = 0; a < 5; a++) {
            max_err = fmax(max_err, fabs((double)qs[a] - (double)qf[a]));
            qmin = fmin(qmin, (double)qf[a]);
            qmax = fmax(qmax, (double)qf[a]);
            bf = qf[a] > qf[bf] ? a : bf;
        }
        agree += bf == tq_net_greedy_s8(q8);
    }
    printf("s8 vs f32 on %zu held-out stacks: max |dQ| %.4g of range %.4g, agreement %zu\n",
           check_n, max_err, qmax - qmin, agree);
    assert_true(max_err <= 0.03 * (qmax - qmin));
    assert_true(agree * 100 >= check_n * 99); /* the goal: >= 99 % */
    /* a scale that does not match the multipliers is refused, naming it */
    tq_net_s8_scales bad = s;
    bad.h2 *= 1.01f;
    const char *what;
    size_t idx;
    assert_int_equal(tq_quant_check(&m, &bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "multiplier disagrees"));
    bad = s;
    bad.fc1_w[3] = -1.0f;
    assert_int_equal(tq_quant_check(&m, &bad, &what, &idx), TQ_ERR_RANGE);
    assert_non_null(strstr(what, "positive finite"));
    free(params), free(ws), free(iws), free(ws8), free(xq);
}

static void test_commands(void **state)
{
    (void)state;
    char args[2048], err[4096], a[600], b[600], p[600];
    /* int8 from float32 + calibration == int8 from the exported int8 file, bit for bit */
    snprintf(args, sizeof args, "export --model '%s/x7.safetensors' --numeric s8 --calib "
             "'%s/s0.f32' --format safetensors --out '%s/x7s8.safetensors'", dir, dir, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 0);
    snprintf(a, sizeof a, "%s/a.txt", dir);
    snprintf(b, sizeof b, "%s/b.txt", dir);
    snprintf(args, sizeof args, "infer --model '%s/x7.safetensors' --numeric s8 --calib "
             "'%s/s0.f32' --raw --compare --input '%s/s1.f32'", dir, dir, dir);
    assert_int_equal(run(args, a, err, sizeof err), 0);
    assert_non_null(strstr(err, "greedy agreement"));
    {
        /* the near-tie count against f32 Q-values computed here (x7 = Xavier seed 7) */
        const char *g = strstr(err, "greedy agreement ");
        unsigned long long agree, n, dis, close_dis, close;
        assert_non_null(g);
        assert_int_equal(sscanf(g, "greedy agreement %llu/%llu", &agree, &n), 2);
        const char *d = strstr(err, "%); ");
        assert_non_null(d);
        assert_int_equal(sscanf(d, "%%); %llu disagreements, %llu of them where f32's best two "
                                   "Q-values are within 1 %% of |Q| (%llu samples are)",
                                &dis, &close_dis, &close),
                         3);
        float *params = malloc(TQ_NET_N_PARAMS * sizeof(float));
        float *iws = malloc(tq_net_infer_ws_size_f32() * sizeof(float));
        assert_true(params && iws);
        tq_rng r7;
        tq_rng_seed(&r7, 7, 0);
        tq_net_init_f32(params, &r7);
        unsigned long long want = 0;
        for (size_t i = 0; i < check_n; i++) {
            float qf[5];
            assert_int_equal(tq_net_infer_f32(qf, iws, params, check_x + i * STACK_FLOATS),
                             TQ_OK);
            float sorted[5];
            memcpy(sorted, qf, sizeof sorted);
            for (int u = 0; u < 5; u++) /* selection sort, largest first */
                for (int v = u + 1; v < 5; v++)
                    if (sorted[v] > sorted[u]) {
                        float t = sorted[u];
                        sorted[u] = sorted[v], sorted[v] = t;
                    }
            want += (double)sorted[0] - (double)sorted[1] < 0.01 * fabs((double)sorted[0]);
        }
        free(params), free(iws);
        assert_int_equal(n, check_n);
        assert_int_equal(dis, n - agree);
        assert_int_equal(close, want);
        assert_true(close_dis <= dis && close_dis <= close);
    }
    snprintf(args, sizeof args, "infer --model '%s/x7s8.safetensors' --raw --input '%s/s1.f32'",
             dir, dir);
    assert_int_equal(run(args, b, err, sizeof err), 0);
    size_t na, nb;
    uint8_t *ta = (uint8_t *)tqt_slurp_must(a, &na), *tb = (uint8_t *)tqt_slurp_must(b, &nb);
    assert_true(na > 0 && na == nb && memcmp(ta, tb, na) == 0);
    free(ta);
    free(tb);
    /* an int8 file runs as s8 only, and is not exported as float32 */
    snprintf(args, sizeof args, "infer --model '%s/x7s8.safetensors' --numeric f32 --input "
             "'%s/s1.f32'", dir, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "int8 network"));
    /* an int8 file of the earlier format (int8 fc2 weights): refused, with what to do */
    {
        size_t n;
        uint8_t *t = (uint8_t *)tqt_slurp_must(p_of(p, sizeof p, "x7s8.safetensors"), &n);
        char *hit = strstr((char *)t + 8, "\"fc2.weight\":{\"dtype\":\"I16\"");
        assert_non_null(hit);
        memcpy(hit + 23, "I8\" ", 4); /* same header length: "I8" then a blank */
        hit[22] = '"';
        infer_refuses(t, n, "old.safetensors", "fc2.weight", "an int8 file of an earlier tinyq");
    }
    /* an int8 file of the int8-h2 format (h2 zero point -128): refused, with what to do */
    {
        size_t n;
        uint8_t *t = (uint8_t *)tqt_slurp_must(p_of(p, sizeof p, "x7s8.safetensors"), &n);
        uint8_t *zp = tensor_data(t, "h2.zero_point");
        static const uint8_t m128[4] = {0x80, 0xff, 0xff, 0xff}; /* -128, little endian */
        assert_int_equal(zp[0], 0); /* it was 0 */
        memcpy(zp, m128, 4);
        infer_refuses(t, n, "old_h2.safetensors", "h2 zero point", "export it again");
    }
    /* s8 from a float32 file without calibration */
    snprintf(args, sizeof args, "infer --model '%s/x7.safetensors' --numeric s8 --input "
             "'%s/s1.f32'", dir, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "--calib"));
    /* a calibration set of the wrong size */
    snprintf(p, sizeof p, "%s/short.f32", dir);
    tqt_spit_path(p, calib_x, STACK_FLOATS * 4 + 100);
    snprintf(args, sizeof args, "export --model '%s/x7.safetensors' --numeric s8 --calib '%s' "
             "--format c --out '%s/m.h'", dir, p, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "not a positive multiple of one observation stack"));
    struct stat sb;
    snprintf(p, sizeof p, "%s/m.h", dir);
    assert_int_not_equal(stat(p, &sb), 0); /* nothing written */
    /* calibration values that are not gray levels */
    snprintf(p, sizeof p, "%s/neg.f32", dir);
    float *neg = malloc(STACK_FLOATS * 4);
    assert_non_null(neg);
    memcpy(neg, calib_x, STACK_FLOATS * 4);
    neg[1234] = -0.5f;
    tqt_spit_path(p, neg, STACK_FLOATS * 4);
    free(neg);
    snprintf(args, sizeof args, "export --model '%s/x7.safetensors' --numeric s8 --calib '%s' "
             "--format safetensors --out '%s/n.safetensors'", dir, p, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "stack 0, element 1234"));
    /* an int8 file with a wrong scale: the multipliers no longer agree */
    size_t n;
    snprintf(p, sizeof p, "%s/x7s8.safetensors", dir);
    uint8_t *f = (uint8_t *)tqt_slurp_must(p, &n);
    uint8_t *h2s = tensor_data(f, "h2.scale");
    float v;
    memcpy(&v, h2s, 4);
    v *= 1.5f;
    memcpy(h2s, &v, 4);
    snprintf(p, sizeof p, "%s/badscale.safetensors", dir);
    tqt_spit_path(p, f, n);
    snprintf(args, sizeof args, "infer --model '%s' --input '%s/s1.f32'", p, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "conv2 multiplier disagrees with the scales"));
    /* ... and one with a wrong shape */
    snprintf(p, sizeof p, "%s/x7s8.safetensors", dir);
    free(f);
    f = (uint8_t *)tqt_slurp_must(p, &n);
    char *sh = strstr((char *)f + 8, "\"shape\":[256,2592]");
    assert_non_null(sh);
    memcpy(sh, "\"shape\":[256,2593]", 18);
    snprintf(p, sizeof p, "%s/badshape.safetensors", dir);
    tqt_spit_path(p, f, n);
    free(f);
    snprintf(args, sizeof args, "infer --model '%s' --input '%s/s1.f32'", p, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "fc1.weight"));
    assert_non_null(strstr(err, "2593"));
    /* a network over the target's flash budget */
    snprintf(args, sizeof args, "export --model '%s/x7.safetensors' --numeric f32 --format c "
             "--target cortex-m4 --out '%s/f.h'", dir, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "over the cortex-m4 budget"));
    snprintf(p, sizeof p, "%s/f.h", dir);
    assert_int_not_equal(stat(p, &sb), 0);
    /* usage errors */
    snprintf(args, sizeof args, "export --model '%s/x7.safetensors' --numeric s4 --format c "
             "--out '%s/g.h'", dir, dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 2);
    assert_non_null(strstr(err, "--numeric"));
    assert_int_equal(run("export --help", "/dev/null", err, sizeof err), 0);
    /* the stacks header: each distinct frame once */
    snprintf(args, sizeof args, "export --stacks '%s/s1.f32' --count 5 --out '%s/obs.h'", dir,
             dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 0);
    snprintf(p, sizeof p, "%s/obs.h", dir);
    f = (uint8_t *)tqt_slurp_must(p, &n);
    assert_non_null(strstr((char *)f, "#define TQ_OBS_N 5\n#define TQ_OBS_FRAMES 5\n"));
    assert_non_null(strstr((char *)f, "{0, 0, 0, 0},\n    {0, 0, 0, 1},"));
    free(f);
}

/* the deployment report: firmware built and timed under QEMU; bad input */
static void test_report(void **state)
{
    (void)state;
    char args[2048], err[4096], out[600];
    snprintf(out, sizeof out, "%s/report.txt", dir);
    snprintf(args, sizeof args, "report --model '%s/x7.safetensors' --target cortex-m4 --calib "
             "'%s/s0.f32' --input '%s/s1.f32'", dir, dir, dir);
    assert_int_equal(run(args, out, err, sizeof err), 0);
    size_t n;
    char *r = tqt_slurp_must(out, &n);
    char *last = r + n - 1;
    while (last > r && last[-1] != '\n')
        last--;
    long v = 0;
    assert_int_equal(sscanf(last, "mcu_forward_instructions %ld", &v), 1);
    printf("mcu_forward_instructions %ld (CMSIS-NN: 6826040)\n", v);
    assert_true(v > 2966784 && v <= 6826040); /* more than one per MAC; at most CMSIS-NN's */
    for (int l = 0; l < 4; l++) {
        static const char *const names[4] = {"layer conv1 ", "layer conv2 ", "layer fc1 ",
                                              "layer fc2 "};
        assert_non_null(strstr(r, names[l]));
    }
    assert_non_null(strstr(r, "variant s8 stacks 151"));
    assert_non_null(strstr(r, "40 instructions per tick (checked"));
    free(r);
    /* no calibration for a float32 model */
    snprintf(args, sizeof args, "report --model '%s/x7.safetensors' --target cortex-m4", dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "--calib"));
    /* a missing cross toolchain */
    snprintf(args, sizeof args, "report --model '%s/x7.safetensors' --target cortex-m4 --calib "
             "'%s/s0.f32'", dir, dir);
    run_prefix = "PATH=/nonexistent";
    int rc = run(args, "/dev/null", err, sizeof err);
    run_prefix = "";
    assert_int_equal(rc, 1);
    assert_non_null(strstr(err, "arm-none-eabi-gcc not found"));
    /* an unknown target */
    snprintf(args, sizeof args, "report --model '%s/x7.safetensors' --target cortex-m0", dir);
    assert_int_equal(run(args, "/dev/null", err, sizeof err), 2);
    assert_non_null(strstr(err, "unknown --target"));
}

/* make mcu without the cross compiler or QEMU: an error naming the package, not a skip */
static void test_make_mcu_without_tools(void **state)
{
    (void)state;
    char build[1024], cmd[4096], path[1100];
    snprintf(build, sizeof build, "%s", tinyq_bin); /* BUILD/tinyq */
    char *cut = strrchr(build, '/');
    assert_non_null(cut);
    *cut = '\0';
    snprintf(path, sizeof path, "%s/make.txt", dir);
    static const char *const vars[2] = {"ARM_CC=tq-no-such-gcc", "QEMU_ARM=tq-no-such-qemu"};
    static const char *const want[2] = {"tq-no-such-gcc not found (Debian: gcc-arm-none-eabi",
                                        "tq-no-such-qemu not found (Debian: qemu-system-arm)"};
    for (int i = 0; i < 2; i++) {
        snprintf(cmd, sizeof cmd, "make -s --no-print-directory BUILD='%s' %s mcu-tools >'%s' 2>&1",
                 build, vars[i], path);
        int rc = system(cmd);
        assert_true(rc != -1 && WIFEXITED(rc) && WEXITSTATUS(rc) != 0);
        size_t n;
        char *out = tqt_slurp_must(path, &n);
        if (!strstr(out, want[i]))
            fail_msg("make mcu-tools said: %s", out);
        free(out);
    }
}

int main(int argc, char **argv)
{
    (void)argc;
    tinyq_bin = tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_multiplier),
        cmocka_unit_test(test_input),
        cmocka_unit_test(test_gptq),
        cmocka_unit_test(test_calibrated_accuracy),
        cmocka_unit_test(test_commands),
        cmocka_unit_test(test_report),
        cmocka_unit_test(test_make_mcu_without_tools),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
