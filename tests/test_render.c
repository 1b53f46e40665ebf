/* tinyq tests — renderer (sim/render.h): observations of Gymnasium scene states against
 * Gymnasium's own frames, HUD bars and digits, GL vs software rasterizer, determinism
 * (golden hash), no allocation per frame or per env step, bad input and a missing OSMesa library.
 *
 * tests/data/conformance/seed_S/render_scene_<step>.txt are Gymnasium's scene states dumped
 * by tools/conformance/dump_scene.py along the conformance action scripts; obs_<step>.ppm
 * are the frames Gymnasium rendered for them. Rendering the dumped state isolates the
 * renderer from physics drift. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/sim/image.h"
#include "tinyq/sim/racing.h"
#include "tinyq/sim/render.h"
#include "tinyq/sim/track.h"
#include "util/pixels.h"
#include "util/skip.h"

/* Allocation counter for test_no_allocation_per_frame: the test binary interposes malloc and
 * friends (glibc's __libc_* do the work). Not under ASan, which owns the allocator there. */
#if defined(__SANITIZE_ADDRESS__)
#define COUNT_ALLOCS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define COUNT_ALLOCS 0
#endif
#endif
#ifndef COUNT_ALLOCS
#define COUNT_ALLOCS 1
#endif

#if COUNT_ALLOCS
extern void *__libc_malloc(size_t n);
extern void *__libc_calloc(size_t n, size_t size);
extern void *__libc_realloc(void *p, size_t n);
static volatile int count_allocs;
static volatile long n_allocs;
void *malloc(size_t n)
{
    if (count_allocs)
        n_allocs++;
    return __libc_malloc(n);
}
void *calloc(size_t n, size_t size)
{
    if (count_allocs)
        n_allocs++;
    return __libc_calloc(n, size);
}
void *realloc(void *p, size_t n)
{
    if (count_allocs)
        n_allocs++;
    return __libc_realloc(p, n);
}
#endif

#define OBS_BYTES (TQ_OBS_W * TQ_OBS_H * 3)
#define MAX_ROAD 2048

typedef struct fixture {
    tq_renderer *r;
    tq_track track;
    tq_scene_quad road[MAX_ROAD];
    tq_scene scene;
    uint8_t obs[OBS_BYTES], obs2[OBS_BYTES], ref[OBS_BYTES];
    uint8_t view[TQ_VIEW_W * TQ_VIEW_H * 3];
} fixture;

static int setup(void **state)
{
    fixture *f = calloc(1, sizeof *f);
    if (f == NULL)
        return -1;
    char err[256];
    tq_status st = tq_renderer_create(&f->r, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "renderer: %s\n", err);
        free(f);
        return -1;
    }
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fixture *f = *state;
    tq_renderer_destroy(f->r);
    free(f);
    return 0;
}

/* Road draw list of a seed as car_racing.py builds it: tile i, then kerb i if flagged. */
static size_t build_road(fixture *f, unsigned long long seed)
{
    assert_int_equal(tq_track_generate_seed(&f->track, seed), TQ_OK);
    size_t n = 0;
    for (size_t i = 0; i < f->track.n; i++) {
        assert_true(n + 2 <= MAX_ROAD);
        assert_int_equal(tq_track_tile(&f->track, i, f->road[n].xy), TQ_OK);
        double c = 102.0 + 0.01 * (double)(i % 3) * 255.0;
        f->road[n].rgb[0] = f->road[n].rgb[1] = f->road[n].rgb[2] = c;
        n++;
        int has = 0, red = 0;
        assert_int_equal(tq_track_kerb(&f->track, i, f->road[n].xy, &has, &red), TQ_OK);
        if (has) {
            f->road[n].rgb[0] = 255.0;
            f->road[n].rgb[1] = f->road[n].rgb[2] = red ? 0.0 : 255.0;
            n++;
        }
    }
    return n;
}

/* Reads a dump_scene.py state into f->scene (road geometry from the track module, colours
 * from the dump). */
