/* tinyq simulator — CarRacing track generation (spec/carracing.md §3-§4), pure double C.
 *
 * Reproduces Gymnasium CarRacing-v3's _create_track() exactly: same RNG draws (numpy
 * PCG64, tinyq/rng.h), same float64 arithmetic in the same order, same quirks (component-wise
 * glue metric, move with the pre-turn heading, averaged beta, cyclic kerb extension in place).
 * For the same seed the points equal Gymnasium's env.unwrapped.track bit for bit. */
#ifndef TINYQ_SIM_TRACK_H
#define TINYQ_SIM_TRACK_H

#include <stddef.h>

#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Geometry constants of car_racing.py, metres (SCALE = 6). */
#define TQ_TRACK_SCALE 6.0
#define TQ_TRACK_RAD (900.0 / TQ_TRACK_SCALE)          /* 150 */
#define TQ_TRACK_PLAYFIELD (2000.0 / TQ_TRACK_SCALE)   /* out-of-bounds half size, 333.33 */
#define TQ_TRACK_DETAIL_STEP (21.0 / TQ_TRACK_SCALE)   /* 3.5, point spacing */
#define TQ_TRACK_TURN_RATE 0.31
#define TQ_TRACK_WIDTH (40.0 / TQ_TRACK_SCALE)         /* half width of the road */
#define TQ_TRACK_BORDER (8.0 / TQ_TRACK_SCALE)         /* kerb width */
#define TQ_TRACK_BORDER_MIN_COUNT 4
#define TQ_TRACK_CHECKPOINTS 12
#define TQ_TRACK_MAX_POINTS 2500 /* walk budget (no_freeze); a kept lap is far shorter */
#define TQ_TRACK_MAX_ATTEMPTS 1000 /* ~6 % of attempts fail; 1000 failures in a row = bug */

/* One track point as Gymnasium stores it: (alpha, beta, x, y). */
typedef struct tq_track_point {
    double alpha; /* polar angle of the point (rad), as used by the walk */
    double beta;  /* road direction: (cos beta, sin beta) points to the car's right */
    double x, y;  /* metres */
} tq_track_point;

typedef struct tq_track {
    tq_track_point pts[TQ_TRACK_MAX_POINTS]; /* kept lap: pts[0..n-1] (scratch while walking) */
    unsigned char kerb[TQ_TRACK_MAX_POINTS]; /* kerb flag per point/tile (spec §4) */
    size_t n;                                /* number of points = number of tiles N */
    size_t n_kerbs;                          /* number of set kerb flags */
    int attempts;                            /* attempts used by the last generate (>= 1) */
} tq_track;

/* One attempt of _create_track() drawing from rng (24 uniforms). Returns TQ_OK and sets
 * *ok = 1 on success (t filled, kerb flags computed) or *ok = 0 when the attempt fails (no
 * closed lap, or the glue check); the stream then simply continues, as in Gymnasium. */
tq_status tq_track_attempt(tq_track *t, tq_pcg64 *rng, int *ok);

/* Attempts until one succeeds (Gymnasium's reset loop); t->attempts counts them.
 * TQ_ERR_RANGE after TQ_TRACK_MAX_ATTEMPTS failures (never seen; guards an endless loop). */
tq_status tq_track_generate(tq_track *t, tq_pcg64 *rng);

/* Convenience: seed a fresh numpy-compatible stream with `seed` and generate. */
tq_status tq_track_generate_seed(tq_track *t, unsigned long long seed);

/* Road tile i (0 <= i < n): joins point i and point i-1 (cyclic; tile 0 spans last -> 0).
 * quad gets the 4 vertices in Gymnasium's order: P1-W*r1, P1+W*r1, P2+W*r2, P2-W*r2. */
tq_status tq_track_tile(const tq_track *t, size_t i, double quad[4][2]);

/* Kerb of tile i. *has = 0 if point i is not flagged (quad untouched), else *has = 1 and quad
 * gets the kerb quad on the inside of the bend; *red = 1 for odd i (red), 0 for white. */
tq_status tq_track_kerb(const tq_track *t, size_t i, double quad[4][2], int *has, int *red);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_TRACK_H */
