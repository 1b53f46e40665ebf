/* tinyq simulator — CarRacing track generation, a line-by-line port of Gymnasium's
 * CarRacing._create_track() (spec/carracing.md §3-§4). Every expression keeps Python's
 * operand order so the float64 results are bit-identical. */
#include "tinyq/sim/track.h"

#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846 /* == math.pi */

/* np.sign: sign(0) = 0 */
static double sign0(double v)
{
    return (v > 0.0) ? 1.0 : ((v < 0.0) ? -1.0 : 0.0);
}

/* Python index i (may be negative, >= -n) into a cyclic list of n */
static size_t wrap(long i, size_t n)
{
    long m = (long)n;
    return (size_t)(((i % m) + m) % m);
}

static void compute_kerbs(tq_track *t)
{
    size_t n = t->n;
    const tq_track_point *p = t->pts;
    for (size_t i = 0; i < n; i++) {
        int good = 1;
        double oneside = 0.0;
        for (long neg = 0; neg < TQ_TRACK_BORDER_MIN_COUNT; neg++) {
            double beta1 = p[wrap((long)i - neg, n)].beta;
            double beta2 = p[wrap((long)i - neg - 1, n)].beta;
            good &= fabs(beta1 - beta2) > TQ_TRACK_TURN_RATE * 0.2;
            oneside += sign0(beta1 - beta2);
        }
        good &= fabs(oneside) == (double)TQ_TRACK_BORDER_MIN_COUNT;
        t->kerb[i] = (unsigned char)good;
    }
    /* in place and in this order: flags near 0 wrap onto the end before those are visited */
    for (size_t i = 0; i < n; i++)
        for (long neg = 0; neg < TQ_TRACK_BORDER_MIN_COUNT; neg++)
            t->kerb[wrap((long)i - neg, n)] |= t->kerb[i];
    t->n_kerbs = 0;
    for (size_t i = 0; i < n; i++)
        t->n_kerbs += t->kerb[i];
}

tq_status tq_track_attempt(tq_track *t, tq_pcg64 *rng, int *ok)
{
    if (!t || !rng || !ok)
        return TQ_ERR_ARG;
    *ok = 0;
    double cp_alpha[TQ_TRACK_CHECKPOINTS], cp_x[TQ_TRACK_CHECKPOINTS], cp_y[TQ_TRACK_CHECKPOINTS];
    double start_alpha = 0.0;
    for (int c = 0; c < TQ_TRACK_CHECKPOINTS; c++) {
        /* both draws happen for every c, even where they are overwritten below */
        double noise = tq_pcg64_uniform(rng, 0.0, 2.0 * PI * 1.0 / TQ_TRACK_CHECKPOINTS);
        double alpha = 2.0 * PI * c / TQ_TRACK_CHECKPOINTS + noise;
        double rad = tq_pcg64_uniform(rng, TQ_TRACK_RAD / 3.0, TQ_TRACK_RAD);
        if (c == 0) {
            alpha = 0.0;
            rad = 1.5 * TQ_TRACK_RAD;
        }
        if (c == TQ_TRACK_CHECKPOINTS - 1) {
            alpha = 2.0 * PI * c / TQ_TRACK_CHECKPOINTS;
            start_alpha = 2.0 * PI * (-0.5) / TQ_TRACK_CHECKPOINTS;
            rad = 1.5 * TQ_TRACK_RAD;
        }
        cp_alpha[c] = alpha;
        cp_x[c] = rad * cos(alpha);
        cp_y[c] = rad * sin(alpha);
    }

    double x = 1.5 * TQ_TRACK_RAD, y = 0.0, beta = 0.0;
    long dest_i = 0; /* persistent across iterations, never reset */
    int laps = 0;
    int no_freeze = TQ_TRACK_MAX_POINTS;
    int visited_other_side = 0;
    size_t len = 0;
    tq_track_point *track = t->pts;
    for (;;) {
        double alpha = atan2(y, x);
        if (visited_other_side && alpha > 0.0) {
            laps++;
            visited_other_side = 0;
        }
        if (alpha < 0.0) {
            visited_other_side = 1;
            alpha += 2.0 * PI;
        }
        double dest_x, dest_y;
        for (;;) { /* find destination from checkpoints */
            int failed = 1;
            for (;;) {
                size_t k = (size_t)(dest_i % TQ_TRACK_CHECKPOINTS);
                dest_x = cp_x[k];
                dest_y = cp_y[k];
                if (alpha <= cp_alpha[k]) {
                    failed = 0;
                    break;
                }
                dest_i++;
                if (dest_i % TQ_TRACK_CHECKPOINTS == 0)
                    break;
            }
            if (!failed)
                break;
            alpha -= 2.0 * PI;
        }
        double r1x = cos(beta);
        double r1y = sin(beta);
        double p1x = -r1y;
        double p1y = r1x;
        double dest_dx = dest_x - x;
        double dest_dy = dest_y - y;
        double proj = r1x * dest_dx + r1y * dest_dy;
        while (beta - alpha > 1.5 * PI)
            beta -= 2.0 * PI;
        while (beta - alpha < -1.5 * PI)
            beta += 2.0 * PI;
        double prev_beta = beta;
        proj *= TQ_TRACK_SCALE;
        if (proj > 0.3)
            beta -= fmin(TQ_TRACK_TURN_RATE, fabs(0.001 * proj));
        if (proj < -0.3)
            beta += fmin(TQ_TRACK_TURN_RATE, fabs(0.001 * proj));
        /* moves with the heading from before this iteration's turn (quirk kept) */
        x += p1x * TQ_TRACK_DETAIL_STEP;
        y += p1y * TQ_TRACK_DETAIL_STEP;
        track[len].alpha = alpha;
        track[len].beta = prev_beta * 0.5 + beta * 0.5;
        track[len].x = x;
        track[len].y = y;
        len++;
        if (laps > 4)
            break;
        no_freeze--;
        if (no_freeze == 0)
            break;
    }

    /* the last complete lap: between the two latest crossings of start_alpha */
    long i1 = -1, i2 = -1;
    long i = (long)len;
    for (;;) {
        i--;
        if (i <= 0)
            return TQ_OK; /* failed: fewer than two crossings */
        int pass = track[i].alpha > start_alpha && track[i - 1].alpha <= start_alpha;
        if (pass && i2 == -1) {
            i2 = i;
        } else if (pass && i1 == -1) {
            i1 = i;
            break;
        }
    }
    size_t n = (size_t)(i2 - 1 - i1); /* slice [i1, i2-1) */
    if (n < 2)
        return TQ_OK;
    memmove(track, track + i1, n * sizeof *track);
    t->n = n;

    /* glue check: component-wise, not a dot product (quirk kept) */
    double first_beta = track[0].beta;
    double first_perp_x = cos(first_beta);
    double first_perp_y = sin(first_beta);
    double gx = first_perp_x * (track[0].x - track[n - 1].x);
    double gy = first_perp_y * (track[0].y - track[n - 1].y);
    double well_glued_together = sqrt(gx * gx + gy * gy);
    if (well_glued_together > TQ_TRACK_DETAIL_STEP) {
        t->n = 0;
        return TQ_OK;
    }
    compute_kerbs(t);
    *ok = 1;
    return TQ_OK;
}