static void load_scene(fixture *f, int seed, int step)
{
    char path[256];
    snprintf(path, sizeof path, "tests/data/conformance/seed_%d/render_scene_%d.txt", seed, step);
    FILE *fp = fopen(path, "r");
    if (fp == NULL)
        fail_msg("cannot open %s", path);
    tq_scene *s = &f->scene;
    memset(s, 0, sizeof *s);
    size_t n_road = build_road(f, (unsigned long long)seed);
    int ok = fscanf(fp, " t %lf reward %lf", &s->t, &s->reward) == 2;
    ok = ok && fscanf(fp, " hull %lf %lf %lf %lf %lf %lf", &s->hull_x, &s->hull_y,
                      &s->hull_angle, &s->hull_vx, &s->hull_vy, &s->hull_omega) == 6;
    for (int i = 0; i < 4 && ok; i++) {
        int idx = -1;
        tq_scene_wheel *w = &s->wheels[i];
        ok = fscanf(fp, " wheel %d %lf %lf %lf %lf %lf", &idx, &w->x, &w->y, &w->angle,
                    &w->phase, &w->omega) == 6 && idx == i;
    }
    ok = ok && fscanf(fp, " joint %lf", &s->steer_joint_angle) == 1;
    ok = ok && fscanf(fp, " bg %lf %lf %lf", &s->bg_rgb[0], &s->bg_rgb[1], &s->bg_rgb[2]) == 3;
    ok = ok && fscanf(fp, " grass %lf %lf %lf", &s->grass_rgb[0], &s->grass_rgb[1],
                      &s->grass_rgb[2]) == 3;
    size_t n_dump = 0;
    ok = ok && fscanf(fp, " road %zu", &n_dump) == 1;
    if (!ok)
        fail_msg("%s: malformed scene header", path);
    assert_int_equal(n_dump, n_road); /* the dump and the track module agree on the list */
    for (size_t i = 0; i < n_road; i++)
        if (fscanf(fp, " %lf %lf %lf", &f->road[i].rgb[0], &f->road[i].rgb[1],
                   &f->road[i].rgb[2]) != 3)
            fail_msg("%s: road colour %zu missing", path, i);
    fclose(fp);
    s->road = f->road;
    s->n_road = n_road;
}

static void load_ref(fixture *f, int seed, int step)
{
    char path[256];
    int w = 0, h = 0;
    snprintf(path, sizeof path, "tests/data/conformance/seed_%d/obs_%d.ppm", seed, step);
    assert_int_equal(tq_image_read_ppm(path, f->ref, sizeof f->ref, &w, &h), TQ_OK);
    assert_int_equal(w, TQ_OBS_W);
    assert_int_equal(h, TQ_OBS_H);
}

static const int seeds[] = {0, 1, 2, 36};
static const int steps[] = {0, 1, 50, 100, 200, 299};
#define N_SEEDS (sizeof seeds / sizeof seeds[0])
#define N_STEPS (sizeof steps / sizeof steps[0])

/* Window of the observation around the car (x0, y0, x1, y1) once the zoom is complete
 * (t >= 1 s): the car sits at columns 45..51, rows 65..77. */
static const int obs_car[4] = {42, 60, 55, 80};

/* Per frame: at most this many playfield pixels more than 40 levels off in some channel
 * (measured 0 to 3 on the 24 frames, on the car's outline). */
#define MAX_FAR_PIXELS 4

/* The car window (obs_car) of the frames after the zoom: render_car.c draws the car as pygame
 * does. Measured on the 16 frames with it: mean error R/B 0.22-0.41 levels, G 0.22-1.21 (the
 * grass edge next to the road enters the window), largest error 22; with the 4x4 samples
 * alone (tq_rnd_car_patch not called): R/B 1.28-1.78, G up to 3.45, largest 47. */
#define CAR_MAX_MAD_RB 0.8
#define CAR_MAX_MAD_G 1.6
#define CAR_MAX_OFF 30

static void car_window_error(const uint8_t *obs, const uint8_t *ref, double mad[3], int *worst)
{
    long n = 0;
    double sum[3] = {0, 0, 0};
    *worst = 0;
    for (int y = obs_car[1]; y < obs_car[3]; y++)
        for (int x = obs_car[0]; x < obs_car[2]; x++, n++)
            for (int c = 0; c < 3; c++) {
                int d = abs((int)obs[(y * TQ_OBS_W + x) * 3 + c] -
                            (int)ref[(y * TQ_OBS_W + x) * 3 + c]);
                sum[c] += d;
                *worst = d > *worst ? d : *worst;
            }
    for (int c = 0; c < 3; c++)
        mad[c] = sum[c] / (double)n;
}

