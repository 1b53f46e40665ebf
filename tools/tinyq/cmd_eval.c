/* tinyq program — `tinyq eval --model FILE --episodes N --seed S [--video FILE]
 * [--renderer soft|osmesa] [--max-steps N] [--actions FILE] [--stacks FILE]`: the greedy
 * policy of a model (dqn.h's
 * tq_dqn_greedy_stack; float32 or fx models), episode i (0..N-1) on the track of seed S + i, full episodes (no early
 * end) with the model's own action repeat (its metadata; 1 without). Prints per episode
 *   episode I seed S score V tiles T steps K
 * and last
 *   episodes N score_mean V score_std V tiles_mean V steps_mean V
 * (score_std is the population standard deviation; steps count environment frames).
 * --actions FILE keeps the first episode's frame-level actions (one a line), so the same drive
 * can be replayed with `tinyq rollout --actions` or in Gymnasium. --stacks FILE keeps every
 * stack the policy acts on (int8 calibration and agreement on the agent's own driving). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "evalrun.h"
#include "tinyq/sim/outfile.h"
#include "tinyq/sim/render.h"

#define CMD "eval"

static void eval_usage(FILE *f)
{
    fprintf(f, "usage: tinyq eval --model FILE --episodes N --seed S [--video FILE]\n"
               "                  [--renderer soft|osmesa] [--max-steps N] [--actions FILE]\n"
               "                  [--stacks FILE]\n\n"
               "Runs the model's greedy policy for N full episodes, episode i (0..N-1) on the\n"
               "track of seed S+i, with the action repeat of the model's metadata (1 without),\n"
               "and prints 'episode I seed S score V tiles T steps K' per episode, then\n"
               "'episodes N score_mean V score_std V tiles_mean V steps_mean V'.\n"
               "  --actions FILE   write the first episode's action of every frame, one a line\n"
               "                   (the input of tinyq rollout --actions)\n"
               "  --video FILE     record the 600x400 view of all episodes (MP4, or GIF)\n"
               "  --renderer R     observation renderer: soft (default) or osmesa\n"
               "  --max-steps N    frames before truncation, 1..100000000 (default 1000, Gymnasium's)\n"
               "  --stacks FILE    write every observation stack the policy acts on (one per\n"
               "                   decision, all episodes in order): raw little-endian float32\n"
               "                   (N,4,84,84), gray/255, oldest frame first, the input of\n"
               "                   tinyq infer and of int8 calibration; written whole or not at all\n");
}

/* Opens an output file's temporary (*is_open = 1); 1 with a message if that fails or if
 * e_before, an error met getting ready for the file (ENOMEM for its buffer), is not 0. */
static int out_open(tq_outfile *o, const char *path, int e_before, int *is_open)
{
    int e = e_before ? e_before : tq_outfile_open(o, path);
    if (e != 0) {
        fprintf(stderr, "tinyq " CMD ": cannot write %s: %s\n", path, strerror(e));
        return 1;
    }
    *is_open = 1;
    return 0;
}

/* Finishes an output file (kept if !failed, else removed); 1 with a message if that fails. */
static int out_close(tq_outfile *o, const char *path, int failed, int durable)
{
    const char *step = NULL;
    int e = tq_outfile_close(o, path, !failed, durable, &step);
    if (e != 0 && !failed) {
        fprintf(stderr, "tinyq " CMD ": %s %s: %s\n", step ? step : "writing", path, strerror(e));
        return 1;
    }
    return 0;
}

