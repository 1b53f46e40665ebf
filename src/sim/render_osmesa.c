/* tinyq simulator — renderer of the CarRacing scene (spec §9): OSMesa, plus a software
 * rasterizer of the same draw list for the observation (see sw_*).
 *
 * Coordinates: "canvas" is Gymnasium's 1000x800 pygame surface before its vertical flip, which
 * is exactly GL's y-up window space (GL row j = pygame row j before the flip). pygame fills a
 * pixel when its integer corner is inside a polygon, GL when the pixel centre is, hence the
 * +0.5 shift. Only canvas rows 100..799 (screen rows 0..699, the playfield) are rasterized;
 * the HUD below is integrated exactly on the CPU (see hud_*). */
#include "tinyq/sim/render.h"

#include <GL/gl.h>
#include <GL/osmesa.h>
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CANVAS_W 1000.0
#define CANVAS_H 800.0
#define HUD_TOP 700          /* screen row where the black indicator panel starts */
#define PLAY_Y0 (CANVAS_H - HUD_TOP) /* canvas (GL) y of that row */

#define SCALE 6.0
#define PLAYFIELD (2000.0 / SCALE)
#define GRASS_DIM (PLAYFIELD / 20.0)
#define CAR_SIZE 0.02
#define WHEEL_HW (14.0 * CAR_SIZE)
#define WHEEL_HL (27.0 * CAR_SIZE)

#define OBS_FB_W (TQ_OBS_W * TQ_RENDER_OBS_SS)
#define OBS_PLAY_ROWS 84     /* 700 of 800 canvas rows -> exactly 84 of 96 obs rows */
#define OBS_FB_H (OBS_PLAY_ROWS * TQ_RENDER_OBS_SS)
#define VIEW_FB_W (TQ_VIEW_W * TQ_RENDER_VIEW_SS)
#define VIEW_PLAY_ROWS 350
#define VIEW_FB_H (VIEW_PLAY_ROWS * TQ_RENDER_VIEW_SS)

#define COORD_LIMIT 1e7    /* canvas pixels; the playfield square at full zoom spans ~1e4 */
#define HUD_MAX_RECTS 128
#define HUD_MAX_COLS TQ_VIEW_W
#define HUD_MAX_ROWS (TQ_VIEW_H - VIEW_PLAY_ROWS)

/* GL entry points, resolved from the dlopen'ed library (OSMesa exports core GL itself). */
typedef struct gl_api {
    OSMesaContext (*CreateContextExt)(GLenum, GLint, GLint, GLint, OSMesaContext);
    GLboolean (*MakeCurrent)(OSMesaContext, void *, GLenum, GLsizei, GLsizei);
    void (*DestroyContext)(OSMesaContext);
    OSMesaContext (*GetCurrentContext)(void);
    void (*Viewport)(GLint, GLint, GLsizei, GLsizei);
    void (*MatrixMode)(GLenum);
    void (*LoadIdentity)(void);
    void (*Ortho)(GLdouble, GLdouble, GLdouble, GLdouble, GLdouble, GLdouble);
    void (*Disable)(GLenum);
    void (*EnableClientState)(GLenum);
    void (*VertexPointer)(GLint, GLenum, GLsizei, const GLvoid *);
    void (*ColorPointer)(GLint, GLenum, GLsizei, const GLvoid *);
    void (*DrawArrays)(GLenum, GLint, GLsizei);
    void (*ClearColor)(GLclampf, GLclampf, GLclampf, GLclampf);
    void (*Clear)(GLbitfield);
    void (*Finish)(void);
    GLenum (*GetError)(void);
    void (*ShadeModel)(GLenum);
} gl_api;

typedef struct poly_rec {
    uint32_t first;     /* index of the first vertex in pv */
    uint8_t n;          /* 3..8 vertices, convex */
    uint8_t rgba[4];
} poly_rec;

#define MAX_POLY_VERTS 8
#define MAX_GL_VERTS (3 * (MAX_POLY_VERTS - 2) * TQ_RENDER_MAX_POLYS)