/* Each kind of object is present where Gymnasium draws it: of the reference's pixels of a
 * kind (flat colour, tqt_obj_count), at least MIN_FOUND of them are of that kind in ours, and
 * of ours at least MIN_FOUND are of that kind in the reference too, over all frames. Measured
 * 0.87 (hull found, red kerb right) to 1.00. */
#define MIN_FOUND 0.8

static void check_objects(const tqt_obj_counts *c, const char *what, const long min_ref[],
                          double min_found)
{
    char msg[256];
    if (tqt_obj_check(c, what, min_ref, min_found, msg, sizeof msg) != 0)
        fail_msg("%s", msg);
}

/* Issue 4 asks for at most 4 levels per channel on the playfield rows (rollouts, with physics
 * drift); on Gymnasium's own states the renderer alone must stay well below that. A mean
 * hides a missing object, so the far pixels are counted per frame and every kind of object
 * is looked for where Gymnasium draws it. */
static void test_conformance_scenes(void **state)
{
    fixture *f = *state;
    tqt_obj_counts objs;
    memset(&objs, 0, sizeof objs);
    char far_msg[160] = "";
    double car_mad[3] = {0, 0, 0};
    int car_worst = 0;
    for (size_t i = 0; i < N_SEEDS; i++)
        for (size_t j = 0; j < N_STEPS; j++) {
            load_scene(f, seeds[i], steps[j]);
            load_ref(f, seeds[i], steps[j]);
            assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
            double play[3], hud[3];
            tqt_mad_rows(play, f->obs, f->ref, TQ_OBS_W, 0, 84);
            tqt_mad_rows(hud, f->obs, f->ref, TQ_OBS_W, 84, 96);
            long far = tqt_far_pixels(f->obs, f->ref, TQ_OBS_W, 0, 84, 40);
            tqt_obj_count(&objs, f->obs, f->ref, TQ_OBS_W, 0, 84,
                          f->scene.t >= 1.0 ? obs_car : NULL);
            printf("seed %2d step %3d: playfield MAD R %.2f G %.2f B %.2f, %ld px > 40 off | "
                   "HUD %.2f %.2f %.2f",
                   seeds[i], steps[j], play[0], play[1], play[2], far, hud[0], hud[1], hud[2]);
            if (f->scene.t >= 1.0) {
                double car[3];
                int worst;
                car_window_error(f->obs, f->ref, car, &worst);
                printf(" | car MAD %.2f %.2f %.2f, max %d", car[0], car[1], car[2], worst);
                for (int c = 0; c < 3; c++)
                    car_mad[c] = car[c] > car_mad[c] ? car[c] : car_mad[c];
                car_worst = worst > car_worst ? worst : car_worst;
            }
            printf("\n");
            for (int c = 0; c < 3; c++) {
                assert_true(play[c] <= 1.5); /* issue goal 4; same state measures < 1 */
                assert_true(hud[c] <= 2.0); /* score digits: measured <= 1.4 */
            }
            if (far > MAX_FAR_PIXELS && far_msg[0] == '\0')
                snprintf(far_msg, sizeof far_msg, "seed %d step %d: %ld playfield pixels more "
                         "than 40 levels off (bound %d)", seeds[i], steps[j], far,
                         MAX_FAR_PIXELS);
        }
    printf("car window: largest MAD R %.2f G %.2f B %.2f (bounds %.2f %.2f %.2f), largest error "
           "%d (bound %d)\n", car_mad[0], car_mad[1], car_mad[2], CAR_MAX_MAD_RB, CAR_MAX_MAD_G,
           CAR_MAX_MAD_RB, car_worst, CAR_MAX_OFF);
    assert_true(car_mad[0] <= CAR_MAX_MAD_RB && car_mad[2] <= CAR_MAX_MAD_RB);
    assert_true(car_mad[1] <= CAR_MAX_MAD_G);
    assert_true(car_worst <= CAR_MAX_OFF);
    /* every kind is seen in thousands of pixels, the car and the kerbs in tens */
    static const long min_ref[TQT_OBJ_N] = {0, 10000, 10000, 10000, 20, 20, 50, 20};
    char obj_msg[256];
    int bad_objs = tqt_obj_check(&objs, "observations", min_ref, MIN_FOUND, obj_msg,
                                 sizeof obj_msg);
    /* both checks report before either fails */
    if (far_msg[0] != '\0' || bad_objs)
        fail_msg("%s%s%s", far_msg, far_msg[0] && bad_objs ? "; " : "", bad_objs ? obj_msg : "");
}

