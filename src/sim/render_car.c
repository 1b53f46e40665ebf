/* tinyq simulator — the car of the observation drawn as pygame draws it (spec §9.2 items 4
 * and 7): aliased fills on the 1000x800 canvas, then smoothscale's shrink to 96x96.
 *
 * Why: the car is the scene's finest detail (a wheel is ~9 canvas pixels wide, under one
 * observation pixel), so the 4x4 samples per pixel of the sample path quantise its coverage
 * to quarters and move its edges by up to a quarter pixel: measured against Gymnasium, up to
 * 20 levels on the wheels, about half of the network's Q-value error on an observation
 * (tools/conformance/lockstep.py). Here the pixels of the car's footprint are recomputed
 * exactly: the car polygons with pygame 2's draw.polygon rule (vertices truncated to int,
 * scanline intersections by floor division, spans inclusive; checked against pygame 2.6.1 on
 * 300 random polygons, all identical), the background under them at canvas resolution from
 * the same draw list (pixel centres, as the sample path), and pygame's SSE smoothscale (14-bit
 * counters, pmulhuw products, saturation; identical to pygame 2.6.1 on random images). Only
 * the observation pixels whose shrink footprint holds a car pixel are replaced. */
#include "render_internal.h"

#include <math.h>
#include <string.h>

#define SRC_W 1000 /* the canvas */
#define SRC_H 800
#define ONE 0x4000 /* smoothscale's SSE fixed point */

/* smoothscale's shrink walk along one axis (src -> 96), tabulated once by
 * tq_rnd_car_init: for each source index its arrival counter and the output it accumulates
 * into, and for each output the source index that closes it. */
static void axis_fill(car_axis *a, int src, int dst)
{
    a->space = ONE * src / dst;
    a->recip = 0x40000000 / a->space;
    int c = a->space, d = 0;
    for (int o = 0; o <= TQ_OBS_W; o++)
        a->close[o] = -1;
    for (int i = 0; i < src; i++) {
        a->cnt[i] = c;
        a->out[i] = (int16_t)d;
        if (c > ONE) {
            c -= ONE;
        } else {
            a->close[d] = i;
            d++;
            c += a->space - ONE;
        }
    }
}

void tq_rnd_car_init(tq_renderer *r)
{
    axis_fill(&r->car_ax, SRC_W, TQ_OBS_W);
    axis_fill(&r->car_ay, SRC_H, TQ_OBS_H);
}

/* Outputs source index s contributes to: [*lo, *hi]. */
static void axis_at(const car_axis *a, int s, int *lo, int *hi)
{
    *lo = a->out[s];
    *hi = a->cnt[s] > ONE ? *lo : *lo + 1;
}

/* First source index of output o's walk (the one closing o - 1, whose remainder starts o;
 * 0 for o = 0) and the counter on arrival there. */
static void axis_start(const car_axis *a, int o, int *s, int *counter)
{
    *s = o == 0 ? 0 : a->close[o - 1];
    *counter = a->cnt[*s];
}

/* Background colour of canvas pixels along one row: painter's order over the non-car
 * polygons at pixel centres (x + 0.5, y + 0.5) in the draw list's coordinates (which carry
 * the sample path's +0.5 and the road's outline growth), the centre rule of sw_span. */
static void paint_background(const tq_renderer *r, const uint16_t *list, int n_list, int y_up,
                             int x0, int w, uint32_t *row)
{
    memset(row, 0, (size_t)w * sizeof row[0]); /* black outside the playfield square */
    const float yc = (float)y_up + 0.5f;
    for (int k = 0; k < n_list; k++) {
        const poly_rec *pr = &r->polys[list[k]];
        const float *v = r->pv + 2 * (size_t)pr->first;
        float xl = 1e30f, xr = -1e30f;
        for (int i = 0, j = pr->n - 1; i < pr->n; j = i++) {
            float ya = v[2 * j + 1], yb = v[2 * i + 1];
            float lo = ya < yb ? ya : yb, hi = ya < yb ? yb : ya;
            if (!(lo <= yc && yc < hi))
                continue;
            float xa = v[2 * j], xb = v[2 * i];
            float xi = xa + (yc - ya) * (xb - xa) / (yb - ya);
            xl = xi < xl ? xi : xl;
            xr = xi > xr ? xi : xr;
        }
        int a, b;
        if (!rnd_centre_span(xl, xr, x0, w, &a, &b))
            continue;
        uint32_t col;
        memcpy(&col, pr->rgba, 4); /* memory order R, G, B, A */
        for (int x = a; x < b; x++)
            row[x] = col;
    }
}

typedef struct patch {
    uint32_t *px;  /* h rows (top-down canvas rows y_td0..) x w, RGBA bytes in memory order */
    int x0, w;     /* canvas columns [x0, x0 + w) */
    int y_td0, h;  /* canvas rows from the top [y_td0, y_td0 + h) */
} patch;

