/* tinyq program — `tinyq bench render`: time of one observation (software rasterizer and
 * OSMesa) and one big view, on the scenes of a real drive (the zoom-in of the first second
 * included), one thread. */
#include <getopt.h>
#include <stdlib.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/sim/racing.h"
#include "tinyq/sim/render.h"

static void bench_render_usage(FILE *f)
{
    fprintf(f, "usage: tinyq bench render [--steps N] [--repeat R] [--seed S]\n\n"
               "Drives CarRacing (seed S, gas with some steering) for N steps and renders each\n"
               "step's scene R times. Prints render_obs_ms (software rasterizer, what the env\n"
               "uses), render_obs_gl_ms (the same through OSMesa) and render_view_ms (600x400).\n"
               "  --steps N    scenes (default 200)\n"
               "  --repeat R   renders per scene and kind (default 10)\n"
               "  --seed S     track seed (default 0)\n");
}

/* Renders every scene `repeat` times with fn; returns ms per frame or -1 on error. */
static double time_kind(tq_racing *env, tq_renderer *r, unsigned long long seed,
                        unsigned long long steps, unsigned long long repeat,
                        tq_status (*fn)(tq_renderer *, const tq_scene *, uint8_t *), uint8_t *buf)
{
    /* action pattern: gas, then alternate steering, so the car turns and the view rotates */
    static const int pattern[16] = {3, 3, 3, 3, 3, 3, 3, 3, 1, 1, 3, 3, 2, 2, 2, 3};
    if (tq_racing_reset(env, seed, 1) != TQ_OK)
        return -1.0;
    double total = 0.0;
    unsigned long long frames = 0;
    for (unsigned long long i = 0; i < steps; i++) {
        tq_scene s;
        if (tq_racing_scene(env, &s) != TQ_OK)
            return -1.0;
        double t0 = tq_cli_now_s();
        for (unsigned long long k = 0; k < repeat; k++)
            if (fn(r, &s, buf) != TQ_OK)
                return -1.0;
        total += tq_cli_now_s() - t0;
        frames += repeat;
        if (tq_racing_step_discrete(env, pattern[(i / 4) % 16], NULL) != TQ_OK)
            return -1.0;
    }
    return 1e3 * total / (double)frames;
}

int tq_bench_render(int argc, char **argv)
{
    static const struct option opts[] = {
        {"steps", required_argument, 0, 'n'},
        {"repeat", required_argument, 0, 'r'},
        {"seed", required_argument, 0, 's'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    unsigned long long steps = 200, repeat = 10, seed = 0;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'n':
            if (!tq_cli_parse_u64("bench render", "--steps", optarg, &steps))
                return 2;
            break;
        case 'r':
            if (!tq_cli_parse_u64("bench render", "--repeat", optarg, &repeat))
                return 2;
            break;
        case 's':
            if (!tq_cli_parse_u64("bench render", "--seed", optarg, &seed))
                return 2;
            break;
        case 'h':
            bench_render_usage(stdout);
            return 0;
        default:
            bench_render_usage(stderr);
            return 2;
        }
    }
    if (steps == 0 || repeat == 0) {
        fprintf(stderr, "tinyq bench render: invalid value for %s: '0' (expected at least 1)\n",
                steps == 0 ? "--steps" : "--repeat");
        return 2;
    }
    if (!tq_cli_args_done("bench render", argc, argv, optind, NULL)) {
        bench_render_usage(stderr);
        return 2;
    }
    char err[256];
    tq_racing_config cfg = tq_racing_default_config();
    cfg.render = 0; /* the env only supplies scenes; this renderer is the one timed */
    cfg.max_episode_steps = 0;
    tq_racing *env = NULL;
    tq_status st = tq_racing_create(&env, &cfg, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq bench render: %s\n", err);
        return 1;
    }
    tq_renderer *r = NULL;
    st = tq_renderer_create(&r, err, sizeof err);
    if (st == TQ_OK) /* load OSMesa now: not inside the timed GL frames */
        st = tq_renderer_load_gl(r, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq bench render: %s\n", err);
        tq_renderer_destroy(r);
        tq_racing_destroy(env);
        return 1;
    }
    uint8_t *buf = malloc((size_t)TQ_VIEW_W * TQ_VIEW_H * 3);
    int rc = 0;
    if (buf == NULL) {
        fprintf(stderr, "tinyq bench render: out of memory\n");
        rc = 1;
    } else {
        double obs = time_kind(env, r, seed, steps, repeat, tq_render_obs, buf);
        double gl = time_kind(env, r, seed, steps, repeat, tq_render_obs_gl, buf);
        unsigned long long vr = repeat > 2 ? repeat / 2 : 1;
        double view = time_kind(env, r, seed, steps, vr, tq_render_view, buf);
        if (obs < 0.0 || gl < 0.0 || view < 0.0) {
            fprintf(stderr, "tinyq bench render: rendering failed: %s\n", tq_renderer_error(r));
            rc = 1;
        } else {
            printf("render_scenes %llu\nrender_obs_ms %.4f\nrender_obs_gl_ms %.4f\n"
                   "render_view_ms %.4f\n",
                   steps, obs, gl, view);
        }
    }
    free(buf);
    tq_renderer_destroy(r);
    tq_racing_destroy(env);
    return rc;
}