/* The OSMesa pass and the software rasterizer draw the same list on the same sample grid. */
static void test_gl_matches_software(void **state)
{
    fixture *f = *state;
    for (size_t j = 0; j < sizeof steps / sizeof steps[0]; j++) {
        load_scene(f, 0, steps[j]);
        assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
        assert_int_equal(tq_render_obs_gl(f->r, &f->scene, f->obs2), TQ_OK);
        double d[3];
        tqt_mad_rows(d, f->obs, f->obs2, TQ_OBS_W, 0, 96);
        for (int c = 0; c < 3; c++)
            assert_true(d[c] <= 0.25);
    }
}

static uint64_t fnv1a(const uint8_t *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3ull;
    }
    return h;
}

/* Identical states give identical pixels, also after rendering something else in between. */
static void test_golden_hash(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 50);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    uint64_t h = fnv1a(f->obs, OBS_BYTES);
    tq_scene other = f->scene;
    other.hull_angle += 0.3;
    other.t = 0.3;
    assert_int_equal(tq_render_obs(f->r, &other, f->obs2), TQ_OK);
    assert_int_not_equal(fnv1a(f->obs2, OBS_BYTES), h);
    assert_int_equal(tq_render_view(f->r, &other, f->view), TQ_OK);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs2), TQ_OK);
    assert_memory_equal(f->obs, f->obs2, OBS_BYTES);
    printf("golden hash seed 0 step 50: 0x%016llx\n", (unsigned long long)h);
    /* pinned so any change of the picture is seen; update with the printed value when the
     * renderer is changed on purpose (and the conformance figures are re-measured). This frame
     * (few polygons) takes the run path; building with SW_RUNS_MAX_POLYS 0 (sample path only)
     * gives the same two values, so the paths agree bit for bit. */
    assert_int_equal(h, 0x0e034ec19d62218aull);
    /* the reset frame (~680 visible polygons) goes through the sample path */
    load_scene(f, 0, 0);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    h = fnv1a(f->obs, OBS_BYTES);
    printf("golden hash seed 0 step 0: 0x%016llx\n", (unsigned long long)h);
    assert_int_equal(h, 0x6bc5a29f1dce93e3ull);
}

/* Orientation and flat colours: the car sits at obs (48, ~72) facing up; flat areas come out
 * 2 levels darker than drawn (smoothscale's truncation), also for randomised colours. */
static void test_orientation_and_colours(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 100);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    const uint8_t *hull = f->obs + (70 * TQ_OBS_W + 48) * 3;
    assert_true(hull[0] > 150 && hull[1] < 60 && hull[2] < 60);

    /* no road, hull (angle 0, full zoom) at the centre of the grass patch [0, G]^2 */
    const double G = 2000.0 / 6.0 / 20.0;
    tq_scene s = f->scene;
    s.n_road = 0;
    s.t = 1.0;
    s.hull_angle = 0.0;
    s.hull_x = s.hull_y = G / 2;
    s.bg_rgb[0] = 10.7;
    s.bg_rgb[1] = 130.2;
    s.bg_rgb[2] = 250.9;
    s.grass_rgb[0] = 200.0;
    s.grass_rgb[1] = 1.0;
    s.grass_rgb[2] = 77.5;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_OK);
    const uint8_t *bg = f->obs + (40 * TQ_OBS_W + 20) * 3;    /* cell [-G, 0] x [G, 2G] */
    const uint8_t *grass = f->obs + (62 * TQ_OBS_W + 40) * 3; /* around the car: the patch */
    assert_int_equal(bg[0], 8);
    assert_int_equal(bg[1], 128);
    assert_int_equal(bg[2], 248);
    assert_int_equal(grass[0], 198);
    assert_int_equal(grass[1], 0);
    assert_int_equal(grass[2], 75);
}

