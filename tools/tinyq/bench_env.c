/* tinyq program — `tinyq bench env`: CarRacing steps per second with random discrete actions.
 * Full step: car update, Box2D step, rules, and (unless --no-render) the 96x96 observation.
 * Episodes that end are reset; reset time is measured apart. --envs E environments are stepped
 * in turn on each of --threads T threads (pthreads, each with its own environments): the
 * scaling of the simulator with the number of environments and threads. */
#include <getopt.h>
#include <pthread.h>
#include <stdlib.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/rng.h"
#include "tinyq/sim/racing.h"

static void bench_env_usage(FILE *f)
{
    fprintf(f, "usage: tinyq bench env [--steps N] [--seed S] [--no-render] [--envs E]\n"
               "                       [--threads T]\n\n"
               "Prints env_render (1 = observation rendered each step), env_steps,\n"
               "env_steps_per_s (steps only, all threads together), env_resets and\n"
               "env_resets_per_s, env_cpu_s (process CPU time of the whole run).\n"
               "  --steps N     agent steps to time per environment (default 20000)\n"
               "  --seed S      track seed of the first episode and action seed (default 0)\n"
               "  --no-render   physics and rules only, no observation\n"
               "  --envs E      environments stepped in turn on each thread, 1..64 (default 1)\n"
               "  --threads T   threads, each with E environments of its own, 1..16 (default 1)\n");
}

#define MAX_ENVS 64
#define MAX_THREADS 16

/* one thread's environments and results */
typedef struct env_worker {
    const tq_racing_config *cfg;
    unsigned long long steps, seed, resets;
    int envs, failed_reset;
    tq_status st;
    double t_step, t_reset;
    char err[512];
    pthread_t tid;
} env_worker;

static void *env_work(void *arg)
{
    env_worker *w = arg;
    tq_racing *env[MAX_ENVS];
    int need_reset[MAX_ENVS];
    int made = 0;
    w->st = TQ_OK;
    for (; made < w->envs; made++) {
        w->st = tq_racing_create(&env[made], w->cfg, w->err, sizeof w->err);
        if (w->st != TQ_OK)
            break;
        need_reset[made] = 1;
    }
    tq_rng rng;
    tq_rng_seed(&rng, w->seed, 17);
    for (unsigned long long i = 0; i < w->steps && w->st == TQ_OK; i++)
        for (int e = 0; e < w->envs && w->st == TQ_OK; e++) {
            if (need_reset[e]) {
                double t0 = tq_cli_now_s();
                /* each environment its own track: seed, seed + 1, ... at its first reset */
                const int first = w->resets < (unsigned long long)w->envs;
                w->st = tq_racing_reset(env[e], w->seed + (unsigned long long)e, first);
                w->t_reset += tq_cli_now_s() - t0;
                if (w->st != TQ_OK) {
                    w->failed_reset = 1;
                    break;
                }
                w->resets++;
                need_reset[e] = 0;
            }
            int a = (int)tq_rng_below(&rng, TQ_RACING_N_ACTIONS);
            tq_racing_outcome r;
            double t0 = tq_cli_now_s();
            w->st = tq_racing_step_discrete(env[e], a, &r);
            w->t_step += tq_cli_now_s() - t0;
            need_reset[e] = r.terminated || r.truncated;
        }
    for (int e = 0; e < made; e++)
        tq_racing_destroy(env[e]);
    return NULL;
}

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int tq_bench_env(int argc, char **argv)
{
    static const struct option opts[] = {
        {"steps", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 's'},
        {"no-render", no_argument, 0, 'r'},
        {"envs", required_argument, 0, 'e'},
        {"threads", required_argument, 0, 't'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    unsigned long long steps = 20000, seed = 0;
    long envs = 1, threads = 1;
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
        case 'e':
            if (!tq_cli_parse_long("bench env", "--envs", optarg, 1, MAX_ENVS, &envs))
                return 2;
            break;
        case 't':
            if (!tq_cli_parse_long("bench env", "--threads", optarg, 1, MAX_THREADS, &threads))
                return 2;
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
    env_worker *w = calloc((size_t)threads, sizeof *w);
    if (!w)
        return tq_cli_fail("bench env", "allocation", TQ_ERR_NOMEM);
    const double c0 = cpu_s();
    int started = 0;
    for (long t = 0; t < threads; t++) {
        w[t].cfg = &cfg, w[t].steps = steps, w[t].envs = (int)envs;
        w[t].seed = seed + (unsigned long long)t * (unsigned long long)envs;
        if (t > 0 && pthread_create(&w[t].tid, NULL, env_work, &w[t]) != 0)
            break;
        started++;
    }
    if (started < threads) {
        for (int t = 1; t < started; t++)
            pthread_join(w[t].tid, NULL);
        free(w);
        fprintf(stderr, "tinyq bench env: cannot start %ld threads\n", threads);
        return 1;
    }
    env_work(&w[0]); /* thread 0 is this one */
    for (long t = 1; t < threads; t++)
        pthread_join(w[t].tid, NULL);
    const double cpu = cpu_s() - c0;
    double rate = 0.0, reset_rate = 0.0;
    unsigned long long resets = 0;
    for (long t = 0; t < threads; t++) {
        if (w[t].st != TQ_OK) {
            tq_status st = w[t].st;
            if (w[t].err[0]) {
                fprintf(stderr, "tinyq bench env: creating the environment: %s: %s\n",
                        tq_status_str(st), w[t].err);
                free(w);
                return 1;
            }
            const int failed_reset = w[t].failed_reset;
            free(w);
            return tq_cli_fail("bench env", failed_reset ? "resetting" : "stepping", st);
        }
        /* steps per second of each thread's stepping time, summed over the threads */
        rate += (double)(steps * (unsigned long long)envs) / w[t].t_step;
        reset_rate += (double)w[t].resets / w[t].t_reset;
        resets += w[t].resets;
    }
    free(w);
    steps *= (unsigned long long)envs * (unsigned long long)threads;
    printf("env_render %d\n", cfg.render);
    printf("env_steps %llu\n", steps);
    printf("env_envs %ld\n", envs);
    printf("env_threads %ld\n", threads);
    printf("env_steps_per_s %.1f\n", rate);
    printf("env_resets %llu\n", resets);
    printf("env_resets_per_s %.1f\n", reset_rate);
    printf("env_cpu_s %.3f\n", cpu);
    return 0;
}
