/* tinyq program — networks in their numeric variants, stacks, calibration (model.h). */
#include "model.h"
#include "model_file.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fileio.h"
#include "tinyq/safetensors.h"
#include "tinyq/sim/outfile.h"

#define MAX_STACKS_BYTES ((size_t)1 << 31) /* 19,000 stacks: far more than calibration needs */

int tqm_read_stacks(const char *cmd, float **x, size_t *n, const char *path)
{
    char err[4200];
    uint8_t *d;
    size_t size;
    tq_status st = tq_file_read(&d, &size, err, path, MAX_STACKS_BYTES, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq %s: %s\n", cmd, err);
        return 1;
    }
    if (size == 0 || size % TQM_STACK_BYTES != 0) {
        fprintf(stderr,
                "tinyq %s: %s: %zu bytes is not a positive multiple of one observation stack "
                "(4x84x84 float32 = %zu bytes)\n",
                cmd, path, size, TQM_STACK_BYTES);
        free(d);
        return 1;
    }
    float *v = malloc(size);
    if (!v) {
        free(d);
        fprintf(stderr, "tinyq %s: out of memory reading %s\n", cmd, path);
        return 1;
    }
    for (size_t i = 0; i < size / 4; i++) {
        uint32_t u = (uint32_t)d[4 * i] | (uint32_t)d[4 * i + 1] << 8 |
                     (uint32_t)d[4 * i + 2] << 16 | (uint32_t)d[4 * i + 3] << 24;
        memcpy(&v[i], &u, 4);
        if (!(v[i] >= 0.0f && v[i] <= 1.0f)) {
            fprintf(stderr,
                    "tinyq %s: %s: stack %zu, element %zu is %g, not a gray level in [0, 1]\n",
                    cmd, path, i / TQ_NET_IN_SIZE, i % TQ_NET_IN_SIZE, (double)v[i]);
            free(d);
            free(v);
            return 1;
        }
    }
    free(d);
    *x = v;
    *n = size / TQM_STACK_BYTES;
    return 0;
}

/* ---- the int8 safetensors layout ------------------------------------------------------ */

#define S8_TENSORS 27

static void put_t(tq_st_tensor *t, const char *name, int dtype, int ndim, const uint64_t *shape,
                  void *p)
{
    memset(t, 0, sizeof *t);
    t->name = name;
    t->dtype = dtype;
    t->ndim = ndim;
    for (int d = 0; d < ndim; d++)
        t->shape[d] = shape[d];
    if (dtype == TQ_ST_F32)
        t->dst = p, t->src = p;
    else
        t->idst = p, t->isrc = p;
}