/* HUD: bars where Gymnasium puts them (spec §9.2 point 5), nothing when the value is ~0. */
static void test_hud_bars(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 1);
    tq_scene s = f->scene;
    s.hull_vx = s.hull_vy = 0.0;
    for (int i = 0; i < 4; i++)
        s.wheels[i].omega = 0.0;
    s.steer_joint_angle = 0.0;
    s.hull_omega = 0.0;
    s.reward = 0.0;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_OK);
    for (int y = 84; y < 96; y++)
        for (int x = 16; x < 96; x++) /* right of the score digits: all black */
            for (int c = 0; c < 3; c++)
                assert_int_equal(f->obs[(y * TQ_OBS_W + x) * 3 + c], 0);
    s.hull_vx = 60.0;
    s.hull_vy = 80.0; /* |v| = 100: white bar x 125..150, y 740..780 */
    s.steer_joint_angle = -0.2; /* green bar x 500..550, y 720..760 */
    s.hull_omega = 1.0; /* red bar x 730..750 */
    s.wheels[2].omega = 100.0; /* (51, 0, 255) bar at x 225..250, y 760..780 */
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_OK);
    const uint8_t *speed = f->obs + (91 * TQ_OBS_W + 13) * 3; /* x 135-145, y 758-767 */
    assert_int_equal(speed[0], 253);
    assert_int_equal(speed[1], 253);
    assert_int_equal(speed[2], 253);
    const uint8_t *steer = f->obs + (88 * TQ_OBS_W + 50) * 3;
    assert_int_equal(steer[0], 0);
    assert_int_equal(steer[1], 253);
    const uint8_t *gyro = f->obs + (88 * TQ_OBS_W + 71) * 3; /* x 739.6-750 */
    assert_true(gyro[0] > 200 && gyro[1] == 0);
    const uint8_t *abs_bar = f->obs + (93 * TQ_OBS_W + 22) * 3; /* x 229-240, y 775-783 */
    assert_true(abs_bar[2] > 100 && abs_bar[1] == 0 && abs_bar[0] > 10);
}

/* Score digits: more ink for "8888" than for "1111", "-" only for negative rewards. */
static void test_score_digits(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 1);
    double ink[3] = {0, 0, 0};
    const double rewards[3] = {1111.0, 8888.0, -1.0};
    for (int k = 0; k < 3; k++) {
        f->scene.reward = rewards[k];
        assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
        for (int y = 84; y < 96; y++)
            for (int x = 0; x < 12; x++)
                ink[k] += f->obs[(y * TQ_OBS_W + x) * 3];
    }
    assert_true(ink[1] > 1.5 * ink[0]);
    assert_true(ink[0] > 0.0 && ink[2] > 0.0);
}

/* The view: car hull at (300, 300) in red, skid trails only in the view. */
static void test_view_and_trails(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 100);
    assert_int_equal(tq_render_view(f->r, &f->scene, f->view), TQ_OK);
    const uint8_t *hull = f->view + (295 * TQ_VIEW_W + 300) * 3;
    assert_true(hull[0] > 180 && hull[1] < 30 && hull[2] < 30);
    /* a black trail across the screen, 2 m ahead of the car: changes the view only */
    tq_scene_trail tr;
    memset(&tr, 0, sizeof tr);
    tr.n_points = 2;
    double ca = cos(f->scene.hull_angle), sa = sin(f->scene.hull_angle);
    for (int i = 0; i < 2; i++) {
        double side = i ? 20.0 : -20.0, ahead = 8.0;
        tr.xy[i][0] = f->scene.hull_x + ca * side - sa * ahead;
        tr.xy[i][1] = f->scene.hull_y + sa * side + ca * ahead;
    }
    tq_scene s = f->scene;
    s.trails = &tr;
    s.n_trails = 1;
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    assert_int_equal(tq_render_obs(f->r, &s, f->obs2), TQ_OK);
    assert_memory_equal(f->obs, f->obs2, OBS_BYTES);
    static uint8_t view2[TQ_VIEW_W * TQ_VIEW_H * 3];
    assert_int_equal(tq_render_view(f->r, &s, view2), TQ_OK);
    /* 8 m ahead at 16.2 px/m = 130 canvas px above the car: view row (600-130)/2 = 235 */
    long darker = 0;
    for (int x = 0; x < TQ_VIEW_W; x++)
        for (int y = 230; y < 240; y++)
            darker +=
                view2[(y * TQ_VIEW_W + x) * 3 + 1] + 40 < f->view[(y * TQ_VIEW_W + x) * 3 + 1];
    assert_true(darker > 500);
}

