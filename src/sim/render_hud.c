/* tinyq simulator — the indicator panel (spec §9.2): speed, ABS, steering and gyro bars and
 * the score digits, all axis-aligned rectangles, integrated exactly per output pixel. */
#include "render_internal.h"

#include <math.h>
#include <string.h>

static void hud_add(tq_renderer *r, double x0, double y0, double x1, double y1, float cr,
                    float cg, float cb)
{
    if (r->n_hud >= HUD_MAX_RECTS)
        return;
    hud_rect *h = &r->hud[r->n_hud++];
    h->x0 = fmin(x0, x1);
    h->x1 = fmax(x0, x1);
    h->y0 = fmin(y0, y1);
    h->y1 = fmax(y0, y1);
    h->rgb[0] = cr;
    h->rgb[1] = cg;
    h->rgb[2] = cb;
}

/* pygame.draw.polygon fills every pixel its outline touches, so a bar from a to b covers
 * the whole pixels floor(a) .. floor(b): a hairline bar is still one pixel wide. */
static void hud_bar(tq_renderer *r, double x0, double y0, double x1, double y1, float cr,
                    float cg, float cb)
{
    double lx = floor(fmin(x0, x1)), hx = floor(fmax(x0, x1)) + 1.0;
    double ly = floor(fmin(y0, y1)), hy = floor(fmax(y0, y1)) + 1.0;
    hud_add(r, lx, fmax(ly, HUD_TOP), hx, fmin(hy, CANVAS_H), cr, cg, cb);
}

/* Score glyphs, designed here as rectangles in a text-box cell (x right, y down, box 42 px
 * high, baseline at 34) to approximate FreeSansBold at 42 px as pygame lays it out: ink
 * 1..22 wide, round digits 2..34 high, flat-topped ones (1 2 4 5 7) 4..34, and the pen
 * advance each digit shows in pygame's output (no kerning pairs). */
typedef struct glyph {
    double adv; /* pen advance (px) */
    int n;
    double r[7][4];
} glyph;

/* round digits: thick sides (6 px) from 5.5 to 30.5, thinner top and bottom arcs */
#define SEG_A {4.5, 2, 18.5, 5.5}
#define SEG_B {16, 5.5, 22, 18}
#define SEG_C {16, 18, 22, 30.5}
#define SEG_D {4.5, 30.5, 18.5, 34}
#define SEG_E {1, 18, 7, 30.5}
#define SEG_F {1, 5.5, 7, 18}
#define SEG_G {7, 15.75, 16, 20.25}

static const glyph digit_glyphs[10] = {
    {25.3, 6, {SEG_A, SEG_B, SEG_C, SEG_D, SEG_E, SEG_F}},
    {19.3, 2, {{10.5, 4, 16, 34}, {3, 8, 10.5, 12.5}}},
    {23.0, 7, {{2, 4, 21, 9.5}, {1, 9.5, 6.5, 13}, {16.5, 9.5, 22, 17}, {9, 16, 18, 20.5},
               {4, 20.5, 11, 25}, {1.5, 25, 7.5, 29.5}, {1, 29.5, 22, 34}}},
    {26.3, 7, {SEG_A, SEG_B, {5, 15.75, 16, 20.25}, SEG_C, SEG_D, {1, 5.5, 7, 11},
               {1, 24, 7, 30.5}}},
    {23.0, 5, {{13, 4, 18.5, 22}, {1, 22, 22, 26.5}, {13, 26.5, 18.5, 34}, {8, 6, 13, 14},
               {3, 14, 9, 22}}},
    {26.0, 5, {{3, 4, 21, 8.5}, {1.5, 8.5, 6, 17}, {1.5, 14, 17, 18.5}, {17, 16, 22, 29.5},
               {2, 29.5, 20, 34}}},
    {25.3, 6, {SEG_A, SEG_F, {7, 15.75, 18, 20.25}, SEG_E, SEG_C, SEG_D}},
    {23.0, 4, {{1, 4, 22, 8.5}, {15.5, 8.5, 20.5, 16}, {12.5, 16, 17.5, 24}, {10, 24, 15, 35}}},
    {25.7, 7, {SEG_A, SEG_B, SEG_C, SEG_D, SEG_E, SEG_F, SEG_G}},
    {25.7, 7, {SEG_A, SEG_B, {16, 18, 22, 31}, {4.5, 31, 18.5, 35}, SEG_F,
               {7, 15.75, 16, 20.25}, {1, 25, 7, 31}}},
};
static const glyph minus_glyph = {14.0, 1, {{1, 19, 12, 24.5}}};

static void hud_text(tq_renderer *r, double reward)
{
    char text[16];
    /* Gymnasium >= 1.0: f"{reward:04.0f}" (round half to even, as C's %.0f) */
    snprintf(text, sizeof text, "%04.0f", reward);
    const glyph *gl[sizeof text];
    size_t n = 0;
    for (const char *c = text; *c; c++)
        if (*c == '-')
            gl[n++] = &minus_glyph;
        else if (*c >= '0' && *c <= '9')
            gl[n++] = &digit_glyphs[*c - '0'];
    if (n == 0)
        return;
    /* text width: the advances up to the last glyph, then the last glyph's 23 px box */
    double width = 23.0;
    for (size_t i = 0; i + 1 < n; i++)
        width += gl[i]->adv;
    double left = 60.0 - floor(width / 2.0), top = 750.0 - 21.0, pen = 0.0;
    for (size_t i = 0; i < n; i++) {
        for (int k = 0; k < gl[i]->n; k++)
            hud_add(r, left + pen + gl[i]->r[k][0], top + gl[i]->r[k][1],
                    left + pen + gl[i]->r[k][2], top + gl[i]->r[k][3], 255, 255, 255);
        pen += gl[i]->adv;
    }
}

