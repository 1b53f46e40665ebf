/* tinyq program — model files with metadata (model_file.h). */
#include "model_file.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fileio.h"
#include "tinyq/net.h"
#include "tinyq/preprocess.h"
#include "tinyq/safetensors.h"

#ifndef TQ_VERSION_STRING
#define TQ_VERSION_STRING "unknown"
#endif

int model_save(const char *path, const float *params, int action_repeat, char *err,
               size_t errcap)
{
    char repeat[16];
    snprintf(repeat, sizeof repeat, "%d", action_repeat);
    const tq_st_meta meta[] = {
        {"format", "pt"},
        {"tinyq_version", TQ_VERSION_STRING},
        {"numeric", "f32"},
        {"action_repeat", repeat},
        {"frame_stack", "4"},
        {"preprocess", TQ_PP_DESCRIPTION},
    };
    const size_t n_meta = sizeof meta / sizeof meta[0];
    size_t size = tq_st_net_save_meta_size(meta, n_meta), written = 0;
    uint8_t *buf = malloc(size ? size : 1);
    if (!buf) {
        snprintf(err, errcap, "%s: out of memory", path);
        return 0;
    }
    tq_st_error e;
    tq_status st = tq_st_net_save_meta(buf, &written, &e, params, meta, size, n_meta);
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

int model_load(const char *path, float *params, int *action_repeat, char *err, size_t errcap)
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
    int ok = 0;
    tq_status st = tq_st_net_load(tmp, &e, data, size);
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
    *action_repeat = (int)repeat;
    ok = 1;
done:
    free(tmp);
    free(data);
    return ok;
}
