/* tinyq simulator — renderer of the CarRacing scene (spec §9), the public interface: one
 * frame is the scene's draw list (render_scene.c), rasterized in software (render_sw.c) or
 * through OSMesa (render_gl.c + render_downsample.c), then the HUD (render_hud.c).
 * render_internal.h says what each file does. */
#include "render_internal.h"

#include <stdlib.h>
#include <string.h>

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
    if (strlen(osmesa_lib) >= sizeof r->osmesa_lib) {
        set_err(err, err_len, "tq_renderer_create: OSMesa library name too long");
        free(r);
        return TQ_ERR_ARG;
    }
    strcpy(r->osmesa_lib, osmesa_lib);
    r->sw = malloc(sizeof(sw_poly) * TQ_RENDER_MAX_POLYS);
    r->row_list = malloc(sizeof(uint16_t) * TQ_RENDER_MAX_POLYS * OBS_PLAY_ROWS);
    r->row_start = malloc(sizeof(uint32_t) * (OBS_PLAY_ROWS + 1));
    r->fb_cpu = malloc(sizeof(uint32_t) * OBS_FB_W * OBS_FB_H);
    r->polys = malloc(sizeof(poly_rec) * TQ_RENDER_MAX_POLYS);
    r->pv = malloc(sizeof(float) * 2 * MAX_POLY_VERTS * TQ_RENDER_MAX_POLYS);
    r->car_patch = malloc(sizeof(uint32_t) * CAR_PATCH_MAX * CAR_PATCH_MAX);
    r->car_xrows = malloc(sizeof(uint16_t) * CAR_PATCH_MAX * TQ_OBS_W * 3);
    r->hud_acc = malloc(sizeof(float) * 3 * HUD_MAX_ROWS * HUD_MAX_COLS);
    if (!r->sw || !r->row_list || !r->row_start || !r->fb_cpu || !r->polys || !r->pv ||
        !r->hud_acc || !r->car_patch || !r->car_xrows) {
        set_err(err, err_len, "renderer: out of memory for frame buffers");
        tq_renderer_destroy(r);
        return TQ_ERR_NOMEM;
    }
    tq_rnd_car_init(r);
    *out = r;
    return TQ_OK;
}

tq_status tq_renderer_create(tq_renderer **out, char *err, size_t err_len)
{
    return tq_renderer_create_lib(out, TQ_RENDER_DEFAULT_LIB, err, err_len);
}

tq_status tq_renderer_load_gl(tq_renderer *r, char *err, size_t err_len)
{
    if (r == NULL) {
        set_err(err, err_len, "tq_renderer_load_gl: renderer is NULL");
        return TQ_ERR_ARG;
    }
    return tq_rnd_gl_load(r, err, err_len);
}

void tq_renderer_destroy(tq_renderer *r)
{
    if (r == NULL)
        return;
    tq_rnd_gl_unload(r);
    free(r->sw);
    free(r->row_list);
    free(r->row_start);
    free(r->fb_cpu);
    free(r->polys);
    free(r->pv);
    free(r->hud_acc);
    free(r->car_patch);
    free(r->car_xrows);
    free(r);
}

const char *tq_renderer_error(const tq_renderer *r)
{
    return r != NULL ? r->err : "";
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
    if (!tq_rnd_scene_ok(sc)) {
        snprintf(r->err, sizeof r->err,
                 "render: invalid scene (non-finite hull/wheel pose, wheel phase or t, "
                 "road/trails pointer missing, or n_trails outside 0..%d)",
                 TQ_SCENE_MAX_TRAILS);
        return TQ_ERR_ARG;
    }
    const int view = pass == PASS_VIEW_GL;
    tq_rnd_build_playfield(r, sc, view);
    if (r->overflow) {
        snprintf(r->err, sizeof r->err, "render: more than %d visible polygons",
                 TQ_RENDER_MAX_POLYS);
        return TQ_ERR_SIZE;
    }
    tq_status st;
    if (pass != PASS_OBS_CPU) {
        st = tq_rnd_gl_load(r, r->err, sizeof r->err);
        if (st != TQ_OK)
            return st;
    }
    if (view) {
        st = tq_rnd_gl_draw(r, 2, r->fb_view, VIEW_FB_W, VIEW_FB_H);
        if (st != TQ_OK)
            return st;
        tq_rnd_downsample(r->fb_view, VIEW_FB_W, VIEW_FB_H, TQ_RENDER_VIEW_SS, rgb, TQ_VIEW_W,
                   VIEW_PLAY_ROWS, VIEW_BIAS);
    } else if (pass == PASS_OBS_GL) {
        st = tq_rnd_gl_draw(r, 1, r->fb_obs, OBS_FB_W, OBS_FB_H);
        if (st != TQ_OK)
            return st;
        tq_rnd_downsample(r->fb_obs, OBS_FB_W, OBS_FB_H, TQ_RENDER_OBS_SS, rgb, TQ_OBS_W,
                   OBS_PLAY_ROWS, OBS_BIAS);
        tq_rnd_car_patch(r, rgb);
    } else {
        tq_rnd_sw_draw_obs(r, rgb);
        tq_rnd_car_patch(r, rgb);
    }
    tq_rnd_build_hud(r, sc);
    if (view)
        tq_rnd_hud_render(r, rgb, TQ_VIEW_W, TQ_VIEW_H, VIEW_PLAY_ROWS, VIEW_BIAS);
    else
        tq_rnd_hud_render(r, rgb, TQ_OBS_W, TQ_OBS_H, OBS_PLAY_ROWS, OBS_BIAS);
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

