/* tinyq simulator — the scene as a draw list (spec §9.1): camera, terrain, road with the
 * anti-aliasing emulation, car, skid trails; convex polygons in canvas coordinates, culled to
 * the screen, in painter's order. */
#include "render_internal.h"

#include "car_geometry.h"
#include "tinyq/sim/track.h"

#include <math.h>
#include <string.h>

#define GRASS_DIM (TQ_TRACK_PLAYFIELD / 20.0)
#define WHEEL_HW (TQ_CAR_WHEEL_W * TQ_CAR_SIZE)
#define WHEEL_HL (TQ_CAR_WHEEL_R * TQ_CAR_SIZE)
#define COORD_LIMIT 1e7    /* canvas pixels; the playfield square at full zoom spans ~1e4 */

/* Camera of spec §9.1 in the form of Gymnasium's code: p' = zoom R(angle) p + trans. */
typedef struct camera {
    double zoom, c, s, tx, ty;
} camera;


static uint8_t trunc_u8(double v)
{
    /* Gymnasium draws int(c); clamp so odd randomised colours cannot wrap */
    if (!(v > 0.0))
        return 0;
    if (v >= 255.0)
        return 255;
    return (uint8_t)(int)v;
}

static void cam_apply(const camera *cam, double x, double y, double *ox, double *oy)
{
    *ox = cam->zoom * (cam->c * x - cam->s * y) + cam->tx + 0.5;
    *oy = cam->zoom * (cam->s * x + cam->c * y) + cam->ty + 0.5;
}

/* Polygon in canvas coordinates (n <= 8, convex), as a triangle fan; skipped when its box
 * misses the drawn canvas region (draw only what is on screen). */
static void emit_poly(tq_renderer *r, const double (*p)[2], int n, const uint8_t rgb[3])
{
    double x0 = p[0][0], x1 = p[0][0], y0 = p[0][1], y1 = p[0][1];
    for (int i = 1; i < n; i++) {
        x0 = fmin(x0, p[i][0]);
        x1 = fmax(x1, p[i][0]);
        y0 = fmin(y0, p[i][1]);
        y1 = fmax(y1, p[i][1]);
    }
    if (x1 < 0.0 || x0 > CANVAS_W || y1 < PLAY_Y0 || y0 > CANVAS_H)
        return;
    if (r->n_poly >= TQ_RENDER_MAX_POLYS) {
        r->overflow = 1;
        return;
    }
    poly_rec *pr = &r->polys[r->n_poly++];
    pr->first = (uint32_t)(r->n_pv);
    pr->n = (uint8_t)n;
    pr->rgba[0] = rgb[0];
    pr->rgba[1] = rgb[1];
    pr->rgba[2] = rgb[2];
    pr->rgba[3] = 255;
    for (int i = 0; i < n; i++) {
        /* clamped so absurd (or non-finite) world coordinates cannot overflow the integer
         * conversions of the rasterizer; a clamped vertex lies far outside the screen */
        r->pv[2 * r->n_pv] = (float)fmax(fmin(p[i][0], COORD_LIMIT), -COORD_LIMIT);
        r->pv[2 * r->n_pv + 1] = (float)fmax(fmin(p[i][1], COORD_LIMIT), -COORD_LIMIT);
        r->n_pv++;
    }
}

static void emit_world_poly(tq_renderer *r, const camera *cam, const double (*w)[2], int n,
                            const uint8_t rgb[3])
{
    double p[8][2] = {{0.0}};
    for (int i = 0; i < n; i++)
        cam_apply(cam, w[i][0], w[i][1], &p[i][0], &p[i][1]);
    emit_poly(r, (const double(*)[2])p, n, rgb);
}

/* Terrain and road go through gfxdraw.aapolygon + filled_polygon: the anti-aliased outline
 * adds coverage outside the fill. Emulated by moving every edge of the (convex) quad outward
 * by AA_GROW canvas pixels; 0.4 minimised the playfield difference on the conformance states
 * (mean G error 0.54 -> 0.48 levels; 1.0 makes it worse, 0.60). */