/* the tensors of an int8 network file, pointing into m and s */
static void s8_spec(tq_st_tensor *t, tq_net_s8 *m, tq_net_s8_scales *s)
{
    static const uint64_t c1[4] = {16, 4, 8, 8}, c2[4] = {32, 16, 4, 4}, f1[2] = {256, 2592},
                          f2[2] = {5, 256}, n16[1] = {16}, n32[1] = {32}, n256[1] = {256},
                          n5[1] = {5}, n1[1] = {1};
    int k = 0;
    put_t(&t[k++], "conv1.weight", TQ_ST_I8, 4, c1, m->conv1_w);
    put_t(&t[k++], "conv1.bias", TQ_ST_I32, 1, n16, m->conv1_b);
    put_t(&t[k++], "conv1.weight_scale", TQ_ST_F32, 1, n16, s->conv1_w);
    put_t(&t[k++], "conv1.multiplier", TQ_ST_I32, 1, n16, m->conv1_m);
    put_t(&t[k++], "conv1.shift", TQ_ST_I32, 1, n16, m->conv1_s);
    put_t(&t[k++], "conv2.weight", TQ_ST_I8, 4, c2, m->conv2_w);
    put_t(&t[k++], "conv2.bias", TQ_ST_I32, 1, n32, m->conv2_b);
    put_t(&t[k++], "conv2.weight_scale", TQ_ST_F32, 1, n32, s->conv2_w);
    put_t(&t[k++], "conv2.multiplier", TQ_ST_I32, 1, n32, m->conv2_m);
    put_t(&t[k++], "conv2.shift", TQ_ST_I32, 1, n32, m->conv2_s);
    put_t(&t[k++], "fc1.weight", TQ_ST_I8, 2, f1, m->fc1_w);
    put_t(&t[k++], "fc1.bias", TQ_ST_I32, 1, n256, m->fc1_b);
    put_t(&t[k++], "fc1.weight_scale", TQ_ST_F32, 1, n256, s->fc1_w);
    put_t(&t[k++], "fc1.multiplier", TQ_ST_I32, 1, n256, m->fc1_m);
    put_t(&t[k++], "fc1.shift", TQ_ST_I32, 1, n256, m->fc1_s);
    put_t(&t[k++], "fc2.weight", TQ_ST_I16, 2, f2, m->fc2_w);
    put_t(&t[k++], "fc2.bias", TQ_ST_I32, 1, n5, m->fc2_b);
    put_t(&t[k++], "fc2.weight_scale", TQ_ST_F32, 1, n1, &s->fc2_w);
    put_t(&t[k++], "input.scale", TQ_ST_F32, 1, n1, &s->in);
    put_t(&t[k++], "input.zero_point", TQ_ST_I32, 1, n1, &m->in_zp);
    put_t(&t[k++], "h1.scale", TQ_ST_F32, 1, n1, &s->h1);
    put_t(&t[k++], "h1.zero_point", TQ_ST_I32, 1, n1, &m->h1_zp);
    put_t(&t[k++], "h2.scale", TQ_ST_F32, 1, n1, &s->h2);
    put_t(&t[k++], "h2.zero_point", TQ_ST_I32, 1, n1, &m->h2_zp);
    put_t(&t[k++], "h3.scale", TQ_ST_F32, 1, n1, &s->h3);
    put_t(&t[k++], "h3.zero_point", TQ_ST_I32, 1, n1, &m->h3_zp);
    put_t(&t[k++], "q.scale", TQ_ST_F32, 1, n1, &s->q);
}

