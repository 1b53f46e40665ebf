/* tinyq program — `tinyq rollout --seed S --actions FILE [--frames DIR] ...`: replays
 * actions in CarRacing and prints the trajectory in the format of ../shared/conformance/
 * trajectory.csv:
 *   step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated
 * (hull position, angle, linear velocity after each step; floats in the shortest form that
 * reads back exactly, like Python's repr). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>

#include "actions.h"
#include "cli.h"
#include "cmds.h"
#include "fileio.h"
#include "obsfile.h"
#include "tinyq/net.h"
#include "tinyq/preprocess.h"
#include "tinyq/sim/image.h"
#include "tinyq/sim/outfile.h"
#include "tinyq/sim/racing.h"
#include "tinyq/sim/render.h"
#include "tinyq/sim/video.h"

static void rollout_usage(FILE *f)
{
    fprintf(f,
            "usage: tinyq rollout --seed S --actions FILE [--frames DIR] [--png DIR]\n"
            "                     [--video FILE] [--continuous]\n"
            "                     [--stacks FILE] [--fixed-lap-rule] [--max-steps N]\n"
            "                     [--box2d24-limit] [--renderer soft|osmesa]\n\n"
            "Resets CarRacing-v3 with seed S, steps through FILE (one action a line: a discrete\n"
            "action 0..4, or with --continuous 'steer gas brake'), prints CSV\n"
            "step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated and stops\n"
            "after the step that ends the episode.\n"
            "  --frames DIR      write DIR/obs_<step>.ppm (96x96 P6; step 0 = reset observation)\n"
            "  --png DIR         write DIR/obs_<step>.png (the same observations as PNG)\n"
            "  --video FILE      record the 600x400 view (skid marks included) at 50 fps: MP4\n"
            "                    through ffmpeg, or an animated GIF (FILE.gif) without ffmpeg\n"
            "                    or when FILE ends in .gif\n"
            "  --stacks FILE     write the network's observation stacks, one per step (step 0 =\n"
            "                    the reset stack, its frame repeated 4 times): raw little-endian\n"
            "                    float32 (N,4,84,84), gray/255, oldest frame first (the input of\n"
            "                    tinyq infer and of int8 calibration); written whole or not at all\n"
            "  --continuous      continuous actions (default: discrete, Gymnasium's mapping)\n"
            "  --fixed-lap-rule  the corrected lap rule (Gymnasium PR #1670)\n"
            "  --max-steps N     episode step limit (default 1000, 0 = none)\n"
            "  --box2d24-limit   Box2D 2.4's own joint limit instead of 2.3's activation\n"
            "                    (further from Gymnasium; see sim/racing.h)\n"
            "  --renderer R      observations by soft, the software rasterizer (default, needs\n"
            "                    no OSMesa), or by osmesa (OSMesa's GL pass, for comparison);\n"
            "                    OSMesa is loaded only for this or --video\n");
}

/* Shortest %g that reads back to the same double (Python repr's digits). */
static void put_double(double v)
{
    char buf[40];
    for (int p = 1; p <= 17; p++) {
        snprintf(buf, sizeof buf, "%.*g", p, v);
        if (strtod(buf, NULL) == v)
            break;
    }
    fputs(buf, stdout);
}

typedef tq_action_list action_list;

/* One action per line (actions.h). */
static int read_actions(const char *path, int continuous, action_list *out)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "tinyq rollout: cannot open %s: %s\n", path, strerror(errno));
        return 0;
    }
    char err[4400];
    int ok = tq_actions_read(out, err, f, path, continuous, sizeof err);
    fclose(f);
    if (!ok)
        fprintf(stderr, "tinyq rollout: %s\n", err);
    return ok;
}

/* Per-step frame outputs (--frames, --png, --video): opened in frames_open, written in
 * frames_emit, finished in frames_close. */
