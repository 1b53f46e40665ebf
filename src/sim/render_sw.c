/* tinyq simulator — the software rasterizer of the observation (needs no OSMesa). */
#include "render_internal.h"

#include <math.h>
#include <string.h>

/* ---- software rasterizer (the observation's default path) ------------------------------
 * Same draw list, same sample grid and the same sample-centre rule as the GL pass, so both
 * give the same picture up to GL's 8-bit sub-pixel snapping on edges; it exists because
 * llvmpipe costs ~0.7 ms per frame whatever is drawn (fences, state, copy-out).
 *
 * No sample buffer: every sample row is kept as runs of one colour. Polygons are set up once,
 * listed per observation row (4 sample rows) in draw order, and painted into the runs, which
 * cost per span instead of per sample; the runs are then box-filtered. The result is the same
 * as filling 4x4 samples per pixel and averaging them. */

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the run filter assumes little-endian colour words (R in the low byte)"
#endif
_Static_assert(TQ_RENDER_OBS_SS == 4, "the run filter is written for 4x4 samples");
_Static_assert(TQ_RENDER_MAX_POLYS <= 65535, "row lists hold 16-bit polygon indices");

/* Edges of one polygon in sample space (x right, y = sample row from the bottom). */
static int sw_setup(sw_poly *sp, const float *v, int n, uint32_t col)
{
    const float kx = (float)OBS_FB_W / (float)CANVAS_W;
    const float ky = (float)OBS_FB_H / (float)(CANVAS_H - PLAY_Y0);
    float x[MAX_POLY_VERTS], y[MAX_POLY_VERTS];
    float ymin = 1e30f, ymax = -1e30f;
    for (int i = 0; i < n; i++) {
        x[i] = v[2 * i] * kx;
        y[i] = (v[2 * i + 1] - (float)PLAY_Y0) * ky;
        ymin = y[i] < ymin ? y[i] : ymin; /* not fminf: without -ffast-math it is a call */
        ymax = y[i] > ymax ? y[i] : ymax;
    }
    /* rows whose centre j + 0.5 lies in [ymin, ymax) */
    if (!rnd_centre_span(ymin, ymax, 0, OBS_FB_H, &sp->j0, &sp->j1))
        return 0;
    /* per edge: y range [lo, hi) and x at y = 0 plus slope, so a row costs no division */
    int ne = 0;
    for (int i = 0, k = n - 1; i < n; k = i++) {
        if (y[k] == y[i])
            continue; /* horizontal edges never cross a row centre half-open-wise */
        float slope = (x[i] - x[k]) / (y[i] - y[k]);
        sp->elo[ne] = y[k] < y[i] ? y[k] : y[i];
        sp->ehi[ne] = y[k] < y[i] ? y[i] : y[k];
        sp->ex0[ne] = x[k] - y[k] * slope;
        sp->eds[ne] = slope;
        ne++;
    }
    sp->ne = ne;
    sp->col = col;
    return 1;
}

/* Samples [*a, *b) of row j the polygon covers (centre rule); 0 if none. */
static int sw_span(const sw_poly *sp, int j, int *a, int *b)
{
    const float yc = (float)j + 0.5f;
    float xl = 1e30f, xr = -1e30f;
    for (int e = 0; e < sp->ne; e++) {
        if (sp->elo[e] <= yc && yc < sp->ehi[e]) {
            float xi = sp->ex0[e] + yc * sp->eds[e];
            xl = xi < xl ? xi : xl;
            xr = xi > xr ? xi : xr;
        }
    }
    return rnd_centre_span(xl, xr, 0, OBS_FB_W, a, b); /* none if no edge crossed */
}

/* A sample row as runs: run k covers [x[k], x[k + 1]) (x[n] = OBS_FB_W) in colour c[k]. */
static void run_reset(sw_runs *rr)
{
    rr->n = 1;
    rr->x[0] = 0;
    rr->c[0] = 0; /* black: outside the playfield square */
}

/* Index of the run holding sample s (binary search). */
static int run_find(const sw_runs *rr, int s)
{
    int lo = 0, hi = rr->n - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) / 2;
        if (rr->x[mid] <= s)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