typedef struct sw_poly {
    float elo[MAX_POLY_VERTS], ehi[MAX_POLY_VERTS]; /* edge y range [lo, hi), sample rows */
    float ex0[MAX_POLY_VERTS], eds[MAX_POLY_VERTS]; /* edge x at y = 0 and dx/dy */
    int ne, j0, j1;                                 /* edges, covered rows [j0, j1) */
    uint32_t col;                                   /* RGBA bytes in memory order */
} sw_poly;

/* Runs of one sample row; a row of OBS_FB_W samples holds at most OBS_FB_W runs. */
typedef struct sw_runs {
    int n;
    uint16_t x[OBS_FB_W + 1];
    uint32_t c[OBS_FB_W + 1];
} sw_runs;

typedef struct hud_rect {
    double x0, y0, x1, y1; /* screen pixels (y down), half-open */
    float rgb[3];
} hud_rect;

struct tq_renderer {
    void *lib;
    gl_api gl;
    OSMesaContext ctx;
    int bound;          /* which framebuffer the context is bound to: 0 none, 1 obs, 2 view */
    uint8_t *fb_obs;    /* OBS_FB_W x OBS_FB_H RGBA, row 0 = bottom */
    uint8_t *fb_view;   /* VIEW_FB_W x VIEW_FB_H RGBA */
    sw_poly *sw;        /* software rasterizer: set-up polygons (TQ_RENDER_MAX_POLYS) */
    uint16_t *row_list; /* polygon indices per observation row, MAX_POLYS * OBS_PLAY_ROWS */
    uint32_t *row_start; /* OBS_PLAY_ROWS + 1 offsets into row_list */
    sw_runs runs;       /* one sample row as runs */
    uint32_t *fb_cpu;   /* OBS_FB_W x OBS_FB_H samples (RGBA bytes), the sample path */
    poly_rec *polys;    /* the frame's draw list, canvas coordinates, painter's order */
    float *pv;          /* 2 floats per polygon vertex */
    size_t n_poly, n_pv;
    int overflow;
    float *xy;          /* triangles expanded from polys for GL */
    uint8_t *rgba;
    hud_rect hud[HUD_MAX_RECTS];
    int n_hud;
    float *hud_acc;     /* HUD_MAX_ROWS x HUD_MAX_COLS x 3 accumulated colour x area */
    char err[256];
};

/* Camera of spec §9.1 in the form of Gymnasium's code: p' = zoom R(angle) p + trans. */
typedef struct camera {
    double zoom, c, s, tx, ty;
} camera;

static void set_err(char *err, size_t err_len, const char *msg)
{
    if (err != NULL && err_len > 0)
        snprintf(err, err_len, "%s", msg);
}

/* dlsym returns an object pointer; memcpy is the POSIX-sanctioned way to a function pointer */
static int load_sym(void *lib, const char *name, void *fn_ptr, size_t size, char *err,
                    size_t err_len)
{
    void *sym = dlsym(lib, name);
    if (sym == NULL) {
        if (err != NULL && err_len > 0)
            snprintf(err, err_len, "OSMesa library lacks symbol %s", name);
        return 0;
    }
    memcpy(fn_ptr, &sym, size);
    return 1;
}

#define LOAD(field, name)                                                                    \
    do {                                                                                     \
        if (!load_sym(r->lib, name, &r->gl.field, sizeof r->gl.field, err, err_len)) {       \
            tq_renderer_destroy(r);                                                          \
            return TQ_ERR_BACKEND;                                                           \
        }                                                                                    \
    } while (0)