void tq_rnd_build_hud(tq_renderer *r, const tq_scene *sc)
{
    const double s = CANVAS_W / 40.0, h = CANVAS_H / 40.0, H = CANVAS_H;
    r->n_hud = 0;
    double speed = sqrt(sc->hull_vx * sc->hull_vx + sc->hull_vy * sc->hull_vy);
    const struct {
        double raw, val;
        int place;
        float rgb[3];
    } vert[5] = {
        {speed, 0.02 * speed, 5, {255, 255, 255}},
        {sc->wheels[0].omega, 0.01 * sc->wheels[0].omega, 7, {0, 0, 255}},
        {sc->wheels[1].omega, 0.01 * sc->wheels[1].omega, 8, {0, 0, 255}},
        {sc->wheels[2].omega, 0.01 * sc->wheels[2].omega, 9, {51, 0, 255}},
        {sc->wheels[3].omega, 0.01 * sc->wheels[3].omega, 10, {51, 0, 255}},
    };
    for (int i = 0; i < 5; i++)
        if (fabs(vert[i].raw) > 1e-4 && isfinite(vert[i].val))
            hud_bar(r, vert[i].place * s, H - (h + h * vert[i].val), (vert[i].place + 1) * s,
                    H - h, vert[i].rgb[0], vert[i].rgb[1], vert[i].rgb[2]);
    double steer = -10.0 * sc->steer_joint_angle, gyro = -0.8 * sc->hull_omega;
    if (fabs(sc->steer_joint_angle) > 1e-4 && isfinite(steer))
        hud_bar(r, 20 * s, H - 4 * h, (20 + steer) * s, H - 2 * h, 0, 255, 0);
    if (fabs(sc->hull_omega) > 1e-4 && isfinite(gyro))
        hud_bar(r, 30 * s, H - 4 * h, (30 + gyro) * s, H - 2 * h, 255, 0, 0);
    if (isfinite(sc->reward))
        hud_text(r, sc->reward);
}

/* Box-filters the HUD rectangles into output rows row0..h-1 of a w x h image. Coverage is
 * summed, not painted over: exact because the bars and glyph rectangles do not overlap, except
 * a long steering bar meeting a long gyro bar (rare; the overlap then mixes the colours). */
void tq_rnd_hud_render(tq_renderer *r, uint8_t *rgb, int w, int h, int row0, int bias)
{
    const double fx = CANVAS_W / w, fy = CANVAS_H / h;
    const int rows = h - row0;
    float *acc = r->hud_acc;
    memset(acc, 0, sizeof(float) * 3 * (size_t)rows * (size_t)w);
    for (int i = 0; i < r->n_hud; i++) {
        const hud_rect *q = &r->hud[i];
        /* clamp before converting: bar ends scale with unbounded speeds and angles */
        double x0 = fmin(fmax(q->x0, 0.0), CANVAS_W), x1 = fmin(fmax(q->x1, 0.0), CANVAS_W);
        double y0 = fmin(fmax(q->y0, 0.0), CANVAS_H), y1 = fmin(fmax(q->y1, 0.0), CANVAS_H);
        int c0 = (int)floor(x0 / fx), c1 = (int)ceil(x1 / fx);
        int r0 = (int)floor(y0 / fy) - row0, r1 = (int)ceil(y1 / fy) - row0;
        if (r0 < 0)
            r0 = 0;
        for (int y = r0; y < r1 && y < rows; y++) {
            double py0 = (y + row0) * fy, py1 = py0 + fy;
            double oy = fmin(y1, py1) - fmax(y0, py0);
            if (oy <= 0.0)
                continue;
            for (int x = c0; x < c1 && x < w; x++) {
                double px0 = x * fx, px1 = px0 + fx;
                double ox = fmin(x1, px1) - fmax(x0, px0);
                if (ox <= 0.0)
                    continue;
                float a = (float)(ox * oy / (fx * fy));
                float *p = acc + 3 * ((size_t)y * (size_t)w + (size_t)x);
                p[0] += a * q->rgb[0];
                p[1] += a * q->rgb[1];
                p[2] += a * q->rgb[2];
            }
        }
    }
    /* smoothscale's truncation: a flat v comes out as v - bias (see OBS_BIAS) */
    uint8_t *out = rgb + (size_t)row0 * (size_t)w * 3;
    for (size_t i = 0; i < 3 * (size_t)rows * (size_t)w; i++) {
        float v = ceilf(acc[i] - 1e-3f) - (float)bias;
        out[i] = v <= 0.0f ? 0 : v >= 255.0f ? 255 : (uint8_t)v;
    }
}