/* The env's own rollout frames against Gymnasium's (physics and renderer together) are
 * tests/test_racing.c's test_observations_match_gymnasium. */

/* The big view against Gymnasium's rgb_array (render_mode="rgb_array") after 100 steps of
 * seed 0, skid marks included; view_100.png was saved from env.render() (`dump_scene.py
 * --seed 0 ... --steps 100` writes the same picture as gym_view_100.ppm). */
/* measured 497, nearly all on the road's edges: at view scale an anti-aliased edge placed
 * a fraction of a pixel apart differs by ~50 levels along its whole length; a wheel covers
 * ~50 view pixels */
#define MAX_VIEW_FAR_PIXELS 600
static void test_view_conformance(void **state)
{
    fixture *f = *state;
    static uint8_t ref[TQ_VIEW_W * TQ_VIEW_H * 3];
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    assert_true(png_image_begin_read_from_file(&img, "tests/data/conformance/seed_0/view_100.png"));
    assert_int_equal(img.width, TQ_VIEW_W);
    assert_int_equal(img.height, TQ_VIEW_H);
    img.format = PNG_FORMAT_RGB;
    assert_true(png_image_finish_read(&img, NULL, ref, TQ_VIEW_W * 3, NULL));

    tq_racing_config cfg = tq_racing_default_config();
    tq_racing *env = NULL;
    assert_int_equal(tq_racing_create(&env, &cfg, NULL, 0), TQ_OK);
    assert_int_equal(tq_racing_reset(env, 0, 1), TQ_OK);
    FILE *fp = fopen("tests/data/conformance/seed_0/actions.txt", "r");
    assert_non_null(fp);
    for (int step = 1; step <= 100; step++) {
        int a = -1;
        assert_int_equal(fscanf(fp, "%d", &a), 1);
        assert_int_equal(tq_racing_step_discrete(env, a, NULL), TQ_OK);
    }
    fclose(fp);
    assert_int_equal(tq_racing_render_view(env, f->view), TQ_OK);
    tq_racing_destroy(env);
    double play[3], hud3[3];
    tqt_mad_rows(play, f->view, ref, TQ_VIEW_W, 0, 350);
    tqt_mad_rows(hud3, f->view, ref, TQ_VIEW_W, 350, TQ_VIEW_H);
    double hud = (hud3[0] + hud3[1] + hud3[2]) / 3.0;
    long far = tqt_far_pixels(f->view, ref, TQ_VIEW_W, 0, 350, 40);
    printf("view seed 0 step 100: playfield MAD R %.2f G %.2f B %.2f, %ld px > 40 off | "
           "HUD %.2f\n", play[0], play[1], play[2], far, hud);
    for (int c = 0; c < 3; c++)
        assert_true(play[c] <= 1.0);
    assert_true(hud <= 3.0);
    /* the car's parts at view scale (~10 px/m): hull and wheels where Gymnasium draws them */
    static const int view_car[4] = {280, 270, 320, 325};
    tqt_obj_counts objs;
    memset(&objs, 0, sizeof objs);
    tqt_obj_count(&objs, f->view, ref, TQ_VIEW_W, 0, 350, view_car);
    static const long min_ref[TQT_OBJ_N] = {0, 10000, 10000, 10000, 0, 0, 300, 100};
    /* measured 0.79 (wheel right: its stripe and outline pixels) to 1.00 */
    check_objects(&objs, "view", min_ref, 0.7);
    /* each of the four hull parts shows: the smallest (the front spoiler, ~90 view pixels)
     * is a sixth of the hull's 525; measured 0.935 found */
    const double hull_found = (double)objs.found[TQT_OBJ_HULL] / (double)objs.ref[TQT_OBJ_HULL];
    if (hull_found < 0.85)
        fail_msg("view: %.3f of Gymnasium's hull pixels found (bound 0.85): a hull part is "
                 "missing or misplaced", hull_found);
    if (far > MAX_VIEW_FAR_PIXELS)
        fail_msg("view: %ld playfield pixels more than 40 levels off (bound %d)", far,
                 MAX_VIEW_FAR_PIXELS);
}

