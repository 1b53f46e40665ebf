/* tinyq program — reading and writing an observation stacks file (the input of `tinyq infer`): raw
 * little-endian float32 of shape (N, 4, 84, 84), N >= 1 from the size, every value finite.
 * Apart from the command so the tests and the fuzzer (tests/fuzz/fuzz_obsfile.c) can drive it.
 * Host code. */
#ifndef TINYQ_OBSFILE_H
#define TINYQ_OBSFILE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "tinyq/net.h"

#define TQ_OBS_SAMPLE_BYTES ((size_t)TQ_NET_IN_SIZE * 4)

typedef struct tq_obs_reader {
    FILE *f;
    const char *path;     /* for messages */
    unsigned long long n; /* samples read so far */
    uint8_t *raw;         /* (TQ_OBS_SAMPLE_BYTES) caller scratch */
} tq_obs_reader;

/* Starts reading f; size is its size in bytes, or UINT64_MAX for a stream (tq_file_open).
 * A known size that is not a positive multiple of one sample is refused here. Returns 1, or 0
 * with err = "PATH: ..." (errcap bytes). */
int tq_obs_begin(tq_obs_reader *r, char *err, FILE *f, uint64_t size, const char *path,
                 uint8_t *raw, size_t errcap);

/* x (TQ_NET_IN_SIZE floats) <- the next sample. Returns 1 for a sample, 0 at the end of a
 * file of whole samples (after at least one), -1 with err set for a read error, a partial or
 * missing last sample, or a value that is not finite. */
int tq_obs_next(tq_obs_reader *r, float *x, char *err, size_t errcap);

/* Appends one sample x (TQ_NET_IN_SIZE floats) to f as little-endian float32 (any host byte
 * order). Returns 1, or 0 when the write failed (errno set by stdio). */
int tq_obs_write(FILE *f, const float *x);

#endif /* TINYQ_OBSFILE_H */