/* Paints [a, b) in colour col over the runs (painter's order). */
static void run_paint(sw_runs *rr, int a, int b, uint32_t col)
{
    int i = run_find(rr, a), j = run_find(rr, b - 1);
    int end_j = j + 1 < rr->n ? rr->x[j + 1] : OBS_FB_W;
    int left = rr->x[i] < a ? i + 1 : i;      /* runs kept on the left (run i cut at a) */
    int right = end_j > b ? j : j + 1;        /* first run kept on the right (run j from b) */
    int tail = rr->n - right, dst = left + 1; /* the right part moves to just after the span */
    memmove(rr->x + dst, rr->x + right, sizeof rr->x[0] * (size_t)tail);
    memmove(rr->c + dst, rr->c + right, sizeof rr->c[0] * (size_t)tail);
    rr->x[left] = (uint16_t)a;
    rr->c[left] = col;
    if (end_j > b)
        rr->x[dst] = (uint16_t)b;
    rr->n = dst + tail;
}

/* Adds the runs of one sample row into per-pixel sums: R and B in the 16-bit lanes of rb,
 * G in g (16 samples x 255 < 65536). */
static void run_accumulate(const sw_runs *rr, uint32_t *rb, uint32_t *g)
{
    for (int k = 0; k < rr->n; k++) {
        int s = rr->x[k], e = k + 1 < rr->n ? rr->x[k + 1] : OBS_FB_W;
        uint32_t crb = rr->c[k] & 0x00FF00FFu, cg = (rr->c[k] >> 8) & 0xFFu;
        int p0 = s >> 2, p1 = (e - 1) >> 2;
        if (p0 == p1) {
            rb[p0] += crb * (uint32_t)(e - s);
            g[p0] += cg * (uint32_t)(e - s);
            continue;
        }
        rb[p0] += crb * (uint32_t)(4 * (p0 + 1) - s);
        g[p0] += cg * (uint32_t)(4 * (p0 + 1) - s);
        for (int p = p0 + 1; p < p1; p++) {
            rb[p] += crb * 4u;
            g[p] += cg * 4u;
        }
        rb[p1] += crb * (uint32_t)(e - 4 * p1);
        g[p1] += cg * (uint32_t)(e - 4 * p1);
    }
}

/* Sample path for frames with many small polygons (the zoomed-out first frames), where a
 * span costs less as samples than as run surgery: fill a 4x4-per-pixel buffer, then filter. */
static void sw_fill_samples(tq_renderer *r, size_t n)
{
    memset(r->fb_cpu, 0, sizeof(uint32_t) * OBS_FB_W * OBS_FB_H);
    for (size_t i = 0; i < n; i++) {
        const sw_poly *sp = &r->sw[i];
        for (int j = sp->j0; j < sp->j1; j++) {
            int a, b;
            if (!sw_span(sp, j, &a, &b))
                continue;
            uint32_t *row = r->fb_cpu + (size_t)j * OBS_FB_W;
            for (int x = a; x < b; x++)
                row[x] = sp->col;
        }
    }
}

static void downsample_obs4(const uint32_t *fb, uint8_t *rgb)
{
    uint32_t rb[OBS_FB_W], g[OBS_FB_W]; /* column sums of the 4 sample rows of one obs row */
    for (int y = 0; y < OBS_PLAY_ROWS; y++) {
        const uint32_t *s0 = fb + (size_t)(OBS_FB_H - 1 - 4 * y) * OBS_FB_W;
        const uint32_t *s1 = s0 - OBS_FB_W, *s2 = s1 - OBS_FB_W, *s3 = s2 - OBS_FB_W;
        for (int x = 0; x < OBS_FB_W; x++) {
            rb[x] = (s0[x] & 0x00FF00FFu) + (s1[x] & 0x00FF00FFu) + (s2[x] & 0x00FF00FFu) +
                    (s3[x] & 0x00FF00FFu);
            g[x] = ((s0[x] >> 8) & 0xFFu) + ((s1[x] >> 8) & 0xFFu) + ((s2[x] >> 8) & 0xFFu) +
                   ((s3[x] >> 8) & 0xFFu);
        }
        uint8_t *dst = rgb + (size_t)y * TQ_OBS_W * 3;
        for (int x = 0; x < TQ_OBS_W; x++) {
            uint32_t srb = rb[4 * x] + rb[4 * x + 1] + rb[4 * x + 2] + rb[4 * x + 3];
            uint32_t sg = g[4 * x] + g[4 * x + 1] + g[4 * x + 2] + g[4 * x + 3];
            /* little-endian words hold R in the low byte (memory order R, G, B, A) */
            int c[3] = {(int)((srb & 0xFFFFu) + 15) / 16 - OBS_BIAS,
                        (int)(sg + 15) / 16 - OBS_BIAS,
                        (int)((srb >> 16) + 15) / 16 - OBS_BIAS};
            for (int k = 0; k < 3; k++)
                dst[3 * x + k] = (uint8_t)(c[k] < 0 ? 0 : c[k]);
        }
    }
}