tq_status tq_renderer_create_lib(tq_renderer **out, const char *osmesa_lib, char *err,
                                 size_t err_len)
{
    set_err(err, err_len, "");
    if (out == NULL) {
        set_err(err, err_len, "tq_renderer_create: out is NULL");
        return TQ_ERR_ARG;
    }
    *out = NULL;
    if (osmesa_lib == NULL || osmesa_lib[0] == '\0') {
        set_err(err, err_len, "tq_renderer_create: empty OSMesa library name");
        return TQ_ERR_ARG;
    }
    tq_renderer *r = calloc(1, sizeof *r);
    if (r == NULL) {
        set_err(err, err_len, "renderer: out of memory");
        return TQ_ERR_NOMEM;
    }
    r->lib = dlopen(osmesa_lib, RTLD_NOW | RTLD_LOCAL);
    if (r->lib == NULL) {
        if (err != NULL && err_len > 0)
            snprintf(err, err_len, "cannot load OSMesa (%s): %s (install libosmesa6)",
                     osmesa_lib, dlerror());
        tq_renderer_destroy(r);
        return TQ_ERR_BACKEND;
    }
    LOAD(CreateContextExt, "OSMesaCreateContextExt");
    LOAD(MakeCurrent, "OSMesaMakeCurrent");
    LOAD(DestroyContext, "OSMesaDestroyContext");
    LOAD(GetCurrentContext, "OSMesaGetCurrentContext");
    LOAD(Viewport, "glViewport");
    LOAD(MatrixMode, "glMatrixMode");
    LOAD(LoadIdentity, "glLoadIdentity");
    LOAD(Ortho, "glOrtho");
    LOAD(Disable, "glDisable");
    LOAD(EnableClientState, "glEnableClientState");
    LOAD(VertexPointer, "glVertexPointer");
    LOAD(ColorPointer, "glColorPointer");
    LOAD(DrawArrays, "glDrawArrays");
    LOAD(ClearColor, "glClearColor");
    LOAD(Clear, "glClear");
    LOAD(Finish, "glFinish");
    LOAD(GetError, "glGetError");
    LOAD(ShadeModel, "glShadeModel");

    r->fb_obs = malloc((size_t)OBS_FB_W * OBS_FB_H * 4);
    r->fb_view = malloc((size_t)VIEW_FB_W * VIEW_FB_H * 4);
    r->sw = malloc(sizeof(sw_poly) * TQ_RENDER_MAX_POLYS);
    r->row_list = malloc(sizeof(uint16_t) * TQ_RENDER_MAX_POLYS * OBS_PLAY_ROWS);
    r->row_start = malloc(sizeof(uint32_t) * (OBS_PLAY_ROWS + 1));
    r->fb_cpu = malloc(sizeof(uint32_t) * OBS_FB_W * OBS_FB_H);
    r->polys = malloc(sizeof(poly_rec) * TQ_RENDER_MAX_POLYS);
    r->pv = malloc(sizeof(float) * 2 * MAX_POLY_VERTS * TQ_RENDER_MAX_POLYS);
    r->xy = malloc(sizeof(float) * 2 * MAX_GL_VERTS);
    r->rgba = malloc(4u * MAX_GL_VERTS);
    r->hud_acc = malloc(sizeof(float) * 3 * HUD_MAX_ROWS * HUD_MAX_COLS);
    if (!r->fb_obs || !r->fb_view || !r->sw || !r->row_list || !r->row_start || !r->fb_cpu ||
        !r->polys ||
        !r->pv || !r->xy || !r->rgba || !r->hud_acc) {
        set_err(err, err_len, "renderer: out of memory for frame buffers");
        tq_renderer_destroy(r);
        return TQ_ERR_NOMEM;
    }
    r->ctx = r->gl.CreateContextExt(OSMESA_RGBA, 0, 0, 0, NULL);
    if (r->ctx == NULL) {
        set_err(err, err_len, "OSMesaCreateContextExt failed: no off-screen GL context "
                              "(out of memory or no usable Mesa driver)");
        tq_renderer_destroy(r);
        return TQ_ERR_BACKEND;
    }
    /* bind once now so a context that cannot render fails here, not mid-training */
    if (!r->gl.MakeCurrent(r->ctx, r->fb_obs, GL_UNSIGNED_BYTE, OBS_FB_W, OBS_FB_H)) {
        set_err(err, err_len, "OSMesaMakeCurrent failed for the observation buffer");
        tq_renderer_destroy(r);
        return TQ_ERR_BACKEND;
    }
    r->bound = 0; /* projection is set on the first draw */
    r->gl.Disable(GL_DEPTH_TEST);
    r->gl.Disable(GL_DITHER); /* flat colours must stay exact */
    r->gl.Disable(GL_BLEND);
    r->gl.ShadeModel(GL_FLAT);
    r->gl.EnableClientState(GL_VERTEX_ARRAY);
    r->gl.EnableClientState(GL_COLOR_ARRAY);
    r->gl.VertexPointer(2, GL_FLOAT, 0, r->xy);
    r->gl.ColorPointer(4, GL_UNSIGNED_BYTE, 0, r->rgba);
    if (r->gl.GetError() != GL_NO_ERROR) {
        set_err(err, err_len, "OSMesa: GL error while setting up the context");
        tq_renderer_destroy(r);
        return TQ_ERR_BACKEND;
    }
    *out = r;
    return TQ_OK;
}

