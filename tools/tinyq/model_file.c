/* tinyq program — model files with metadata (model_file.h). */
#include "model_file.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fileio.h"
#include "tinyq/net.h"
#include "tinyq/net_fx.h"
#include "tinyq/preprocess.h"
#include "tinyq/safetensors.h"

#ifndef TQ_VERSION_STRING
#define TQ_VERSION_STRING "unknown"
#endif

/* the tensors of an fx network file: the 8 parameter tensors as I16 and one I32 exponent
 * "<name>_exp" of shape [1] each, pointing into q and s */
static void fx_spec(tq_st_tensor *spec, char names[][40], int16_t *q, tq_net_fx_scales *s)
{
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    tq_st_net_spec(spec, NULL, NULL);
    for (size_t k = 0; k < nt; k++) {
        spec[k].dtype = TQ_ST_I16;
        spec[k].dst = NULL;
        spec[k].src = NULL;
        spec[k].idst = q + t[k].offset;
        spec[k].isrc = q + t[k].offset;
        tq_st_tensor *e = &spec[nt + k];
        memset(e, 0, sizeof *e);
        snprintf(names[k], 40, "%s_exp", t[k].name);
        e->name = names[k];
        e->dtype = TQ_ST_I32;
        e->ndim = 1;
        e->shape[0] = 1;
        e->idst = &s->e[k];
        e->isrc = &s->e[k];
    }
}

#define FX_SPEC_N (2 * TQ_NET_N_TENSORS)

static int save_spec(const char *path, const tq_st_tensor *spec, size_t n, const char *numeric,
                     int action_repeat, char *err, size_t errcap)
{
    char repeat[16];
    snprintf(repeat, sizeof repeat, "%d", action_repeat);
    const tq_st_meta meta[] = {
        {"format", "pt"},
        {"tinyq_version", TQ_VERSION_STRING},
        {"numeric", numeric},
        {"action_repeat", repeat},
        {"frame_stack", "4"},
        {"preprocess", TQ_PP_DESCRIPTION},
        {"fx_format", MODEL_FX_FORMAT},
    };
    /* the fx description only in fx files */
    const size_t n_meta = sizeof meta / sizeof meta[0] - (strcmp(numeric, "fx") != 0);
    size_t size = 0, written = 0;
    tq_st_error e;
    tq_status st = tq_st_save_meta_size(&size, &e, spec, meta, n, n_meta);
    uint8_t *buf = st == TQ_OK ? malloc(size ? size : 1) : NULL;
    if (st == TQ_OK && !buf) {
        snprintf(err, errcap, "%s: out of memory", path);
        return 0;
    }
    if (st == TQ_OK)
        st = tq_st_save_meta(buf, &written, &e, spec, meta, size, n, n_meta);
    if (st != TQ_OK) {
        char msg[256];
        tq_st_error_message(msg, &e, sizeof msg);
        snprintf(err, errcap, "%s: %s", path, msg);
        free(buf);
        return 0;
    }
    st = tq_file_write_atomic(err, path, buf, written, errcap);
    free(buf);
    return st == TQ_OK;
}

int model_save(const char *path, const float *params, int action_repeat, char *err,
               size_t errcap)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    tq_st_net_spec(spec, NULL, params);
    return save_spec(path, spec, TQ_NET_N_TENSORS, "f32", action_repeat, err, errcap);
}

int model_save_fx(const char *path, const int16_t *q, const tq_net_fx_scales *s,
                  int action_repeat, char *err, size_t errcap)
{
    tq_st_tensor spec[FX_SPEC_N];
    char names[TQ_NET_N_TENSORS][40];
    tq_net_fx_scales sc = *s;
    fx_spec(spec, names, (int16_t *)(uintptr_t)q, &sc);
    return save_spec(path, spec, FX_SPEC_N, "fx", action_repeat, err, errcap);
}