static int load_s8(const char *cmd, tqm_model *m, const uint8_t *file, size_t size,
                   const char *path)
{
    tq_st_tensor spec[S8_TENSORS];
    tq_st_span spans[S8_TENSORS];
    tq_st_error e;
    m->s8 = calloc(1, sizeof *m->s8);
    if (!m->s8) {
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    s8_spec(spec, m->s8, &m->scales);
    tq_status st = tq_st_load(spans, &e, spec, file, S8_TENSORS, size);
    if (st != TQ_OK) {
        char msg[512];
        tq_st_error_message(msg, &e, sizeof msg);
        fprintf(stderr, "tinyq %s: %s: int8 network: %s%s\n", cmd, path, msg,
                e.code == TQ_ST_E_DTYPE && strcmp(e.name, "fc2.weight") == 0
                    ? " (an int8 file of an earlier tinyq, with int8 fc2 weights and h3: export "
                      "it again from the float32 model)"
                    : "");
        return 1;
    }
    tq_net_s8_fold(m->s8);
    const char *what;
    size_t idx;
    if (tq_quant_check(m->s8, &m->scales, &what, &idx) != TQ_OK) {
        fprintf(stderr, "tinyq %s: %s: int8 network: %s (element %zu)%s\n", cmd, path, what, idx,
                m->s8->h2_zp == -128 ? " (an int8 file of an earlier tinyq, with int8 h2 of zero "
                                       "point -128: export it again from the float32 model)"
                                     : "");
        return 1;
    }
    m->has_s8 = 1;
    return 0;
}

int tqm_quantize(const char *cmd, tqm_model *m, const float *x, size_t n)
{
    static tq_quant_calib c; /* program code: 24 KiB of histograms */
    float *ws = malloc(tq_quant_calib_ws_size_f32() * sizeof *ws);
    if (!m->s8)
        m->s8 = calloc(1, sizeof *m->s8);
    if (!ws || !m->s8) {
        free(ws);
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    tq_quant_calib_init(&c);
    /* GPTQ rounding of the int8 weights (quant.h): 55 MB of Hessians + 59 MB of workspace */
    double *hess = malloc(tq_quant_hessian_size_f64() * sizeof *hess);
    double *gws = malloc(tq_quant_gptq_ws_size_f64() * sizeof *gws);
    if (!hess || !gws) {
        free(ws), free(hess), free(gws);
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    tq_status st = TQ_OK;
    for (int pass = 0; pass < 2 && st == TQ_OK; pass++) {
        for (size_t i = 0; i < n && st == TQ_OK; i++)
            st = tq_quant_calib_observe(&c, ws, m->params, x + i * TQ_NET_IN_SIZE);
        if (pass == 0 && st == TQ_OK) {
            st = tq_quant_calib_next_pass(&c);
            tq_quant_calib_use_hessian(&c, hess);
        }
    }
    free(ws);
    tq_quant_config cfg = tq_quant_default_config();
    if (st == TQ_OK)
        st = tq_quant_net_s8(m->s8, &m->scales, m->params, &c, &cfg);
    if (st == TQ_OK && !m->nearest)
        st = tq_quant_gptq_s8(m->s8, gws, m->params, &m->scales, &c);
    free(hess), free(gws);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq %s: quantizing the network: %s%s\n", cmd, tq_status_str(st),
                st == TQ_ERR_RANGE ? " (a bias or multiplier does not fit int32)" : "");
        return 1;
    }
    m->has_s8 = 1;
    return 0;
}

int tqm_load_buffer(const char *cmd, tqm_model *m, const uint8_t *file, size_t size,
                    const char *path)
{
    memset(m, 0, sizeof *m);
    m->action_repeat = 1;
    char err[4200];
    m->params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *m->params);
    if (!m->params) {
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    tq_st_error e;
    tq_status st = tq_st_net_load(m->params, &e, file, size);
    int rc = 0;
    if (st == TQ_OK) {
        m->has_f32 = 1;
        char val[16];
        int found = 0;
        if (tq_st_meta_get(val, &found, file, "action_repeat", sizeof val, size) == TQ_OK &&
            found) {
            long r = strtol(val, NULL, 10);
            m->action_repeat = r >= 1 && r <= 64 ? (int)r : 1; /* kept by export --numeric fx */
        }
    } else if (e.code == TQ_ST_E_DTYPE && strcmp(e.name, "conv1.weight") == 0 &&
               strcmp(e.dtype, "I16") == 0) {
        m->fx = malloc((size_t)TQ_NET_N_PARAMS * sizeof *m->fx);
        int numeric = 0;
        if (!m->fx) {
            fprintf(stderr, "tinyq %s: out of memory\n", cmd);
            rc = 1;
        } else if (!model_parse_ex(path, file, size, m->params, m->fx, &m->fx_scales, &numeric,
                                   &m->action_repeat, err, sizeof err)) {
            fprintf(stderr, "tinyq %s: %s\n", cmd, err);
            rc = 1;
        } else {
            m->has_fx = m->has_f32 = 1;
        }
    } else if (e.code == TQ_ST_E_DTYPE && strcmp(e.name, "conv1.weight") == 0 &&
               strcmp(e.dtype, "I8") == 0) {
        rc = load_s8(cmd, m, file, size, path);
    } else {
        tq_st_error_message(err, &e, sizeof err);
        fprintf(stderr, "tinyq %s: %s: %s\n", cmd, path, err);
        rc = 1;
    }
    if (rc)
        tqm_free(m);
    return rc;
}

int tqm_load(const char *cmd, tqm_model *m, const char *path, int want_s8, const char *calib)
{
    memset(m, 0, sizeof *m);
    char err[4200];
    uint8_t *file;
    size_t size;
    size_t max = 8 + (size_t)TQ_ST_MAX_HEADER + 4 * (size_t)TQ_NET_N_PARAMS;
    if (tq_file_read(&file, &size, err, path, max, sizeof err) != TQ_OK) {
        fprintf(stderr, "tinyq %s: %s\n", cmd, err);
        return 1;
    }
    int rc = tqm_load_buffer(cmd, m, file, size, path);
    free(file);
    m->nearest = want_s8 == TQM_S8_NEAREST;
    if (rc == 0 && want_s8 && !m->has_s8) {
        if (!calib) {
            fprintf(stderr,
                    "tinyq %s: %s is a float32 network: the int8 variant needs --calib STACKS "
                    "(observation stacks from tinyq rollout --stacks)\n",
                    cmd, path);
            rc = 1;
        } else {
            float *x;
            size_t n;
            rc = tqm_read_stacks(cmd, &x, &n, calib);
            if (rc == 0) {
                rc = tqm_quantize(cmd, m, x, n);
                free(x);
            }
        }
    }
    if (rc)
        tqm_free(m);
    return rc;
}

void tqm_free(tqm_model *m)
{
    free(m->params);
    free(m->fx);
    free(m->infer_ws_fx);
    free(m->s8);
    memset(m, 0, sizeof *m);
}

/* ---- writers -------------------------------------------------------------------------- */

static int write_whole(const char *cmd, const char *path, const uint8_t *buf, size_t n)
{
    char err[4200];
    if (tq_file_write_atomic(err, path, buf, n, sizeof err) != TQ_OK) {
        fprintf(stderr, "tinyq %s: %s\n", cmd, err);
        return 1;
    }
    return 0;
}

int tqm_save_f32(const char *cmd, const char *path, const float *params)
{
    size_t cap = tq_st_net_save_size(), written;
    uint8_t *buf = malloc(cap);
    tq_st_error e;
    if (!buf) {
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    tq_status st = tq_st_net_save(buf, &written, &e, params, cap);
    int rc = st != TQ_OK;
    if (rc) {
        char msg[512];
        tq_st_error_message(msg, &e, sizeof msg);
        fprintf(stderr, "tinyq %s: %s\n", cmd, msg);
    } else
        rc = write_whole(cmd, path, buf, written);
    free(buf);
    return rc;
}

int tqm_save_s8(const char *cmd, const char *path, const tq_net_s8 *m, const tq_net_s8_scales *s)
{
    tq_st_tensor spec[S8_TENSORS];
    tq_net_s8_scales sc = *s;
    s8_spec(spec, (tq_net_s8 *)m, &sc); /* only read (isrc/src) by the writer */
    size_t cap, written;
    tq_st_error e;
    tq_status st = tq_st_save_size(&cap, &e, spec, S8_TENSORS);
    uint8_t *buf = st == TQ_OK ? malloc(cap) : NULL;
    if (st == TQ_OK && !buf)
        st = TQ_ERR_NOMEM;
    if (st == TQ_OK)
        st = tq_st_save(buf, &written, &e, spec, cap, S8_TENSORS);
    int rc = st != TQ_OK;
    if (rc) {
        char msg[512];
        tq_st_error_message(msg, &e, sizeof msg);
        fprintf(stderr, "tinyq %s: %s: %s\n", cmd, tq_status_str(st), msg);
    } else
        rc = write_whole(cmd, path, buf, written);
    free(buf);
    return rc;
}

/* C text through a temporary file */
static int c_open(const char *cmd, tq_outfile *o, const char *path)
{
    int e = tq_outfile_open(o, path);
    if (e) {
        fprintf(stderr, "tinyq %s: cannot write %s: %s\n", cmd, path, strerror(e));
        return 1;
    }
    return 0;
}

static int c_close(const char *cmd, tq_outfile *o, const char *path)
{
    int ok = !ferror(o->f);
    const char *step = NULL;
    int e = tq_outfile_close(o, path, ok, 0, &step);
    if (e || !ok) {
        fprintf(stderr, "tinyq %s: writing %s failed%s%s\n", cmd, path, e ? ": " : "",
                e ? strerror(e) : "");
        return 1;
    }
    return 0;
}

static void c_i8(FILE *f, const char *name, const int8_t *v, size_t n)
{
    fprintf(f, "    .%s = {", name);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "%s%d,", i % 32 == 0 ? "\n        " : "", v[i]);
    fprintf(f, "\n    },\n");
}

static void c_i16(FILE *f, const char *name, const int16_t *v, size_t n)
{
    fprintf(f, "    .%s = {", name);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "%s%d,", i % 12 == 0 ? "\n        " : "", (int)v[i]);
    fprintf(f, "\n    },\n");
}

