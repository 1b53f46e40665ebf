/* tinyq simulator — the GL pass: the draw list as triangles through OSMesa (loaded by
 * osmesa_loader.c) into a sample buffer. */
#include "render_internal.h"

#include <string.h>

tq_status tq_rnd_gl_draw(tq_renderer *r, int which, uint8_t *fb, int fw, int fh)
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