#define AA_GROW 0.4
static void emit_world_quad_aa(tq_renderer *r, const camera *cam, const double (*w)[2],
                               const uint8_t rgb[3])
{
    double p[4][2], q[4][2];
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (int i = 0; i < 4; i++) {
        cam_apply(cam, w[i][0], w[i][1], &p[i][0], &p[i][1]);
        x0 = p[i][0] < x0 ? p[i][0] : x0;
        x1 = p[i][0] > x1 ? p[i][0] : x1;
        y0 = p[i][1] < y0 ? p[i][1] : y0;
        y1 = p[i][1] > y1 ? p[i][1] : y1;
    }
    /* cull before the outline work (most of the 400 grass patches and the road are off
     * screen); the margin covers the growth at sharp corners */
    const double m = 4.0 * AA_GROW;
    if (x1 < -m || x0 > CANVAS_W + m || y1 < PLAY_Y0 - m || y0 > CANVAS_H + m)
        return;
    double area2 = 0.0; /* orientation: > 0 counter-clockwise */
    for (int i = 0; i < 4; i++)
        area2 += p[i][0] * p[(i + 1) % 4][1] - p[(i + 1) % 4][0] * p[i][1];
    const double o = area2 > 0.0 ? 1.0 : -1.0;
    for (int i = 0; i < 4; i++) {
        const double *a = p[(i + 3) % 4], *b = p[i], *c = p[(i + 1) % 4];
        double e1x = b[0] - a[0], e1y = b[1] - a[1], e2x = c[0] - b[0], e2y = c[1] - b[1];
        double l1 = sqrt(e1x * e1x + e1y * e1y), l2 = sqrt(e2x * e2x + e2y * e2y);
        if (!(l1 > 1e-9) || !(l2 > 1e-9)) { /* degenerate corner: keep it */
            q[i][0] = b[0];
            q[i][1] = b[1];
            continue;
        }
        /* outward normals of the two edges meeting at b */
        double n1x = o * e1y / l1, n1y = -o * e1x / l1, n2x = o * e2y / l2, n2y = -o * e2x / l2;
        double d = 1.0 + n1x * n2x + n1y * n2y;
        double k = d > 0.25 ? AA_GROW / d : AA_GROW / 0.25; /* cap spikes at sharp corners */
        q[i][0] = b[0] + k * (n1x + n2x);
        q[i][1] = b[1] + k * (n1y + n2y);
    }
    emit_poly(r, (const double(*)[2])q, 4, rgb);
}

/* Body-local polygon -> world (Box2D transform: position + R(angle) v) -> canvas; a car
 * part is also kept as pygame receives it, for render_car.c. */
static void emit_body_poly(tq_renderer *r, const camera *cam, double bx, double by, double ba,
                           const double (*v)[2], int n, const uint8_t rgb[3])
{
    double w[8][2] = {{0.0}};
    double c = cos(ba), s = sin(ba);
    for (int i = 0; i < n; i++) {
        w[i][0] = bx + c * v[i][0] - s * v[i][1];
        w[i][1] = by + s * v[i][0] + c * v[i][1];
    }
    if (r->n_car < CAR_MAX_POLYS) {
        car_poly *cp = &r->car[r->n_car++];
        cp->n = n;
        memcpy(cp->rgb, rgb, 3);
        for (int i = 0; i < n; i++) {
            cam_apply(cam, w[i][0], w[i][1], &cp->v[i][0], &cp->v[i][1]);
            cp->v[i][0] -= 0.5; /* pygame gets the camera's numbers without the shift */
            cp->v[i][1] -= 0.5;
        }
    }
    emit_world_poly(r, cam, (const double(*)[2])w, n, rgb);
}

static void emit_hull_part(tq_renderer *r, const camera *cam, const tq_scene *sc,
                           const tq_car_poly *part)
{
    static const uint8_t hull_rgb[3] = {204, 0, 0};
    double v[8][2];
    for (int i = 0; i < part->n; i++) {
        v[i][0] = part->v[i][0] * TQ_CAR_SIZE;
        v[i][1] = part->v[i][1] * TQ_CAR_SIZE;
    }
    emit_body_poly(r, cam, sc->hull_x, sc->hull_y, sc->hull_angle, (const double(*)[2])v,
                   part->n, hull_rgb);
}

static double sign_of(double v)
{
    return (double)((v > 0.0) - (v < 0.0));
}

static void emit_car(tq_renderer *r, const camera *cam, const tq_scene *sc)
{
    static const uint8_t black[3] = {0, 0, 0};
    static const uint8_t stripe[3] = {77, 77, 77};
    static const double box[4][2] = {
        {-WHEEL_HW, WHEEL_HL}, {WHEEL_HW, WHEEL_HL}, {WHEEL_HW, -WHEEL_HL}, {-WHEEL_HW, -WHEEL_HL}};
    for (int i = 0; i < 4; i++) {
        const tq_scene_wheel *w = &sc->wheels[i];
        emit_body_poly(r, cam, w->x, w->y, w->angle, box, 4, black);
        double a1 = w->phase, a2 = w->phase + 1.2;
        double s1 = sin(a1), s2 = sin(a2), c1 = cos(a1), c2 = cos(a2);
        if (s1 > 0.0 && s2 > 0.0)
            continue;
        if (s1 > 0.0)
            c1 = sign_of(c1);
        if (s2 > 0.0)
            c2 = sign_of(c2);
        const double st[4][2] = {{-WHEEL_HW, WHEEL_HL * c1},
                                 {WHEEL_HW, WHEEL_HL * c1},
                                 {WHEEL_HW, WHEEL_HL * c2},
                                 {-WHEEL_HW, WHEEL_HL * c2}};
        emit_body_poly(r, cam, w->x, w->y, w->angle, st, 4, stripe);
    }
    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) /* the fixtures of car_dynamics.py, in order */
        emit_hull_part(r, cam, sc, &tq_car_hull[k]);
}

