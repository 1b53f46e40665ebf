/* tinyq simulator — the renderer's private parts, shared by its files (host only):
 *   render.c            the public interface: create, destroy, one frame = scene + pass + HUD
 *   osmesa_loader.c     loading libOSMesa with dlopen and making its context (GL passes only)
 *   render_scene.c      the scene as a draw list of convex polygons: camera, terrain, road
 *                       with the anti-aliasing emulation, car, skid trails
 *   render_hud.c        the indicator panel: bars and score glyphs, integrated exactly
 *   render_gl.c         the GL pass: the draw list through OSMesa into a sample buffer
 *   render_downsample.c box-filtering a GL sample buffer into the picture
 *   render_sw.c         the software rasterizer of the observation (no OSMesa needed)
 *
 * Coordinates: "canvas" is Gymnasium's 1000x800 pygame surface before its vertical flip, which
 * is exactly GL's y-up window space (GL row j = pygame row j before the flip). pygame fills a
 * pixel when its integer corner is inside a polygon, GL when the pixel centre is, hence the
 * +0.5 shift. Only canvas rows 100..799 (screen rows 0..699, the playfield) are rasterized;
 * the HUD below is integrated exactly on the CPU. */
#ifndef TINYQ_SIM_RENDER_INTERNAL_H
#define TINYQ_SIM_RENDER_INTERNAL_H

#include "tinyq/sim/render.h"

#include <GL/gl.h>
#include <GL/osmesa.h>
#include <math.h>
#include <stdio.h>

#define CANVAS_W 1000.0
#define CANVAS_H 800.0
#define HUD_TOP 700          /* screen row where the black indicator panel starts */
#define PLAY_Y0 (CANVAS_H - HUD_TOP) /* canvas (GL) y of that row */

#define OBS_FB_W (TQ_OBS_W * TQ_RENDER_OBS_SS)
#define OBS_PLAY_ROWS 84     /* 700 of 800 canvas rows -> exactly 84 of 96 obs rows */
#define OBS_FB_H (OBS_PLAY_ROWS * TQ_RENDER_OBS_SS)
#define VIEW_FB_W (TQ_VIEW_W * TQ_RENDER_VIEW_SS)
#define VIEW_PLAY_ROWS 350
#define VIEW_FB_H (VIEW_PLAY_ROWS * TQ_RENDER_VIEW_SS)

#define HUD_MAX_RECTS 128
#define HUD_MAX_COLS TQ_VIEW_W
#define HUD_MAX_ROWS (TQ_VIEW_H - VIEW_PLAY_ROWS)

/* smoothscale loses one level per pass whose scale is not an integer: 1000 -> 96 and
 * 800 -> 96 both do (a flat v becomes v - 2, spec §9.2 point 7), 1000 -> 600 does but
 * 800 -> 400 does not (v - 1, measured with pygame; 1 % of the columns lose 2). */
#define OBS_BIAS 2
#define VIEW_BIAS 1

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

/* A car polygon as Gymnasium hands it to pygame: canvas coordinates, x right, y = pygame's
 * row before the vertical flip (y up in the final picture), without the +0.5 the draw list
 * carries for the sample path. */
#define CAR_MAX_POLYS 12 /* 4 wheels, 4 stripes, 4 hull parts */
#define CAR_PATCH_MAX 256 /* canvas pixels per side of the exactly drawn car footprint */
typedef struct car_poly {
    int n;
    double v[MAX_POLY_VERTS][2];
    uint8_t rgb[3];
} car_poly;