tq_status tq_renderer_create(tq_renderer **out, char *err, size_t err_len)
{
    return tq_renderer_create_lib(out, TQ_RENDER_DEFAULT_LIB, err, err_len);
}

void tq_renderer_destroy(tq_renderer *r)
{
    if (r == NULL)
        return;
    if (r->ctx != NULL)
        r->gl.DestroyContext(r->ctx);
    /* libOSMesa stays loaded: Mesa registers atexit/TLS state that dlclose would leave dangling */
    free(r->fb_obs);
    free(r->fb_view);
    free(r->sw);
    free(r->row_list);
    free(r->row_start);
    free(r->fb_cpu);
    free(r->polys);
    free(r->pv);
    free(r->xy);
    free(r->rgba);
    free(r->hud_acc);
    free(r);
}

const char *tq_renderer_error(const tq_renderer *r)
{
    return r != NULL ? r->err : "";
}

/* ---- geometry --------------------------------------------------------------------------- */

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
    double p[8][2];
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

/* Body-local polygon -> world (Box2D transform: position + R(angle) v) -> canvas. */
static void emit_body_poly(tq_renderer *r, const camera *cam, double bx, double by, double ba,
                           const double (*v)[2], int n, const uint8_t rgb[3])
{
    double w[8][2];
    double c = cos(ba), s = sin(ba);
    for (int i = 0; i < n; i++) {
        w[i][0] = bx + c * v[i][0] - s * v[i][1];
        w[i][1] = by + s * v[i][0] + c * v[i][1];
    }
    emit_world_poly(r, cam, (const double(*)[2])w, n, rgb);
}

/* Hull fixtures of car_dynamics.py (units x CAR_SIZE), in polygon order. */
static const double hull_p1[4][2] = {{-60, 130}, {60, 130}, {60, 110}, {-60, 110}};
static const double hull_p2[4][2] = {{-15, 120}, {15, 120}, {20, 20}, {-20, 20}};
static const double hull_p3[8][2] = {{25, 20},   {50, -10},  {50, -40},  {20, -90},
                                     {-20, -90}, {-50, -40}, {-50, -10}, {-25, 20}};
static const double hull_p4[4][2] = {{-50, -120}, {50, -120}, {50, -90}, {-50, -90}};

static void emit_hull_part(tq_renderer *r, const camera *cam, const tq_scene *sc,
                           const double (*units)[2], int n)
{
    static const uint8_t hull_rgb[3] = {204, 0, 0};
    double v[8][2];
    for (int i = 0; i < n; i++) {
        v[i][0] = units[i][0] * CAR_SIZE;
        v[i][1] = units[i][1] * CAR_SIZE;
    }
    emit_body_poly(r, cam, sc->hull_x, sc->hull_y, sc->hull_angle, (const double(*)[2])v, n,
                   hull_rgb);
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
    emit_hull_part(r, cam, sc, hull_p1, 4);
    emit_hull_part(r, cam, sc, hull_p2, 4);
    emit_hull_part(r, cam, sc, hull_p3, 8);
    emit_hull_part(r, cam, sc, hull_p4, 4);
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

static int scene_ok(const tq_scene *sc)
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

static void build_playfield(tq_renderer *r, const tq_scene *sc, int with_trails)
{
    camera cam;
    double angle = -sc->hull_angle;
    cam.zoom = 0.1 * SCALE * fmax(1.0 - sc->t, 0.0) + 2.7 * SCALE * fmin(sc->t, 1.0);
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
        {PLAYFIELD, PLAYFIELD},
        {PLAYFIELD, -PLAYFIELD},
        {-PLAYFIELD, -PLAYFIELD},
        {-PLAYFIELD, PLAYFIELD}};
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
    emit_car(r, &cam, sc);
}