int tq_cmd_eval(int argc, char **argv)
{
    static const struct option opts[] = {
        {"model", required_argument, 0, 'm'},     {"episodes", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 's'},      {"video", required_argument, 0, 'v'},
        {"renderer", required_argument, 0, 'r'},  {"max-steps", required_argument, 0, 'x'},
        {"actions", required_argument, 0, 'a'},   {"stacks", required_argument, 0, 'k'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    const char *model = NULL, *video_path = NULL, *actions_path = NULL, *stacks_path = NULL;
    long episodes = -1, max_steps = 1000;
    unsigned long long seed = 0;
    int have_seed = 0, gl = 0, c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'm': model = optarg; break;
        case 'v': video_path = optarg; break;
        case 'a': actions_path = optarg; break;
        case 'k': stacks_path = optarg; break;
        case 'n':
            if (!tq_cli_parse_long(CMD, "--episodes", optarg, 1, 1000000, &episodes))
                return 2;
            break;
        case 's':
            if (!tq_cli_parse_u64(CMD, "--seed", optarg, &seed))
                return 2;
            have_seed = 1;
            break;
        case 'x':
            if (strcmp(optarg, "0") == 0) { /* a car that stops would never end its episode */
                fprintf(stderr, "tinyq " CMD ": --max-steps 0 (no limit) is refused: a greedy "
                                "policy that stops the car never ends its episode; give "
                                "1..100000000 frames\n");
                return 2;
            }
            if (!tq_cli_parse_long(CMD, "--max-steps", optarg, 1, 100000000L, &max_steps))
                return 2;
            break;
        case 'r':
            if (strcmp(optarg, "soft") == 0)
                gl = 0;
            else if (strcmp(optarg, "osmesa") == 0)
                gl = 1;
            else {
                fprintf(stderr, "tinyq " CMD ": invalid value for --renderer: '%s' (expected "
                                "soft or osmesa)\n", optarg);
                return 2;
            }
            break;
        case 'h': eval_usage(stdout); return 0;
        default: eval_usage(stderr); return 2;
        }
    }
    if (optind != argc) {
        fprintf(stderr, "tinyq " CMD ": unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    if (!model || episodes < 1 || !have_seed) {
        fprintf(stderr, "tinyq " CMD ": --model FILE, --episodes N and --seed S are required\n");
        eval_usage(stderr);
        return 2;
    }
    /* a minimal agent: only its batch-1 forward is used; its numeric format is the model's
     * (an fx model runs tq_net_infer_fx, dqn_fx.h) */
    tq_eval_agent agent;
    if (tq_eval_agent_new(&agent, CMD))
        return 1;
    if (tq_eval_agent_load(&agent, CMD, model)) {
        tq_eval_agent_free(&agent);
        return 1;
    }
    tq_racing *env = tq_eval_env_new(CMD, max_steps, gl);
    if (!env) {
        tq_eval_agent_free(&agent);
        return 1;
    }
    char err[4400];
    tq_status st;
    tq_video *video = NULL;
    uint8_t *view = NULL;
    int rcode = 0, actions_open = 0, stacks_open = 0;
    tq_outfile actions, stacks;
    float *xs = NULL; /* (TQ_NET_IN_SIZE) the stack as the network input, for --stacks */
    if (actions_path && out_open(&actions, actions_path, 0, &actions_open)) {
        rcode = 1;
        goto done;
    }
    if (stacks_path) {
        xs = malloc((size_t)TQ_NET_IN_SIZE * sizeof *xs);
        if (out_open(&stacks, stacks_path, xs ? 0 : ENOMEM, &stacks_open)) {
            rcode = 1;
            goto done;
        }
    }
    if (video_path) {
        signal(SIGPIPE, SIG_IGN);
        view = malloc((size_t)TQ_VIEW_W * TQ_VIEW_H * 3);
        tq_video_config vc = tq_video_default_config(TQ_VIEW_W, TQ_VIEW_H);
        st = view ? tq_video_open(&video, video_path, &vc, err, sizeof err) : TQ_ERR_NOMEM;
        if (st != TQ_OK) {
            fprintf(stderr, "tinyq " CMD ": %s\n", err[0] ? err : tq_status_str(st));
            rcode = 1;
            goto done;
        }
    }
    double sum = 0, sum2 = 0, tiles_sum = 0, steps_sum = 0;
    for (long i = 0; i < episodes; i++) {
        unsigned long long s = seed + (unsigned long long)i;
        tq_eval_out out = {actions_open && i == 0 ? actions.f : NULL,
                           stacks_open ? stacks.f : NULL, stacks_path, xs, video, view};
        double score;
        size_t tiles;
        long steps;
        if (tq_eval_episode(&agent, env, CMD, i, s, &out, &score, &tiles, &steps)) {
            rcode = 1;
            goto done;
        }
        printf("episode %ld seed %llu score %.4f tiles %zu steps %ld\n", i, s, score, tiles,
               steps);
        fflush(stdout);
        sum += score;
        sum2 += score * score;
        tiles_sum += (double)tiles;
        steps_sum += (double)steps;
    }
    double n = (double)episodes, mean = sum / n, var = sum2 / n - mean * mean;
    printf("episodes %ld score_mean %.4f score_std %.4f tiles_mean %.2f steps_mean %.1f\n",
           episodes, mean, sqrt(var > 0 ? var : 0), tiles_sum / n, steps_sum / n);
done:
    if (stacks_open) {
        if (rcode)
            fprintf(stderr, "tinyq " CMD ": incomplete stacks not written: %s\n", stacks_path);
        rcode |= out_close(&stacks, stacks_path, rcode, 1);
    }
    free(xs);
    if (actions_open)
        rcode |= out_close(&actions, actions_path, rcode, 0);
    if (video) {
        if (rcode) {
            tq_video_discard(video);
        } else if (tq_video_close(video, err, sizeof err) != TQ_OK) {
            fprintf(stderr, "tinyq " CMD ": %s\n", err);
            rcode = 1;
        }
    }
    free(view);
    tq_racing_destroy(env);
    tq_eval_agent_free(&agent);
    if (fflush(stdout) != 0)
        rcode = 1;
    return rcode;
}
