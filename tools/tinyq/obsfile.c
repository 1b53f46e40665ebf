/* tinyq program — observation stacks file reader and writer (see obsfile.h). */
#include "obsfile.h"

#include <string.h>

static void size_msg(char *err, size_t errcap, const char *path, unsigned long long bytes)
{
    snprintf(err, errcap,
             "%s: %llu bytes is not a positive multiple of one sample "
             "(4x84x84 float32 = %zu bytes)",
             path, bytes, TQ_OBS_SAMPLE_BYTES);
}

int tq_obs_begin(tq_obs_reader *r, char *err, FILE *f, uint64_t size, const char *path,
                 uint8_t *raw, size_t errcap)
{
    r->f = f;
    r->path = path;
    r->n = 0;
    r->raw = raw;
    if (size != UINT64_MAX && (size == 0 || size % TQ_OBS_SAMPLE_BYTES != 0)) {
        size_msg(err, errcap, path, (unsigned long long)size);
        return 0;
    }
    return 1;
}

/* x <- one sample decoded from little-endian bytes (any host byte order); 0 if finite, else
 * 1 with *bad = the first non-finite element */
static int decode_sample(float *x, const uint8_t *b, size_t *bad)
{
    for (size_t i = 0; i < (size_t)TQ_NET_IN_SIZE; i++, b += 4) {
        uint32_t u = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 |
                     (uint32_t)b[3] << 24;
        if ((u & 0x7f800000u) == 0x7f800000u) {
            *bad = i;
            return 1;
        }
        memcpy(&x[i], &u, 4);
    }
    return 0;
}

int tq_obs_next(tq_obs_reader *r, float *x, char *err, size_t errcap)
{
    size_t got = fread(r->raw, 1, TQ_OBS_SAMPLE_BYTES, r->f);
    if (got != TQ_OBS_SAMPLE_BYTES) {
        if (ferror(r->f)) {
            snprintf(err, errcap, "%s: read error", r->path);
            return -1;
        }
        if (got != 0 || r->n == 0) { /* a stream of unknown size ended badly */
            size_msg(err, errcap, r->path, r->n * (unsigned long long)TQ_OBS_SAMPLE_BYTES + got);
            return -1;
        }
        return 0;
    }
    size_t bad;
    if (decode_sample(x, r->raw, &bad)) {
        snprintf(err, errcap, "%s: sample %llu, element %zu is not finite", r->path, r->n, bad);
        return -1;
    }
    r->n++;
    return 1;
}

int tq_obs_write(FILE *f, const float *x)
{
    static uint8_t buf[TQ_OBS_SAMPLE_BYTES]; /* program code: one sample at a time */
    uint8_t *b = buf;
    for (size_t i = 0; i < (size_t)TQ_NET_IN_SIZE; i++, b += 4) {
        uint32_t u;
        memcpy(&u, &x[i], 4);
        for (int k = 0; k < 4; k++)
            b[k] = (uint8_t)(u >> (8 * k));
    }
    return fwrite(buf, 1, sizeof buf, f) == sizeof buf;
}