/* ---- HUD: exact area integration of axis-aligned rectangles ------------------------------ */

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

static void build_hud(tq_renderer *r, const tq_scene *sc)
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
static void hud_render(tq_renderer *r, uint8_t *rgb, int w, int h, int row0, int bias)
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

/* ---- GL passes -------------------------------------------------------------------------- */

static tq_status gl_draw(tq_renderer *r, int which, uint8_t *fb, int fw, int fh)
{
    /* rebind when another renderer (a second env) or another thread made its context current */
    if (r->bound != which || r->gl.GetCurrentContext() != r->ctx) {
        if (!r->gl.MakeCurrent(r->ctx, fb, GL_UNSIGNED_BYTE, fw, fh)) {
            snprintf(r->err, sizeof r->err, "OSMesaMakeCurrent failed");
            r->bound = 0;
            return TQ_ERR_BACKEND;
        }
        r->bound = which;
        r->gl.Viewport(0, 0, fw, fh);
        r->gl.MatrixMode(GL_PROJECTION);
        r->gl.LoadIdentity();
        r->gl.Ortho(0.0, CANVAS_W, PLAY_Y0, CANVAS_H, -1.0, 1.0);
        r->gl.MatrixMode(GL_MODELVIEW);
        r->gl.LoadIdentity();
        r->gl.ClearColor(0.0f, 0.0f, 0.0f, 1.0f);
    }
    r->gl.Clear(GL_COLOR_BUFFER_BIT);
    /* expand the polygons into fans of triangles: one draw call keeps painter's order */
    size_t nv = 0;
    for (size_t i = 0; i < r->n_poly; i++) {
        const poly_rec *pr = &r->polys[i];
        const float *v = r->pv + 2 * (size_t)pr->first;
        for (int t = 1; t + 1 < pr->n; t++) {
            const int idx[3] = {0, t, t + 1};
            for (int k = 0; k < 3; k++, nv++) {
                r->xy[2 * nv] = v[2 * idx[k]];
                r->xy[2 * nv + 1] = v[2 * idx[k] + 1];
                memcpy(r->rgba + 4 * nv, pr->rgba, 4);
            }
        }
    }
    r->gl.DrawArrays(GL_TRIANGLES, 0, (GLsizei)nv);
    r->gl.Finish(); /* OSMesa copies the image into fb here */
    if (r->gl.GetError() != GL_NO_ERROR) {
        snprintf(r->err, sizeof r->err, "OSMesa: GL error while drawing");
        return TQ_ERR_BACKEND;
    }
    return TQ_OK;
}

/* Averages ss x ss samples of the RGBA buffer (row 0 = bottom) into RGB rows 0..rows-1. */
/* smoothscale loses one level per pass whose scale is not an integer: 1000 -> 96 and
 * 800 -> 96 both do (a flat v becomes v - 2, spec §9.2 point 7), 1000 -> 600 does but
 * 800 -> 400 does not (v - 1, measured with pygame; 1 % of the columns lose 2). */
#define OBS_BIAS 2
#define VIEW_BIAS 1