static void c_i32(FILE *f, const char *name, const int32_t *v, size_t n)
{
    fprintf(f, "    .%s = {", name);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "%s%" PRId32 ",", i % 8 == 0 ? "\n        " : "", v[i]);
    fprintf(f, "\n    },\n");
}

int tqm_write_c_s8(const char *cmd, const char *path, const tq_net_s8 *m,
                   const tq_net_s8_scales *s, const char *source)
{
    tq_outfile o;
    if (c_open(cmd, &o, path))
        return 1;
    FILE *f = o.f;
    fprintf(f, "/* int8 network exported by tinyq export from %s: const data (flash).\n"
               " * Q-value of action a = q[a] * TQ_MODEL_Q_SCALE (tq_net_infer_s8). */\n"
               "#include \"tinyq/net_s8.h\"\n\n"
               "#if TQ_NET_S8_FORMAT != %d\n"
               "#error \"exported for int8 format %d (net_s8.h; int16 h2, h3, fc2): export again\"\n"
               "#endif\n\n"
               "#define TQ_MODEL_Q_SCALE %a /* %.9g */\n"
               "#define TQ_MODEL_IN_ZP %d\n\n"
               "static const tq_net_s8 tq_model_s8 = {\n",
            source, TQ_NET_S8_FORMAT, TQ_NET_S8_FORMAT, (double)s->q, (double)s->q,
            (int)m->in_zp);
    c_i8(f, "conv1_w", m->conv1_w, sizeof m->conv1_w);
    c_i8(f, "conv2_w", m->conv2_w, sizeof m->conv2_w);
    c_i8(f, "fc1_w", m->fc1_w, sizeof m->fc1_w);
    c_i16(f, "fc2_w", m->fc2_w, sizeof m->fc2_w / sizeof m->fc2_w[0]);
#define I32(field) c_i32(f, #field, m->field, sizeof m->field / sizeof m->field[0])
    I32(conv1_b), I32(conv2_b), I32(fc1_b), I32(fc2_b);
    I32(conv1_kb), I32(conv2_kb), I32(fc1_kb), I32(fc2_kb);
    I32(conv1_m), I32(conv2_m), I32(fc1_m), I32(conv1_s), I32(conv2_s), I32(fc1_s);
#undef I32
    fprintf(f, "    .in_zp = %d, .h1_zp = %d, .h2_zp = %d, .h3_zp = %d,\n};\n", (int)m->in_zp,
            (int)m->h1_zp, (int)m->h2_zp, (int)m->h3_zp);
    return c_close(cmd, &o, path);
}

