/* tinyq — random number generators. State is always a caller-owned argument.
 *
 * tq_rng:   the agent's small fast generator (PCG32, XSH-RR, 64-bit state). Used for weight
 *           init, epsilon-greedy and replay sampling. Same seed -> same stream on every target.
 * tq_pcg64: numpy-compatible Generator(PCG64(SeedSequence(seed))), needed so the simulator
 *           draws exactly the numbers Gymnasium draws (spec/carracing.md §2). 128-bit
 *           arithmetic is done in two uint64 halves so it also builds for Cortex-M. */
#ifndef TINYQ_RNG_H
#define TINYQ_RNG_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- agent RNG (PCG32) ------------------------------------------------------------------ */

typedef struct tq_rng {
    uint64_t state;
    uint64_t inc; /* always odd */
} tq_rng;

/* Seed with a 64-bit seed and a stream selector (independent sequences per stream). */
void tq_rng_seed(tq_rng *rng, uint64_t seed, uint64_t stream);
/* Next 32 uniformly distributed bits. */
uint32_t tq_rng_u32(tq_rng *rng);
/* Uniform integer in [0, n), unbiased (Lemire's method). n must be > 0. */
uint32_t tq_rng_below(tq_rng *rng, uint32_t n);
/* Uniform float in [0, 1) with 24 random bits. */
float tq_rng_f32(tq_rng *rng);

/* ---- numpy-compatible SeedSequence + PCG64 ---------------------------------------------- */

typedef struct tq_pcg64 {
    uint64_t state_hi, state_lo; /* 128-bit LCG state */
    uint64_t inc_hi, inc_lo;     /* 128-bit odd increment */
    uint32_t buffered;           /* high half of the last 64-bit draw, for next32 */
    int has_buffered;            /* 1 if `buffered` is valid */
} tq_pcg64;

/* numpy SeedSequence(seed).generate_state(n_words, uint32) into out[n_words], for a
 * non-negative integer seed up to 2^64-1 (no spawn key, pool size 4). */
void tq_seedseq_generate_u32(uint32_t *out, /* (n_words) */
                             size_t n_words, uint64_t seed);

/* Equivalent of numpy.random.Generator(PCG64(SeedSequence(seed))). */
void tq_pcg64_seed(tq_pcg64 *g, uint64_t seed);
/* PCG64.next64 / next32 (next32 returns the low half of a 64-bit draw, buffers the high). */
uint64_t tq_pcg64_next64(tq_pcg64 *g);
uint32_t tq_pcg64_next32(tq_pcg64 *g);
/* Generator.random(): (next64 >> 11) * 2^-53, in [0, 1). */
double tq_pcg64_double(tq_pcg64 *g);
/* Generator.uniform(low, high) = low + (high - low) * random(). */
double tq_pcg64_uniform(tq_pcg64 *g, double low, double high);
/* Generator.integers(0, n) for 1 <= n <= 2^32 - 1 with numpy's default int64 dtype:
 * Lemire's bounded draw on 32-bit outputs, exactly as numpy consumes the stream. */
uint32_t tq_pcg64_integers(tq_pcg64 *g, uint32_t n);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_RNG_H */