/* loads an fx network file into q and s (untouched on failure) with its checks */
static int load_fx(const char *path, const uint8_t *data, size_t size, int16_t *q,
                   tq_net_fx_scales *s, char *err, size_t errcap)
{
    tq_st_tensor spec[FX_SPEC_N];
    tq_st_span spans[FX_SPEC_N];
    char names[TQ_NET_N_TENSORS][40];
    int16_t *tq = malloc((size_t)TQ_NET_N_PARAMS * sizeof *tq);
    tq_net_fx_scales ts;
    if (!tq) {
        snprintf(err, errcap, "%s: out of memory", path);
        return 0;
    }
    fx_spec(spec, names, tq, &ts);
    tq_st_error e;
    int ok = 0;
    if (tq_st_load(spans, &e, spec, data, FX_SPEC_N, size) != TQ_OK) {
        char msg[256];
        tq_st_error_message(msg, &e, sizeof msg);
        snprintf(err, errcap, "%s: fx network: %s", path, msg);
        goto done;
    }
    char val[32];
    int found = 0;
    if (tq_st_meta_get(val, &found, data, "numeric", sizeof val, size) == TQ_OK && found &&
        strcmp(val, "fx") != 0) {
        snprintf(err, errcap, "%s: int16 (I16) tensors but metadata numeric '%s' (expected fx)",
                 path, val);
        goto done;
    }
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t k = 0; k < nt; k++) {
        if (ts.e[k] < TQ_FX_EXP_MIN || ts.e[k] > TQ_FX_EXP_MAX) {
            snprintf(err, errcap, "%s: tensor '%s': exponent %d outside %d..%d", path, names[k],
                     ts.e[k], TQ_FX_EXP_MIN, TQ_FX_EXP_MAX);
            goto done;
        }
        for (size_t i = 0; i < t[k].count; i++)
            if (tq[t[k].offset + i] < TQ_FX16_MIN) {
                snprintf(err, errcap,
                         "%s: tensor '%s': element %zu is -32768 (fx16 is -32767..32767)", path,
                         t[k].name, i);
                goto done;
            }
    }
    memcpy(q, tq, (size_t)TQ_NET_N_PARAMS * sizeof *tq);
    *s = ts;
    ok = 1;
done:
    free(tq);
    return ok;
}

int model_load(const char *path, float *params, int *action_repeat, char *err, size_t errcap)
{
    return model_load_ex(path, params, NULL, NULL, NULL, action_repeat, err, errcap);
}

int model_load_ex(const char *path, float *params, int16_t *fx, tq_net_fx_scales *scales,
                  int *numeric, int *action_repeat, char *err, size_t errcap)
{
    uint8_t *data = NULL;
    size_t size = 0;
    if (tq_file_read(&data, &size, err, path, (size_t)64 << 20, errcap) != TQ_OK)
        return 0;
    tq_st_error e;
    float *tmp = malloc((size_t)TQ_NET_N_PARAMS * sizeof *tmp);
    if (!tmp) {
        free(data);
        snprintf(err, errcap, "%s: out of memory", path);
        return 0;
    }
    int ok = 0, is_fx = 0;
    int16_t *q = NULL;
    tq_net_fx_scales sc;
    tq_status st = tq_st_net_load(tmp, &e, data, size);
    if (st != TQ_OK && e.code == TQ_ST_E_DTYPE && strcmp(e.name, "conv1.weight") == 0 &&
        strcmp(e.dtype, "I16") == 0) {
        /* an fx network (tinyq train --numeric fx, tinyq export --numeric fx) */
        q = malloc((size_t)TQ_NET_N_PARAMS * sizeof *q);
        if (!q) {
            snprintf(err, errcap, "%s: out of memory", path);
            goto done;
        }
        if (!load_fx(path, data, size, q, &sc, err, errcap))
            goto done;
        tq_net_fx_to_f32(tmp, q, &sc);
        is_fx = 1;
        st = TQ_OK;
    }
    if (st != TQ_OK) {
        char msg[256];
        tq_st_error_message(msg, &e, sizeof msg);
        snprintf(err, errcap, "%s: %s", path, msg);
        goto done;
    }
    char val[32];
    int found = 0;
    st = tq_st_meta_get(val, &found, data, "action_repeat", sizeof val, size);
    long repeat = 1;
    if (st == TQ_OK && found) {
        char *end;
        repeat = strtol(val, &end, 10);
        if (val[0] < '1' || val[0] > '9' || *end || repeat < 1 || repeat > 64)
            st = TQ_ERR_RANGE;
    }
    if (st != TQ_OK) {
        snprintf(err, errcap, "%s: metadata action_repeat '%s' is not an integer in 1..64", path,
                 val);
        goto done;
    }
    memcpy(params, tmp, (size_t)TQ_NET_N_PARAMS * sizeof *tmp);
    if (is_fx && fx) {
        memcpy(fx, q, (size_t)TQ_NET_N_PARAMS * sizeof *q);
        *scales = sc;
    }
    if (numeric)
        *numeric = is_fx;
    *action_repeat = (int)repeat;
    ok = 1;
done:
    free(q);
    free(tmp);
    free(data);
    return ok;
}