/* Run path: polygons listed per observation row in draw order, painted as runs. */
static void sw_draw_runs(tq_renderer *r, size_t n, uint8_t *rgb)
{
    uint32_t *start = r->row_start; /* OBS_PLAY_ROWS + 1 offsets into row_list */
    memset(start, 0, sizeof(uint32_t) * (OBS_PLAY_ROWS + 1));
    for (size_t i = 0; i < n; i++)
        for (int k = r->sw[i].j0 / 4; k <= (r->sw[i].j1 - 1) / 4; k++)
            start[k + 1]++;
    for (int k = 0; k < OBS_PLAY_ROWS; k++)
        start[k + 1] += start[k];
    uint32_t fill[OBS_PLAY_ROWS];
    memcpy(fill, start, sizeof fill);
    for (size_t i = 0; i < n; i++) /* in draw order, so each row's list keeps painter's order */
        for (int k = r->sw[i].j0 / 4; k <= (r->sw[i].j1 - 1) / 4; k++)
            r->row_list[fill[k]++] = (uint16_t)i;

    for (int k = 0; k < OBS_PLAY_ROWS; k++) {
        /* sample rows 4k..4k+3 counted from the bottom = observation row 83 - k */
        uint32_t rb[TQ_OBS_W], g[TQ_OBS_W];
        memset(rb, 0, sizeof rb);
        memset(g, 0, sizeof g);
        for (int q = 0; q < 4; q++) {
            sw_runs *rr = &r->runs;
            const int j = 4 * k + q;
            run_reset(rr);
            for (uint32_t e = start[k]; e < start[k + 1]; e++) {
                const sw_poly *sp = &r->sw[r->row_list[e]];
                int a, b;
                if (j >= sp->j0 && j < sp->j1 && sw_span(sp, j, &a, &b))
                    run_paint(rr, a, b, sp->col);
            }
            run_accumulate(rr, rb, g);
        }
        uint8_t *dst = rgb + (size_t)(OBS_PLAY_ROWS - 1 - k) * TQ_OBS_W * 3;
        for (int x = 0; x < TQ_OBS_W; x++) {
            /* ceil(mean of 16) - bias, as downsample_obs4() */
            int c[3] = {(int)((rb[x] & 0xFFFFu) + 15) / 16 - OBS_BIAS,
                        (int)(g[x] + 15) / 16 - OBS_BIAS,
                        (int)((rb[x] >> 16) + 15) / 16 - OBS_BIAS};
            for (int m = 0; m < 3; m++)
                dst[3 * x + m] = (uint8_t)(c[m] < 0 ? 0 : c[m]);
        }
    }
}

/* Both paths decide every sample alike, so their pictures are bit-identical; the threshold
 * only picks the faster one. Measured on seed 0 (visible polygons: runs / samples ms):
 * reset 680: 0.44 / 0.30; step 10, 122: 0.21 / 0.18; step 20, 75: 0.17 / 0.17;
 * step 60, 43: 0.11 / 0.16; step 150, 15: 0.07 / 0.14. */
#define SW_RUNS_MAX_POLYS 80

void tq_rnd_sw_draw_obs(tq_renderer *r, uint8_t *rgb)
{
    size_t n = 0;
    for (size_t i = 0; i < r->n_poly; i++) {
        const poly_rec *pr = &r->polys[i];
        uint32_t col;
        memcpy(&col, pr->rgba, 4); /* memory order R, G, B, A */
        if (sw_setup(&r->sw[n], r->pv + 2 * (size_t)pr->first, pr->n, col))
            n++;
    }
    if (n > SW_RUNS_MAX_POLYS) {
        sw_fill_samples(r, n);
        downsample_obs4(r->fb_cpu, rgb);
    } else {
        sw_draw_runs(r, n, rgb);
    }
}

