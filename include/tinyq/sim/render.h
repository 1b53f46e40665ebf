/* tinyq simulator — renderer interface (host only). OSMesa backend: off-screen, no display.
 *
 * One renderer draws the CarRacing scene (sim/scene.h) as
 *   - the agent's observation: 96x96 RGB, row 0 at the top (Gymnasium's state_pixels), and
 *   - the big view: 600x400 RGB with skid marks (Gymnasium's rgb_array), for people.
 * Both emulate Gymnasium's 1000x800 pygame canvas followed by smoothscale (spec §9): the
 * playfield (screen rows 0..699) is one draw list of convex polygons (culled to the screen)
 * (terrain and road grown by 0.4 px for gfxdraw's anti-aliased outline) rasterized at the
 * output size with TQ_RENDER_OBS_SS^2 samples per observation pixel, box-averaged, minus
 * smoothscale's truncation loss (flat colours 2 levels darker in the observation, 1 in the
 * view); the HUD panel
 * (screen rows 700..799: bars and score digits, all axis-aligned rectangles) is integrated
 * exactly per output pixel on the CPU. The score digits are rectangle glyphs designed here to
 * approximate FreeSansBold 42 px (no font file is shipped).
 *
 * Rasterizers: the big view goes through OSMesa. The observation goes through a small software
 * rasterizer of the same draw list and sample grid (tq_render_obs, ~0.1 ms), because llvmpipe
 * has a fixed cost of ~0.7 ms per frame that would dominate the simulator step;
 * tq_render_obs_gl renders the observation through OSMesa for comparison (tests keep the two
 * within a small mean difference). Identical scenes give bit-identical observations.
 *
 * libOSMesa is loaded with dlopen when a GL pass is first needed (tq_render_view,
 * tq_render_obs_gl, or tq_renderer_load_gl to check early), so the software observation runs
 * on a machine without it, and a machine without it gets a clear error naming the library
 * (TQ_ERR_BACKEND) from that call instead of failing to start. The software path's memory is
 * allocated at creation, the GL buffers and context when OSMesa is loaded; after that,
 * rendering a frame allocates nothing in tinyq (Mesa manages its own internals).
 * A renderer is single-threaded: one thread at a time may use it. */
#ifndef TINYQ_SIM_RENDER_H
#define TINYQ_SIM_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/sim/scene.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_OBS_W 96
#define TQ_OBS_H 96
#define TQ_VIEW_W 600
#define TQ_VIEW_H 400

#define TQ_RENDER_OBS_SS 4        /* samples per observation pixel along each axis */
#define TQ_RENDER_VIEW_SS 2       /* samples per view pixel along each axis */
#define TQ_RENDER_MAX_POLYS 8192  /* polygons per frame after culling; more is TQ_ERR_SIZE */
#define TQ_RENDER_DEFAULT_LIB "libOSMesa.so.8"

typedef struct tq_renderer tq_renderer; /* opaque */

/* Creates a renderer whose GL passes will load TQ_RENDER_DEFAULT_LIB (not loaded yet). On
 * failure returns TQ_ERR_NOMEM or TQ_ERR_ARG (out NULL), sets *out to NULL and writes a
 * message naming the problem to err (if err != NULL and err_len > 0). */
tq_status tq_renderer_create(tq_renderer **out, char *err, size_t err_len);
/* Same, with the OSMesa shared library named explicitly (a path or a soname, under 256
 * bytes; TQ_ERR_ARG if empty or longer). */
tq_status tq_renderer_create_lib(tq_renderer **out, const char *osmesa_lib, char *err,
                                 size_t err_len);
/* Loads OSMesa and makes the GL context now (otherwise the first GL pass does): TQ_OK, or
 * TQ_ERR_BACKEND (library missing, no context) / TQ_ERR_NOMEM with the reason in err; a
 * failure is final for this renderer (later GL passes return it again). */
tq_status tq_renderer_load_gl(tq_renderer *r, char *err, size_t err_len);
void tq_renderer_destroy(tq_renderer *r); /* NULL is fine */

/* Observation, (96, 96, 3) uint8, row 0 = top, by the software rasterizer (no OSMesa).
 * TQ_ERR_ARG for null pointers or a scene with non-finite pose/zoom values or n_road > 0 with
 * road == NULL; TQ_ERR_SIZE if the visible geometry exceeds TQ_RENDER_MAX_POLYS. */
tq_status tq_render_obs(tq_renderer *r, const tq_scene *scene, uint8_t *rgb);
/* The observation through OSMesa instead of the software rasterizer (slower, same picture up
 * to edge sampling). Same errors, and TQ_ERR_BACKEND when OSMesa cannot be loaded or GL
 * reports an error (tq_renderer_error says which). */
tq_status tq_render_obs_gl(tq_renderer *r, const tq_scene *scene, uint8_t *rgb);
/* Big view, (400, 600, 3) uint8, row 0 = top, skid marks included, through OSMesa. Same
 * errors as tq_render_obs_gl. */
tq_status tq_render_view(tq_renderer *r, const tq_scene *scene, uint8_t *rgb);

/* Detail of the last failure of this renderer ("" if none); never NULL (also for r == NULL). */
const char *tq_renderer_error(const tq_renderer *r);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_RENDER_H */