typedef struct frame_sinks {
    const char *ppm_dir;    /* --frames DIR, or NULL */
    const char *png_dir;    /* --png DIR, or NULL */
    const char *video_path; /* --video FILE, or NULL */
    const char *stacks_path;/* --stacks FILE, or NULL */
    tq_outfile stacks;      /* its temporary file while the rollout runs */
    int stacks_open;
    tq_frame_stack stack;   /* the last 4 preprocessed frames, oldest first */
    tq_video *video;
    uint8_t *view;          /* TQ_VIEW_W x TQ_VIEW_H x 3, for the video */
} frame_sinks;

static int frames_wanted(const frame_sinks *fs)
{
    return fs->ppm_dir != NULL || fs->png_dir != NULL || fs->video_path != NULL ||
           fs->stacks_path != NULL;
}

/* Appends the stack ending with this step's frame (at step 0 the frame fills all 4). */
static int stacks_emit(frame_sinks *fs, const uint8_t *obs, int step)
{
    uint8_t frame[TQ_PP_FRAME];
    if (tq_preprocess_frame(frame, obs, 96, 96, 3) != TQ_OK) {
        fprintf(stderr, "tinyq rollout: preprocessing the observation failed\n");
        return 0;
    }
    if (step == 0)
        tq_stack_reset(&fs->stack, frame);
    else
        tq_stack_push(&fs->stack, frame);
    static float x[TQ_NET_IN_SIZE]; /* program code: one stack at a time */
    tq_stack_to_f32(x, &fs->stack);
    if (!tq_obs_write(fs->stacks.f, x)) {
        fprintf(stderr, "tinyq rollout: writing %s: %s\n", fs->stacks_path, strerror(errno));
        return 0;
    }
    return 1;
}

static int frames_open(frame_sinks *fs)
{
    const char *dirs[2] = {fs->ppm_dir, fs->png_dir};
    for (int i = 0; i < 2; i++) {
        char err[4200];
        if (dirs[i] && tq_dir_make(err, dirs[i], sizeof err) != TQ_OK) {
            fprintf(stderr, "tinyq rollout: %s\n", err);
            return 0;
        }
    }
    if (fs->stacks_path) {
        int e = tq_outfile_open(&fs->stacks, fs->stacks_path);
        if (e != 0) {
            fprintf(stderr, "tinyq rollout: cannot write %s: %s\n", fs->stacks_path, strerror(e));
            return 0;
        }
        fs->stacks_open = 1;
    }
    if (!fs->video_path)
        return 1;
    fs->view = malloc((size_t)TQ_VIEW_W * TQ_VIEW_H * 3);
    if (!fs->view) {
        fprintf(stderr, "tinyq rollout: out of memory\n");
        return 0;
    }
    tq_video_config vc = tq_video_default_config(TQ_VIEW_W, TQ_VIEW_H);
    char err[1024];
    tq_status st = tq_video_open(&fs->video, fs->video_path, &vc, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq rollout: %s\n", err[0] ? err : tq_status_str(st));
        return 0;
    }
    if (strcmp(tq_video_path(fs->video), fs->video_path) != 0)
        fprintf(stderr, "tinyq rollout: ffmpeg not found, writing an animated GIF: %s\n",
                tq_video_path(fs->video));
    return 1;
}

/* failed: the rollout stopped on an error, so the video is incomplete: discarded (an earlier
 * file at its path is kept), not reported as written. */