int tqm_write_c_f32(const char *cmd, const char *path, const float *params, const char *source)
{
    tq_outfile o;
    if (c_open(cmd, &o, path))
        return 1;
    FILE *f = o.f;
    fprintf(f, "/* float32 network exported by tinyq export from %s: the parameter block of\n"
               " * net.h (const data, flash), exact as hexadecimal floats. */\n"
               "#include \"tinyq/net.h\"\n\n"
               "static const float tq_model_f32[TQ_NET_N_PARAMS] = {",
            source);
    for (size_t i = 0; i < (size_t)TQ_NET_N_PARAMS; i++)
        fprintf(f, "%s%af,", i % 6 == 0 ? "\n    " : "", (double)params[i]);
    fprintf(f, "\n};\n");
    return c_close(cmd, &o, path);
}

int tqm_write_c_stacks(const char *cmd, const char *path, const float *x, size_t n)
{
    enum { FR = 84 * 84 };
    if (n > 1000) {
        fprintf(stderr, "tinyq %s: %zu stacks: at most 1000 go into a C header\n", cmd, n);
        return 1;
    }
    int8_t(*frames)[FR] = malloc(4 * n * sizeof *frames);
    uint16_t(*index)[4] = malloc(n * sizeof *index);
    if (!frames || !index) {
        free(frames);
        free(index);
        fprintf(stderr, "tinyq %s: out of memory\n", cmd);
        return 1;
    }
    size_t nf = 0;
    int rc = 0;
    for (size_t s = 0; s < n && !rc; s++)
        for (int k = 0; k < 4 && !rc; k++) {
            int8_t fr[FR];
            if (tq_quant_input_s8(fr, x + s * TQ_NET_IN_SIZE + (size_t)k * FR, FR) != TQ_OK) {
                fprintf(stderr, "tinyq %s: stack %zu is not gray levels in [0, 1]\n", cmd, s);
                rc = 1;
                break;
            }
            size_t j = 0;
            while (j < nf && memcmp(frames[j], fr, FR) != 0)
                j++;
            if (j == nf)
                memcpy(frames[nf++], fr, FR);
            index[s][k] = (uint16_t)j;
        }
    tq_outfile o;
    if (!rc)
        rc = c_open(cmd, &o, path);
    if (!rc) {
        FILE *f = o.f;
        fprintf(f, "/* %zu observation stacks as int8 (gray - 128) for firmware, exported by tinyq\n"
                   " * export --stacks: each distinct 84x84 frame once, stack s = frames\n"
                   " * tq_obs_index[s][0..3], oldest first. In section .obs (not model flash). */\n"
                   "#include <stdint.h>\n\n#define TQ_OBS_N %zu\n#define TQ_OBS_FRAMES %zu\n\n"
                   "__attribute__((section(\".obs\"))) static const int8_t "
                   "tq_obs_frames[TQ_OBS_FRAMES][84 * 84] = {\n",
                n, n, nf);
        for (size_t j = 0; j < nf; j++) {
            fprintf(f, "    {");
            for (int i = 0; i < FR; i++)
                fprintf(f, "%s%d,", i % 32 == 0 ? "\n        " : "", frames[j][i]);
            fprintf(f, "\n    },\n");
        }
        fprintf(f, "};\n\nstatic const uint16_t tq_obs_index[TQ_OBS_N][4] = {\n");
        for (size_t s = 0; s < n; s++)
            fprintf(f, "    {%u, %u, %u, %u},\n", index[s][0], index[s][1], index[s][2],
                    index[s][3]);
        fprintf(f, "};\n");
        rc = c_close(cmd, &o, path);
    }
    free(frames);
    free(index);
    return rc;
}

void tqm_print_f32(const float *q)
{
    int best = 0;
    for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
        printf("%.9g ", (double)q[a]);
        if (q[a] > q[best])
            best = a;
    }
    printf("%d\n", best);
}

void tqm_print_s8(const int32_t *q, const tq_net_s8_scales *s, int raw)
{
    if (raw) {
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
            printf("%" PRId32 " ", q[a]);
    } else {
        float qf[TQ_NET_N_ACTIONS];
        tq_quant_q_f32(qf, q, s);
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
            printf("%.9g ", (double)qf[a]);
    }
    printf("%d\n", tq_net_greedy_s8(q));
}