static void downsample(const uint8_t *fb, int fw, int fh, int ss, uint8_t *rgb, int w, int rows,
                       int bias)
{
    const unsigned n = (unsigned)(ss * ss);
    for (int y = 0; y < rows; y++) {
        unsigned acc[TQ_VIEW_W][3];
        memset(acc, 0, sizeof(unsigned) * 3 * (size_t)w);
        for (int k = 0; k < ss; k++) {
            const uint8_t *src = fb + (size_t)(fh - 1 - (y * ss + k)) * (size_t)fw * 4;
            for (int x = 0; x < w; x++)
                for (int j = 0; j < ss; j++) {
                    const uint8_t *p = src + 4 * (x * ss + j);
                    acc[x][0] += p[0];
                    acc[x][1] += p[1];
                    acc[x][2] += p[2];
                }
        }
        uint8_t *dst = rgb + (size_t)y * (size_t)w * 3;
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                /* ceil(mean) - 2: flat areas lose smoothscale's 2 levels */
                int v = (int)((acc[x][c] + n - 1) / n) - bias;
                dst[3 * x + c] = (uint8_t)(v < 0 ? 0 : v);
            }
    }
}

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
    int j0 = (int)ceilf(ymin - 0.5f), j1 = (int)ceilf(ymax - 0.5f);
    sp->j0 = j0 < 0 ? 0 : j0;
    sp->j1 = j1 > OBS_FB_H ? OBS_FB_H : j1;
    if (sp->j0 >= sp->j1)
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
    if (!(xl <= xr))
        return 0; /* no edge crossed (degenerate polygon) */
    int i0 = (int)ceilf(xl - 0.5f), i1 = (int)ceilf(xr - 0.5f);
    *a = i0 < 0 ? 0 : i0;
    *b = i1 > OBS_FB_W ? OBS_FB_W : i1;
    return *a < *b;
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

static void sw_draw_obs(tq_renderer *r, uint8_t *rgb)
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

enum { PASS_OBS_CPU, PASS_OBS_GL, PASS_VIEW_GL };

static tq_status render(tq_renderer *r, const tq_scene *sc, uint8_t *rgb, int pass)
{
    if (r == NULL)
        return TQ_ERR_ARG;
    r->err[0] = '\0';
    if (sc == NULL || rgb == NULL) {
        snprintf(r->err, sizeof r->err, "render: null scene or output pointer");
        return TQ_ERR_ARG;
    }
    if (!scene_ok(sc)) {
        snprintf(r->err, sizeof r->err,
                 "render: invalid scene (non-finite hull/wheel pose, wheel phase or t, "
                 "road/trails pointer missing, or n_trails outside 0..%d)",
                 TQ_SCENE_MAX_TRAILS);
        return TQ_ERR_ARG;
    }
    const int view = pass == PASS_VIEW_GL;
    build_playfield(r, sc, view);
    if (r->overflow) {
        snprintf(r->err, sizeof r->err, "render: more than %d visible polygons",
                 TQ_RENDER_MAX_POLYS);
        return TQ_ERR_SIZE;
    }
    tq_status st;
    if (view) {
        st = gl_draw(r, 2, r->fb_view, VIEW_FB_W, VIEW_FB_H);
        if (st != TQ_OK)
            return st;
        downsample(r->fb_view, VIEW_FB_W, VIEW_FB_H, TQ_RENDER_VIEW_SS, rgb, TQ_VIEW_W,
                   VIEW_PLAY_ROWS, VIEW_BIAS);
    } else if (pass == PASS_OBS_GL) {
        st = gl_draw(r, 1, r->fb_obs, OBS_FB_W, OBS_FB_H);
        if (st != TQ_OK)
            return st;
        downsample(r->fb_obs, OBS_FB_W, OBS_FB_H, TQ_RENDER_OBS_SS, rgb, TQ_OBS_W,
                   OBS_PLAY_ROWS, OBS_BIAS);
    } else {
        sw_draw_obs(r, rgb);
    }
    build_hud(r, sc);
    if (view)
        hud_render(r, rgb, TQ_VIEW_W, TQ_VIEW_H, VIEW_PLAY_ROWS, VIEW_BIAS);
    else
        hud_render(r, rgb, TQ_OBS_W, TQ_OBS_H, OBS_PLAY_ROWS, OBS_BIAS);
    return TQ_OK;
}

tq_status tq_render_obs(tq_renderer *r, const tq_scene *scene, uint8_t *rgb)
{
    return render(r, scene, rgb, PASS_OBS_CPU);
}

tq_status tq_render_obs_gl(tq_renderer *r, const tq_scene *scene, uint8_t *rgb)
{
    return render(r, scene, rgb, PASS_OBS_GL);
}

tq_status tq_render_view(tq_renderer *r, const tq_scene *scene, uint8_t *rgb)
{
    return render(r, scene, rgb, PASS_VIEW_GL);
}