/* Rendering allocates nothing in tinyq or (for the software observation path) in Mesa. */
static void test_no_allocation_per_frame(void **state)
{
#if COUNT_ALLOCS
    fixture *f = *state;
    load_scene(f, 2, 50);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    n_allocs = 0;
    count_allocs = 1;
    for (int i = 0; i < 20; i++) {
        f->scene.hull_angle += 0.01;
        tq_render_obs(f->r, &f->scene, f->obs);
    }
    count_allocs = 0;
    assert_int_equal(n_allocs, 0);
#else
    (void)state;
    tqt_skip("under ASan, which owns the allocator, malloc cannot be counted");
#endif
}

/* Issue 3: no allocation per environment step (car, Box2D step, contacts, rules), with and
 * without the observation; the actions (gas, steering, braking) make contacts and skids. */
static void test_no_allocation_per_step(void **state)
{
    (void)state;
#if COUNT_ALLOCS
    for (int render = 0; render <= 1; render++) {
        tq_racing_config cfg = tq_racing_default_config();
        cfg.render = render;
        tq_racing *env = NULL;
        assert_int_equal(tq_racing_create(&env, &cfg, NULL, 0), TQ_OK);
        assert_int_equal(tq_racing_reset(env, 2, 1), TQ_OK);
        static const int pattern[] = {3, 3, 3, 3, 3, 3, 1, 1, 3, 3, 2, 2, 4, 4, 0, 3};
        n_allocs = 0;
        count_allocs = 1;
        for (int i = 0; i < 600; i++)
            if (tq_racing_step_discrete(env, pattern[(i / 4) % 16], NULL) != TQ_OK)
                break;
        count_allocs = 0;
        assert_int_equal(tq_racing_elapsed_steps(env), 600);
        assert_int_equal(n_allocs, 0);
        tq_racing_destroy(env);
    }
#else
    tqt_skip("under ASan, which owns the allocator, malloc cannot be counted");
#endif
}

static void test_bad_input(void **state)
{
    fixture *f = *state;
    load_scene(f, 0, 1);
    assert_int_equal(tq_render_obs(f->r, NULL, f->obs), TQ_ERR_ARG);
    assert_int_equal(tq_render_obs(f->r, &f->scene, NULL), TQ_ERR_ARG);
    assert_int_equal(tq_render_obs(NULL, &f->scene, f->obs), TQ_ERR_ARG);
    tq_scene s = f->scene;
    s.hull_x = NAN;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_ERR_ARG);
    assert_non_null(strstr(tq_renderer_error(f->r), "non-finite"));
    s = f->scene;
    s.road = NULL;
    assert_int_equal(tq_render_view(f->r, &s, f->view), TQ_ERR_ARG);
    s = f->scene;
    s.wheels[3].phase = INFINITY;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_ERR_ARG);
    /* absurd but finite values are drawn (nothing visible), not a crash */
    s = f->scene;
    s.hull_x = 1e300;
    s.wheels[0].x = -1e300;
    s.hull_vx = 1e300;
    s.steer_joint_angle = -1e200;
    s.hull_omega = NAN;
    s.reward = -1e300;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_OK);
    assert_int_equal(tq_render_view(f->r, &s, f->view), TQ_OK);
    s = f->scene;
    s.n_trails = TQ_SCENE_MAX_TRAILS + 1;
    assert_int_equal(tq_render_obs(f->r, &s, f->obs), TQ_ERR_ARG);
    /* the renderer stays usable after errors */
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs), TQ_OK);
    assert_string_equal(tq_renderer_error(f->r), "");
    assert_string_equal(tq_renderer_error(NULL), "");
}

