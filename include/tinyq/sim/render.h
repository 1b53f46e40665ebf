/* tinyq simulator — renderer interface (host only). OSMesa backend: off-screen, no display.
 *
 * One renderer draws the CarRacing scene (sim/scene.h) as
 *   - the agent's observation: 96x96 RGB, row 0 at the top (Gymnasium's state_pixels), and
 *   - the big view: 600x400 RGB with skid marks (Gymnasium's rgb_array), for people.
 * All memory is allocated at creation; rendering a frame allocates nothing. */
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

typedef struct tq_renderer tq_renderer; /* opaque */

/* Creates the off-screen GL context and buffers. On failure (no OSMesa, out of memory)
 * returns TQ_ERR_BACKEND or TQ_ERR_NOMEM, *out = NULL, and tq_render_last_error(NULL)
 * is not available: the message is written to err (if err_len > 0). */
tq_status tq_renderer_create(tq_renderer **out, char *err, size_t err_len);
void tq_renderer_destroy(tq_renderer *r);

/* Observation, (96, 96, 3) uint8, row 0 = top. */
tq_status tq_render_obs(tq_renderer *r, const tq_scene *scene, uint8_t *rgb);
/* Big view, (400, 600, 3) uint8, row 0 = top, skid marks included. */
tq_status tq_render_view(tq_renderer *r, const tq_scene *scene, uint8_t *rgb);

/* Detail of the last failure of this renderer ("" if none); never NULL. */
const char *tq_renderer_error(const tq_renderer *r);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_RENDER_H */