/* pygame's horizontal line at pre-flip row y, columns [xa, xb] inclusive (either order). */
static void patch_hline(patch *p, int xa, int xb, int y_pre, const uint8_t rgb[3])
{
    int y = (SRC_H - 1 - y_pre) - p->y_td0; /* the canvas is flipped after drawing */
    if (y < 0 || y >= p->h)
        return;
    int a = (xa < xb ? xa : xb) - p->x0, b = (xa < xb ? xb : xa) - p->x0;
    a = a < 0 ? 0 : a;
    b = b > p->w - 1 ? p->w - 1 : b;
    uint8_t rgba[4] = {rgb[0], rgb[1], rgb[2], 255};
    uint32_t col;
    memcpy(&col, rgba, 4);
    for (int x = a; x <= b; x++)
        p->px[(size_t)y * (size_t)p->w + (size_t)x] = col;
}

static int floor_div(int a, int b) /* b > 0 */
{
    int q = a / b;
    return (a % b != 0 && a < 0) ? q - 1 : q;
}

/* pygame 2 draw.polygon(width = 0), i.e. draw_fillpoly on the truncated vertices. */
static void patch_fillpoly(patch *p, const car_poly *cp)
{
    int px[MAX_POLY_VERTS] = {0}, py[MAX_POLY_VERTS] = {0}, n = cp->n;
    for (int i = 0; i < n; i++) {
        px[i] = (int)cp->v[i][0]; /* Python int(): towards zero (the car is on screen) */
        py[i] = (int)cp->v[i][1];
    }
    int miny = py[0], maxy = py[0], minx = px[0], maxx = px[0];
    for (int i = 1; i < n; i++) {
        miny = py[i] < miny ? py[i] : miny;
        maxy = py[i] > maxy ? py[i] : maxy;
        minx = px[i] < minx ? px[i] : minx;
        maxx = px[i] > maxx ? px[i] : maxx;
    }
    if (miny == maxy) { /* one pixel high */
        patch_hline(p, minx, maxx, miny, cp->rgb);
        return;
    }
    for (int y = miny; y <= maxy; y++) {
        int xs[MAX_POLY_VERTS], m = 0;
        for (int i = 0; i < n; i++) {
            int ip = i ? i - 1 : n - 1, x1, y1, x2, y2;
            if (py[ip] < py[i]) {
                x1 = px[ip], y1 = py[ip], x2 = px[i], y2 = py[i];
            } else if (py[ip] > py[i]) {
                x1 = px[i], y1 = py[i], x2 = px[ip], y2 = py[ip];
            } else {
                continue;
            }
            if ((y >= y1 && y < y2) || (y == maxy && y2 == maxy))
                xs[m++] = floor_div((y - y1) * (x2 - x1), y2 - y1) + x1;
        }
        for (int i = 1; i < m; i++) /* sort (at most 8) */
            for (int j = i; j > 0 && xs[j - 1] > xs[j]; j--) {
                int t = xs[j];
                xs[j] = xs[j - 1];
                xs[j - 1] = t;
            }
        for (int k = 0; k + 1 < m; k += 2)
            patch_hline(p, xs[k], xs[k + 1], y, cp->rgb);
    }
    for (int i = 0; i < n; i++) { /* horizontal edges strictly inside the y range */
        int ip = i ? i - 1 : n - 1;
        if (miny < py[i] && py[ip] == py[i] && py[i] < maxy)
            patch_hline(p, px[i], px[ip], py[i], cp->rgb);
    }
}