tq_status tq_track_generate(tq_track *t, tq_pcg64 *rng)
{
    if (!t || !rng)
        return TQ_ERR_ARG;
    for (int a = 1; a <= TQ_TRACK_MAX_ATTEMPTS; a++) {
        int ok = 0;
        tq_status st = tq_track_attempt(t, rng, &ok);
        if (st != TQ_OK)
            return st;
        if (ok) {
            t->attempts = a;
            return TQ_OK;
        }
    }
    t->n = 0;
    return TQ_ERR_RANGE;
}

tq_status tq_track_generate_seed(tq_track *t, unsigned long long seed)
{
    tq_pcg64 g;
    tq_pcg64_seed(&g, (uint64_t)seed);
    return tq_track_generate(t, &g);
}

tq_status tq_track_tile(const tq_track *t, size_t i, double quad[4][2])
{
    if (!t || !quad || i >= t->n)
        return TQ_ERR_ARG;
    const tq_track_point *p1 = &t->pts[i];
    const tq_track_point *p2 = &t->pts[wrap((long)i - 1, t->n)];
    const double w = TQ_TRACK_WIDTH;
    quad[0][0] = p1->x - w * cos(p1->beta);
    quad[0][1] = p1->y - w * sin(p1->beta);
    quad[1][0] = p1->x + w * cos(p1->beta);
    quad[1][1] = p1->y + w * sin(p1->beta);
    quad[2][0] = p2->x + w * cos(p2->beta);
    quad[2][1] = p2->y + w * sin(p2->beta);
    quad[3][0] = p2->x - w * cos(p2->beta);
    quad[3][1] = p2->y - w * sin(p2->beta);
    return TQ_OK;
}

tq_status tq_track_kerb(const tq_track *t, size_t i, double quad[4][2], int *has, int *red)
{
    if (!t || !quad || !has || !red || i >= t->n)
        return TQ_ERR_ARG;
    *has = t->kerb[i] != 0;
    *red = (int)(i % 2);
    if (!*has)
        return TQ_OK;
    const tq_track_point *p1 = &t->pts[i];
    const tq_track_point *p2 = &t->pts[wrap((long)i - 1, t->n)];
    const double w = TQ_TRACK_WIDTH, wb = TQ_TRACK_WIDTH + TQ_TRACK_BORDER;
    double side = sign0(p2->beta - p1->beta);
    quad[0][0] = p1->x + side * w * cos(p1->beta);
    quad[0][1] = p1->y + side * w * sin(p1->beta);
    quad[1][0] = p1->x + side * wb * cos(p1->beta);
    quad[1][1] = p1->y + side * wb * sin(p1->beta);
    quad[2][0] = p2->x + side * wb * cos(p2->beta);
    quad[2][1] = p2->y + side * wb * sin(p2->beta);
    quad[3][0] = p2->x + side * w * cos(p2->beta);
    quad[3][1] = p2->y + side * w * sin(p2->beta);
    return TQ_OK;
}
