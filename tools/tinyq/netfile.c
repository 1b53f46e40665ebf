/* tinyq program — reading a network file (see netfile.h). */
#include "netfile.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fileio.h"
#include "tinyq/net.h"
#include "tinyq/safetensors.h"

tq_status tq_file_read_net(float *params, char *err, const char *path, size_t errcap)
{
    uint8_t *file;
    size_t size;
    /* the largest valid file: the data plus a header at its limit */
    size_t max = 8 + (size_t)TQ_ST_MAX_HEADER + 4 * (size_t)TQ_NET_N_PARAMS;
    tq_status st = tq_file_read(&file, &size, err, path, max, errcap);
    if (st != TQ_OK)
        return st;
    tq_st_error e;
    st = tq_st_net_load(params, &e, file, size);
    free(file);
    if (st != TQ_OK && err && errcap) {
        int n = snprintf(err, errcap, "%s: ", path);
        if (n >= 0 && (size_t)n < errcap)
            tq_st_error_message(err + n, &e, errcap - (size_t)n);
    }
    return st;
}