/* smoothscale's shrink walk along one axis of the canvas, tabulated (render_car.c) */
typedef struct car_axis {
    int space, recip;          /* 14-bit source pixels per output, and its reciprocal */
    int cnt[1000];             /* counter on arrival at each source index */
    int16_t out[1000];         /* the output that index accumulates into */
    int close[TQ_OBS_W + 1];   /* source index closing each output (-1: none) */
} car_axis;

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
    char osmesa_lib[256]; /* what to dlopen when a GL pass is first needed */
    int gl_tried;       /* 1 once loading was attempted (gl_failed keeps its message) */
    char gl_failed[600]; /* why OSMesa could not be set up, "" if it was */
    void *lib;          /* NULL until a GL pass needs OSMesa */
    gl_api gl;
    OSMesaContext ctx;
    int bound;          /* which framebuffer the context is bound to: 0 none, 1 obs, 2 view */
    uint8_t *fb_obs;    /* OBS_FB_W x OBS_FB_H RGBA, row 0 = bottom (GL passes) */
    uint8_t *fb_view;   /* VIEW_FB_W x VIEW_FB_H RGBA (GL passes) */
    sw_poly *sw;        /* software rasterizer: set-up polygons (TQ_RENDER_MAX_POLYS) */
    uint16_t *row_list; /* polygon indices per observation row, MAX_POLYS * OBS_PLAY_ROWS */
    uint32_t *row_start; /* OBS_PLAY_ROWS + 1 offsets into row_list */
    sw_runs runs;       /* one sample row as runs */
    uint32_t *fb_cpu;   /* OBS_FB_W x OBS_FB_H samples (RGBA bytes), the sample path */
    poly_rec *polys;    /* the frame's draw list, canvas coordinates, painter's order */
    float *pv;          /* 2 floats per polygon vertex */
    size_t n_poly, n_pv;
    int overflow;
    float *xy;          /* triangles expanded from polys for GL (GL passes) */
    uint8_t *rgba;      /* their colours (GL passes) */
    car_poly car[CAR_MAX_POLYS]; /* the frame's car polygons (render_car.c) */
    int n_car;
    size_t car_first;   /* polys[0..car_first) are the scene under the car */
    uint32_t *car_patch; /* CAR_PATCH_MAX^2 canvas pixels, RGBA bytes */
    uint16_t *car_xrows; /* CAR_PATCH_MAX rows x TQ_OBS_W x RGB, smoothscale's X pass */
    car_axis car_ax, car_ay; /* tq_rnd_car_init */
    hud_rect hud[HUD_MAX_RECTS];
    int n_hud;
    float *hud_acc;     /* HUD_MAX_ROWS x HUD_MAX_COLS x 3 accumulated colour x area */
    char err[256];
};


static inline void set_err(char *err, size_t err_len, const char *msg)
{
    if (err != NULL && err_len > 0)
        snprintf(err, err_len, "%s", msg);
}

/* The centre rule of the software observation (render_sw.c) and of the car's background
 * (render_car.c): a row whose centre the polygon's edges cross from xl to xr (its leftmost
 * and rightmost crossings; xl > xr or NaN: none) covers the pixels or samples i whose centre
 * i + 0.5 lies in [xl, xr); they are [*a, *b), counted from x0 and clipped to [0, w).
 * Returns 0 if that is empty (*a, *b then unset when no edge crossed). */
static inline int rnd_centre_span(float xl, float xr, int x0, int w, int *a, int *b)
{
    if (!(xl <= xr))
        return 0;
    int i0 = (int)ceilf(xl - 0.5f) - x0, i1 = (int)ceilf(xr - 0.5f) - x0;
    *a = i0 < 0 ? 0 : i0;
    *b = i1 > w ? w : i1;
    return *a < *b;
}

/* osmesa_loader.c: loads r->osmesa_lib, its GL entry points, the GL buffers and a context,
 * once; TQ_ERR_BACKEND or TQ_ERR_NOMEM with the reason in err (and kept for later calls). */
tq_status tq_rnd_gl_load(tq_renderer *r, char *err, size_t err_len);
void tq_rnd_gl_unload(tq_renderer *r); /* context and GL buffers; the library stays loaded */

/* render_scene.c */
int tq_rnd_scene_ok(const tq_scene *sc);
/* Fills r->polys/r->pv with the visible playfield polygons (r->overflow if too many). */
void tq_rnd_build_playfield(tq_renderer *r, const tq_scene *sc, int with_trails);

/* render_hud.c */
void tq_rnd_build_hud(tq_renderer *r, const tq_scene *sc);
/* Box-filters the HUD rectangles into output rows row0..h-1 of a w x h image. */
void tq_rnd_hud_render(tq_renderer *r, uint8_t *rgb, int w, int h, int row0, int bias);

/* render_gl.c: the draw list into fb (fw x fh RGBA) through OSMesa; which: 1 obs, 2 view */
tq_status tq_rnd_gl_draw(tq_renderer *r, int which, uint8_t *fb, int fw, int fh);

/* render_downsample.c: averages ss x ss samples of the RGBA buffer (row 0 = bottom) into RGB
 * rows 0..rows-1, less bias */
void tq_rnd_downsample(const uint8_t *fb, int fw, int fh, int ss, uint8_t *rgb, int w, int rows,
                       int bias);

/* render_car.c: replaces the observation pixels under the car by pygame's own drawing of
 * it (aliased fills on the canvas, smoothscale), after either observation pass */
void tq_rnd_car_patch(tq_renderer *r, uint8_t *rgb);
void tq_rnd_car_init(tq_renderer *r); /* tabulates smoothscale's walk, once */

/* render_sw.c: the observation's playfield rows from the draw list, without GL */
void tq_rnd_sw_draw_obs(tq_renderer *r, uint8_t *rgb);

#endif /* TINYQ_SIM_RENDER_INTERNAL_H */
