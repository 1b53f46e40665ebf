/* tinyq program — `tinyq bench env`: CarRacing steps per second with random discrete actions
 * on one thread. Full step: car update, Box2D step, rules, and (unless --no-render) the
 * 96x96 observation. Episodes that end are reset; reset time is measured apart. */
#include <getopt.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/rng.h"
#include "tinyq/sim/racing.h"

static void bench_env_usage(FILE *f)
{
    fprintf(f, "usage: tinyq bench env [--steps N] [--seed S] [--no-render]\n\n"
               "Prints env_render (1 = observation rendered each step), env_steps,\n"
               "env_steps_per_s (steps only), env_resets and env_resets_per_s.\n"
               "  --steps N     agent steps to time (default 20000)\n"
               "  --seed S      track seed of the first episode and action seed (default 0)\n"
               "  --no-render   physics and rules only, no observation\n");
}

int tq_bench_env(int argc, char **argv)
{
    static const struct option opts[] = {
        {"steps", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 's'},
        {"no-render", no_argument, 0, 'r'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    unsigned long long steps = 20000, seed = 0;
    int c;
    tq_racing_config cfg = tq_racing_default_config();
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'n':
            if (!tq_cli_parse_u64("bench env", "--steps", optarg, &steps))
                return 2;
            break;
        case 's':
            if (!tq_cli_parse_u64("bench env", "--seed", optarg, &seed))
                return 2;
            break;
        case 'r':
            cfg.render = 0;
            break;
        case 'h':
            bench_env_usage(stdout);
            return 0;
        default:
            bench_env_usage(stderr);
            return 2;
        }
    }
    if (steps == 0) {
        fprintf(stderr, "tinyq bench env: invalid value for --steps: '0' (expected at least 1)\n");
        return 2;
    }
    if (!tq_cli_args_done("bench env", argc, argv, optind, NULL)) {
        bench_env_usage(stderr);
        return 2;
    }
    tq_racing *env = NULL;
    char err[512];
    tq_status st = tq_racing_create(&env, &cfg, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq bench env: creating the environment: %s%s%s\n",
                tq_status_str(st), err[0] ? ": " : "", err);
        return 1;
    }
    tq_rng rng;
    tq_rng_seed(&rng, seed, 17);
    double t_reset = 0.0, t_step = 0.0;
    unsigned long long resets = 0;
    int need_reset = 1;
    for (unsigned long long i = 0; i < steps; i++) {
        if (need_reset) {
            double t0 = tq_cli_now_s();
            st = tq_racing_reset(env, seed, resets == 0);
            t_reset += tq_cli_now_s() - t0;
            if (st != TQ_OK)
                break;
            resets++;
            need_reset = 0;
        }
        int a = (int)tq_rng_below(&rng, TQ_RACING_N_ACTIONS);
        tq_racing_outcome r;
        double t0 = tq_cli_now_s();
        st = tq_racing_step_discrete(env, a, &r);
        t_step += tq_cli_now_s() - t0;
        if (st != TQ_OK)
            break;
        need_reset = r.terminated || r.truncated;
    }
    tq_racing_destroy(env);
    if (st != TQ_OK)
        return tq_cli_fail("bench env", need_reset ? "resetting" : "stepping", st);
    printf("env_render %d\n", cfg.render);
    printf("env_steps %llu\n", steps);
    printf("env_steps_per_s %.1f\n", (double)steps / t_step);
    printf("env_resets %llu\n", resets);
    printf("env_resets_per_s %.1f\n", (double)resets / t_reset);
    return 0;
}