/* Skid trails: pygame.draw.lines width 2, as 2-px-wide quads per segment. */
static void emit_trails(tq_renderer *r, const camera *cam, const tq_scene *sc)
{
    for (int t = 0; t < sc->n_trails; t++) {
        const tq_scene_trail *tr = &sc->trails[t];
        int n = tr->n_points < TQ_SCENE_MAX_TRAIL_POINTS ? tr->n_points : TQ_SCENE_MAX_TRAIL_POINTS;
        for (int i = 0; i + 1 < n; i++) {
            double ax, ay, bx, by;
            cam_apply(cam, tr->xy[i][0], tr->xy[i][1], &ax, &ay);
            cam_apply(cam, tr->xy[i + 1][0], tr->xy[i + 1][1], &bx, &by);
            double dx = bx - ax, dy = by - ay, len = hypot(dx, dy);
            if (!(len > 1e-9))
                continue;
            double nx = -dy / len, ny = dx / len; /* unit normal, half width 1 px */
            const double q[4][2] = {
                {ax + nx, ay + ny}, {bx + nx, by + ny}, {bx - nx, by - ny}, {ax - nx, ay - ny}};
            emit_poly(r, q, 4, tr->rgb);
        }
    }
}

int tq_rnd_scene_ok(const tq_scene *sc)
{
    if (!isfinite(sc->hull_x) || !isfinite(sc->hull_y) || !isfinite(sc->hull_angle) ||
        !isfinite(sc->t))
        return 0;
    if (sc->n_road > 0 && sc->road == NULL)
        return 0;
    for (int i = 0; i < 4; i++)
        if (!isfinite(sc->wheels[i].x) || !isfinite(sc->wheels[i].y) ||
            !isfinite(sc->wheels[i].angle) || !isfinite(sc->wheels[i].phase))
            return 0;
    if (sc->n_trails < 0 || sc->n_trails > TQ_SCENE_MAX_TRAILS ||
        (sc->n_trails > 0 && sc->trails == NULL))
        return 0;
    return 1;
}

void tq_rnd_build_playfield(tq_renderer *r, const tq_scene *sc, int with_trails)
{
    camera cam;
    double angle = -sc->hull_angle;
    cam.zoom = 0.1 * TQ_TRACK_SCALE * fmax(1.0 - sc->t, 0.0) +
               2.7 * TQ_TRACK_SCALE * fmin(sc->t, 1.0);
    cam.c = cos(angle);
    cam.s = sin(angle);
    double sx = -sc->hull_x * cam.zoom, sy = -sc->hull_y * cam.zoom;
    cam.tx = CANVAS_W / 2.0 + (cam.c * sx - cam.s * sy);
    cam.ty = CANVAS_H / 4.0 + (cam.s * sx + cam.c * sy);
    r->n_poly = 0;
    r->n_pv = 0;
    r->overflow = 0;

    uint8_t bg[3], grass[3];
    for (int k = 0; k < 3; k++) {
        bg[k] = trunc_u8(sc->bg_rgb[k]);
        grass[k] = trunc_u8(sc->grass_rgb[k]);
    }
    const double field[4][2] = {
        {TQ_TRACK_PLAYFIELD, TQ_TRACK_PLAYFIELD},
        {TQ_TRACK_PLAYFIELD, -TQ_TRACK_PLAYFIELD},
        {-TQ_TRACK_PLAYFIELD, -TQ_TRACK_PLAYFIELD},
        {-TQ_TRACK_PLAYFIELD, TQ_TRACK_PLAYFIELD}};
    emit_world_quad_aa(r, &cam, field, bg);
    for (int gx = -20; gx < 20; gx += 2)
        for (int gy = -20; gy < 20; gy += 2) {
            const double p[4][2] = {{GRASS_DIM * gx + GRASS_DIM, GRASS_DIM * gy},
                                    {GRASS_DIM * gx, GRASS_DIM * gy},
                                    {GRASS_DIM * gx, GRASS_DIM * gy + GRASS_DIM},
                                    {GRASS_DIM * gx + GRASS_DIM, GRASS_DIM * gy + GRASS_DIM}};
            emit_world_quad_aa(r, &cam, p, grass);
        }
    for (size_t i = 0; i < sc->n_road; i++) {
        const tq_scene_quad *q = &sc->road[i];
        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};
        emit_world_quad_aa(r, &cam, (const double(*)[2])q->xy, rgb);
    }
    if (with_trails)
        emit_trails(r, &cam, sc);
    r->car_first = r->n_poly;
    r->n_car = 0;
    emit_car(r, &cam, sc);
}