static int frames_close(frame_sinks *fs, int failed)
{
    int ok = 1;
    if (fs->stacks_open) {
        const char *step = NULL;
        int e = tq_outfile_close(&fs->stacks, fs->stacks_path, !failed, 1, &step);
        if (e != 0 && !failed) {
            fprintf(stderr, "tinyq rollout: %s %s: %s\n", step ? step : "writing",
                    fs->stacks_path, strerror(e));
            ok = 0;
        } else if (failed) {
            fprintf(stderr, "tinyq rollout: incomplete stacks not written: %s\n",
                    fs->stacks_path);
        }
        fs->stacks_open = 0;
    }
    if (fs->video) {
        char err[4096];
        long n = tq_video_frames(fs->video);
        char path[1024];
        snprintf(path, sizeof path, "%s", tq_video_path(fs->video));
        if (failed) {
            tq_video_discard(fs->video);
            fprintf(stderr, "tinyq rollout: incomplete video not written: %s\n", path);
        } else if (tq_video_close(fs->video, err, sizeof err) != TQ_OK) {
            fprintf(stderr, "tinyq rollout: %s\n", err);
            ok = 0;
        } else {
            fprintf(stderr, "tinyq rollout: wrote %s (%ld frames)\n", path, n);
        }
        fs->video = NULL;
    }
    free(fs->view);
    fs->view = NULL;
    return ok;
}

static int frames_emit(frame_sinks *fs, tq_racing *env, int step)
{
    const uint8_t *obs = tq_racing_obs(env);
    if (fs->stacks_open && !stacks_emit(fs, obs, step))
        return 0;
    if (fs->ppm_dir) {
        char path[4096];
        snprintf(path, sizeof path, "%s/obs_%d.ppm", fs->ppm_dir, step);
        char err[512];
        tq_status st = tq_image_write_ppm_err(path, obs, 96, 96, err, sizeof err);
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq rollout: %s\n", err[0] ? err : tq_status_str(st));
            return 0;
        }
    }
    if (fs->png_dir) {
        char path[4096];
        snprintf(path, sizeof path, "%s/obs_%d.png", fs->png_dir, step);
        char err[4200];
        tq_status st = tq_image_write_png_err(path, obs, 96, 96, err, sizeof err);
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq rollout: %s\n", err[0] ? err : tq_status_str(st));
            return 0;
        }
    }
    if (fs->video) {
        tq_status st = tq_racing_render_view(env, fs->view);
        if (st == TQ_OK)
            st = tq_video_write(fs->video, fs->view);
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq rollout: video: %s\n",
                    tq_video_error(fs->video)[0] ? tq_video_error(fs->video)
                                                 : tq_status_str(st));
            return 0;
        }
    }
    return 1;
}

