/* tinyq simulator — libOSMesa, loaded with dlopen when a GL pass (the big view or the
 * observation through GL) is first asked for, so the software observation path runs on a
 * machine without it. Loads the GL entry points, allocates the GL buffers and makes the
 * off-screen context, once per renderer; a failure is kept and reported again. */
#include "render_internal.h"

#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>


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
        if (!load_sym(r->lib, name, &r->gl.field, sizeof r->gl.field, err, err_len))         \
            return TQ_ERR_BACKEND;                                                           \
    } while (0)

static tq_status gl_setup(tq_renderer *r, char *err, size_t err_len)
{
    r->lib = dlopen(r->osmesa_lib, RTLD_NOW | RTLD_LOCAL);
    if (r->lib == NULL) {
        snprintf(err, err_len, "cannot load OSMesa (%s): %s (install libosmesa6)",
                 r->osmesa_lib, dlerror());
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
    r->xy = malloc(sizeof(float) * 2 * MAX_GL_VERTS);
    r->rgba = malloc(4u * MAX_GL_VERTS);
    if (!r->fb_obs || !r->fb_view || !r->xy || !r->rgba) {
        set_err(err, err_len, "renderer: out of memory for the GL frame buffers");
        return TQ_ERR_NOMEM;
    }
    r->ctx = r->gl.CreateContextExt(OSMESA_RGBA, 0, 0, 0, NULL);
    if (r->ctx == NULL) {
        set_err(err, err_len, "OSMesaCreateContextExt failed: no off-screen GL context "
                              "(out of memory or no usable Mesa driver)");
        return TQ_ERR_BACKEND;
    }
    /* bind once now so a context that cannot render fails here */
    if (!r->gl.MakeCurrent(r->ctx, r->fb_obs, GL_UNSIGNED_BYTE, OBS_FB_W, OBS_FB_H)) {
        set_err(err, err_len, "OSMesaMakeCurrent failed for the observation buffer");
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
        return TQ_ERR_BACKEND;
    }
    return TQ_OK;
}

tq_status tq_rnd_gl_load(tq_renderer *r, char *err, size_t err_len)
{
    if (r->ctx != NULL)
        return TQ_OK;
    if (r->gl_tried) { /* failed before: the same answer, without retrying dlopen */
        set_err(err, err_len, r->gl_failed);
        return TQ_ERR_BACKEND;
    }
    r->gl_tried = 1;
    tq_status st = gl_setup(r, r->gl_failed, sizeof r->gl_failed);
    if (st != TQ_OK) {
        tq_rnd_gl_unload(r);
        set_err(err, err_len, r->gl_failed);
        return st == TQ_ERR_NOMEM ? TQ_ERR_NOMEM : TQ_ERR_BACKEND;
    }
    r->gl_failed[0] = '\0';
    return TQ_OK;
}

void tq_rnd_gl_unload(tq_renderer *r)
{
    if (r->ctx != NULL)
        r->gl.DestroyContext(r->ctx);
    r->ctx = NULL;
    /* libOSMesa stays loaded: Mesa registers atexit/TLS state that dlclose would leave dangling */
    free(r->fb_obs);
    free(r->fb_view);
    free(r->xy);
    free(r->rgba);
    r->fb_obs = r->fb_view = NULL;
    r->xy = NULL;
    r->rgba = NULL;
}