void tq_rnd_car_patch(tq_renderer *r, uint8_t *rgb)
{
    if (r->n_car == 0)
        return;
    int cx0 = SRC_W, cx1 = -1, cy0 = SRC_H, cy1 = -1; /* car pixels, pre-flip rows */
    for (int k = 0; k < r->n_car; k++)
        for (int i = 0; i < r->car[k].n; i++) {
            double x = r->car[k].v[i][0], y = r->car[k].v[i][1];
            if (!(x >= 0.0 && x < SRC_W && y >= 0.0 && y < SRC_H))
                return; /* partly off the canvas (never at the game's zoom): keep the samples */
            cx0 = (int)x < cx0 ? (int)x : cx0;
            cx1 = (int)x > cx1 ? (int)x : cx1;
            cy0 = (int)y < cy0 ? (int)y : cy0;
            cy1 = (int)y > cy1 ? (int)y : cy1;
        }
    const car_axis *ax = &r->car_ax, *ay = &r->car_ay;
    int ox0, ox1, oy0, oy1, lo, hi;
    axis_at(ax, cx0, &ox0, &hi);
    axis_at(ax, cx1, &lo, &ox1);
    axis_at(ay, SRC_H - 1 - cy1, &oy0, &hi); /* top-down rows after the flip */
    axis_at(ay, SRC_H - 1 - cy0, &lo, &oy1);
    oy1 = oy1 > OBS_PLAY_ROWS - 1 ? OBS_PLAY_ROWS - 1 : oy1; /* the HUD rows are not ours */
    if (oy0 > oy1 || ox1 > TQ_OBS_W - 1 || ax->close[ox1] < 0 || ay->close[oy1] < 0)
        return; /* at the picture's edge (never at the game's zoom): keep the samples */
    int xs, xc0, ys, yc0;
    axis_start(ax, ox0, &xs, &xc0);
    axis_start(ay, oy0, &ys, &yc0);
    const int xe = ax->close[ox1], ye = ay->close[oy1]; /* the indices that close them */
    patch p = {r->car_patch, xs, xe - xs + 1, ys, ye - ys + 1};
    if (p.w > CAR_PATCH_MAX || p.h > CAR_PATCH_MAX)
        return; /* a car this large is not the game's view: keep the samples */

    /* background: the polygons before the car that reach the patch */
    uint16_t *list = r->row_list; /* free between frames: the sample path is done */
    int n_list = 0;
    const float px0 = (float)p.x0, px1 = (float)(p.x0 + p.w) + 1.0f;
    const float py0 = (float)(SRC_H - p.y_td0 - p.h) - 1.0f, py1 = (float)(SRC_H - p.y_td0) + 1.0f;
    for (size_t i = 0; i < r->car_first; i++) {
        const poly_rec *pr = &r->polys[i];
        const float *v = r->pv + 2 * (size_t)pr->first;
        float x0 = v[0], x1 = v[0], y0 = v[1], y1 = v[1];
        for (int k = 1; k < pr->n; k++) {
            x0 = v[2 * k] < x0 ? v[2 * k] : x0;
            x1 = v[2 * k] > x1 ? v[2 * k] : x1;
            y0 = v[2 * k + 1] < y0 ? v[2 * k + 1] : y0;
            y1 = v[2 * k + 1] > y1 ? v[2 * k + 1] : y1;
        }
        if (x1 >= px0 && x0 <= px1 && y1 >= py0 && y0 <= py1)
            list[n_list++] = (uint16_t)i;
    }
    for (int y = 0; y < p.h; y++)
        paint_background(r, list, n_list, SRC_H - 1 - (p.y_td0 + y), p.x0, p.w,
                         p.px + (size_t)y * (size_t)p.w);
    for (int k = 0; k < r->n_car; k++) /* wheels, their stripes, the hull: spec order */
        patch_fillpoly(&p, &r->car[k]);

    /* smoothscale: X shrink of each patch row into outputs ox0..ox1, then Y shrink */
    const int nx = ox1 - ox0 + 1;
    uint16_t *xrow = r->car_xrows; /* p.h rows x nx x RGB, the X pass's 8-bit results */
    for (int y = 0; y < p.h; y++) {
        const uint8_t *src = (const uint8_t *)(p.px + (size_t)y * (size_t)p.w); /* RGBA */
        uint16_t *dst = xrow + (size_t)y * (size_t)nx * 3;
        unsigned acc[3] = {0, 0, 0};
        int cnt = xc0, d = ox0 - 1; /* the first index closes ox0 - 1 (unless ox0 = 0) */
        if (ox0 == 0)
            d = 0;
        for (int x = 0; x < p.w && d <= ox1; x++) {
            if (cnt > ONE) {
                for (int ch = 0; ch < 3; ch++)
                    acc[ch] = (acc[ch] + src[4 * x + ch]) & 0xFFFFu;
                cnt -= ONE;
            } else {
                unsigned frac = (unsigned)(ONE - cnt);
                for (int ch = 0; ch < 3; ch++) {
                    unsigned p4 = (unsigned)src[4 * x + ch] << 2;
                    unsigned v = (((acc[ch] + ((p4 * (unsigned)cnt) >> 16)) & 0xFFFFu) *
                                  (unsigned)ax->recip) >> 16;
                    if (d >= ox0)
                        dst[(d - ox0) * 3 + ch] = (uint16_t)(v > 255 ? 255 : v);
                    acc[ch] = (p4 * frac) >> 16;
                }
                d++;
                cnt += ax->space - ONE;
            }
        }
    }
    unsigned yacc[TQ_OBS_W * 3];
    memset(yacc, 0, sizeof yacc);
    int cnt = yc0, d = oy0 == 0 ? 0 : oy0 - 1;
    for (int y = 0; y < p.h && d <= oy1; y++) {
        const uint16_t *src = xrow + (size_t)y * (size_t)nx * 3;
        if (cnt > ONE) {
            for (int i = 0; i < nx * 3; i++)
                yacc[i] = (yacc[i] + src[i]) & 0xFFFFu;
            cnt -= ONE;
        } else {
            unsigned frac = (unsigned)(ONE - cnt);
            for (int i = 0; i < nx * 3; i++) {
                unsigned p4 = (unsigned)src[i] << 2;
                unsigned v = (((yacc[i] + ((p4 * (unsigned)cnt) >> 16)) & 0xFFFFu) *
                              (unsigned)ay->recip) >> 16;
                if (d >= oy0)
                    rgb[((size_t)d * TQ_OBS_W + (size_t)ox0) * 3 + (size_t)i] =
                        (uint8_t)(v > 255 ? 255 : v);
                yacc[i] = (p4 * frac) >> 16;
            }
            d++;
            cnt += ay->space - ONE;
        }
    }
}