int tq_cmd_rollout(int argc, char **argv)
{
    static const struct option opts[] = {
        {"seed", required_argument, 0, 's'},   {"actions", required_argument, 0, 'a'},
        {"frames", required_argument, 0, 'f'}, {"continuous", no_argument, 0, 'c'},
        {"fixed-lap-rule", no_argument, 0, 'l'}, {"max-steps", required_argument, 0, 'm'},
        {"box2d24-limit", no_argument, 0, 'n'}, {"renderer", required_argument, 0, 'r'},
        {"png", required_argument, 0, 'p'},    {"video", required_argument, 0, 'v'},
        {"stacks", required_argument, 0, 'k'},
        {"help", no_argument, 0, 'h'},         {0, 0, 0, 0},
    };
    unsigned long long seed = 0;
    int have_seed = 0, c;
    const char *actions_path = NULL;
    frame_sinks fs = {0};
    tq_racing_config cfg = tq_racing_default_config();
    long max_steps = cfg.max_episode_steps;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 's':
            if (!tq_cli_parse_u64("rollout", "--seed", optarg, &seed))
                return 2;
            have_seed = 1;
            break;
        case 'a':
            actions_path = optarg;
            break;
        case 'f':
            fs.ppm_dir = optarg;
            break;
        case 'p':
            fs.png_dir = optarg;
            break;
        case 'v':
            fs.video_path = optarg;
            break;
        case 'k':
            fs.stacks_path = optarg;
            break;
        case 'c':
            cfg.continuous = 1;
            break;
        case 'l':
            cfg.fixed_lap_rule = 1;
            break;
        case 'm':
            if (!tq_cli_parse_long("rollout", "--max-steps", optarg, 0, 100000000L, &max_steps))
                return 2;
            break;
        case 'n':
            cfg.box2d23_limit = 0;
            break;
        case 'r':
            if (strcmp(optarg, "soft") != 0 && strcmp(optarg, "osmesa") != 0) {
                fprintf(stderr, "tinyq rollout: invalid value for --renderer: '%s' (expected "
                                "soft or osmesa)\n", optarg);
                return 2;
            }
            cfg.obs_osmesa = strcmp(optarg, "osmesa") == 0;
            break;
        case 'h':
            rollout_usage(stdout);
            return 0;
        default:
            rollout_usage(stderr);
            return 2;
        }
    }
    if (!tq_cli_args_done("rollout", argc, argv, optind,
                          !have_seed ? "--seed S" : !actions_path ? "--actions FILE" : NULL)) {
        rollout_usage(stderr);
        return 2;
    }
    cfg.max_episode_steps = (int)max_steps;
    cfg.render = frames_wanted(&fs);
    /* with a video being recorded, a closed stdout (`| head`) must not kill the program
     * mid-file: it becomes a write error, the run stops and the video is discarded */
    if (fs.video_path)
        signal(SIGPIPE, SIG_IGN);

    action_list al = {0};
    if (!read_actions(actions_path, cfg.continuous, &al)) {
        free(al.a);
        return 1;
    }
    tq_racing *env = NULL;
    char err[512];
    tq_status st = tq_racing_create(&env, &cfg, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq rollout: creating the environment: %s%s%s\n", tq_status_str(st),
                err[0] ? ": " : "", err);
        free(al.a);
        return 1;
    }
    int rc = 0;
    st = tq_racing_reset(env, seed, 1);
    if (st != TQ_OK) {
        const char *detail = tq_racing_error(env);
        fprintf(stderr, "tinyq rollout: reset: %s%s%s\n", tq_status_str(st),
                detail[0] ? ": " : "", detail);
        rc = 1;
        goto done;
    }
    if (!frames_open(&fs) || !frames_emit(&fs, env, 0)) {
        rc = 1;
        goto done;
    }
    printf("step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated\n");
    for (size_t i = 0; i < al.n; i++) {
        tq_racing_outcome r;
        if (cfg.continuous) {
            st = tq_racing_step_continuous(env, al.a[i], &r);
        } else {
            st = tq_racing_step_discrete(env, (int)al.a[i][0], &r);
        }
        if (st != TQ_OK) {
            /* the actions were validated on reading: this is the simulator or its renderer */
            const char *detail = tq_racing_error(env);
            fprintf(stderr, "tinyq rollout: step %zu (%s line %zu): %s%s%s\n", i + 1,
                    actions_path, i + 1, tq_status_str(st), detail[0] ? ": " : "", detail);
            rc = 1;
            goto done;
        }
        tq_racing_hull h;
        tq_racing_hull_state(env, &h);
        printf("%zu,", i + 1);
        if (cfg.continuous) {
            for (int k = 0; k < 3; k++) {
                put_double(al.a[i][k]);
                putchar(k < 2 ? ' ' : ',');
            }
        } else {
            printf("%d,", (int)al.a[i][0]);
        }
        const double v[6] = {h.x, h.y, h.angle, h.vx, h.vy, r.reward};
        for (int k = 0; k < 6; k++) {
            put_double(v[k]);
            putchar(',');
        }
        printf("%zu,%d,%d\n", tq_racing_tiles_visited(env), r.terminated, r.truncated);
        if (ferror(stdout) || !frames_emit(&fs, env, (int)(i + 1))) {
            rc = 1; /* a stdout error is reported below */
            goto done;
        }
        if (r.terminated || r.truncated)
            break;
    }
done:
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "tinyq rollout: writing the trajectory to stdout: %s\n",
                strerror(errno));
        rc = 1;
    }
    if (!frames_close(&fs, rc != 0))
        rc = 1;
    tq_racing_destroy(env);
    free(al.a);
    return rc;
}