/* Two renderers in one thread (a training env and an evaluation env): each keeps drawing into
 * its own picture although both bind GL contexts. */
static void test_two_renderers(void **state)
{
    fixture *f = *state;
    tq_renderer *other = NULL;
    char err[256];
    assert_int_equal(tq_renderer_create(&other, err, sizeof err), TQ_OK);
    load_scene(f, 1, 50);
    tq_scene a = f->scene, b = f->scene, c = f->scene;
    b.hull_angle += 1.0;
    c.hull_angle -= 1.0;
    static uint8_t vc[TQ_VIEW_W * TQ_VIEW_H * 3], vb[TQ_VIEW_W * TQ_VIEW_H * 3];
    assert_int_equal(tq_render_view(f->r, &c, vc), TQ_OK);
    assert_int_equal(tq_render_view(f->r, &a, f->view), TQ_OK);
    assert_memory_not_equal(vc, f->view, sizeof vc); /* really drawn, not a stale buffer */
    assert_int_equal(tq_render_view(other, &b, vb), TQ_OK);
    assert_int_equal(tq_render_view(f->r, &c, f->view), TQ_OK); /* must rebind its context */
    assert_memory_equal(vc, f->view, sizeof vc);
    tq_renderer_destroy(other);
    assert_int_equal(tq_render_view(f->r, &a, f->view), TQ_OK);
    assert_int_equal(tq_render_view(f->r, &c, f->view), TQ_OK);
    assert_memory_equal(vc, f->view, sizeof vc);
}

/* Without libOSMesa the software observation still works; the GL passes name the library. */
static void test_missing_library(void **state)
{
    fixture *f = *state;
    tq_renderer *r = NULL;
    char err[256];
    const char *lib = "/nonexistent/libOSMesa.so.8";
    assert_int_equal(tq_renderer_create_lib(&r, lib, err, sizeof err), TQ_OK);
    load_scene(f, 0, 50);
    assert_int_equal(tq_render_obs(r, &f->scene, f->obs), TQ_OK);
    assert_int_equal(tq_render_obs(f->r, &f->scene, f->obs2), TQ_OK);
    assert_memory_equal(f->obs, f->obs2, OBS_BYTES); /* the same picture as with OSMesa */
    assert_int_equal(tq_render_view(r, &f->scene, f->view), TQ_ERR_BACKEND);
    assert_non_null(strstr(tq_renderer_error(r), lib));
    assert_non_null(strstr(tq_renderer_error(r), "libosmesa6"));
    assert_int_equal(tq_render_obs_gl(r, &f->scene, f->obs2), TQ_ERR_BACKEND);
    assert_non_null(strstr(tq_renderer_error(r), lib));
    err[0] = '\0';
    assert_int_equal(tq_renderer_load_gl(r, err, sizeof err), TQ_ERR_BACKEND);
    assert_non_null(strstr(err, lib));
    assert_int_equal(tq_render_obs(r, &f->scene, f->obs2), TQ_OK); /* still usable */
    tq_renderer_destroy(r);
    assert_int_equal(tq_renderer_load_gl(f->r, err, sizeof err), TQ_OK);
    assert_int_equal(tq_renderer_load_gl(NULL, err, sizeof err), TQ_ERR_ARG);
    r = (tq_renderer *)&r; /* must be reset to NULL */
    assert_int_equal(tq_renderer_create_lib(&r, "", err, sizeof err), TQ_ERR_ARG);
    assert_null(r);
    assert_int_equal(tq_renderer_create(NULL, err, sizeof err), TQ_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_conformance_scenes),
        cmocka_unit_test(test_gl_matches_software),
        cmocka_unit_test(test_golden_hash),
        cmocka_unit_test(test_orientation_and_colours),
        cmocka_unit_test(test_hud_bars),
        cmocka_unit_test(test_score_digits),
        cmocka_unit_test(test_view_and_trails),
        cmocka_unit_test(test_view_conformance),
        cmocka_unit_test(test_no_allocation_per_frame),
        cmocka_unit_test(test_no_allocation_per_step),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_two_renderers),
        cmocka_unit_test(test_missing_library),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
