/* tinyq program — `tinyq bench train [--steps N]`: the whole training loop at the paper's
 * settings (tq_dqn_default_config: action repeat 1, one gradient step per environment step,
 * batch 32, replay 100,000; --double_dqn 1 its learn step with double DQN) on CarRacing with
 * the software observation renderer. After the first 64 agent steps (the first full batch,
 * warm-up), N agent steps are timed; prints env_steps_per_s and grad_steps_per_s, and the wall
 * and process CPU seconds of 1000 environment steps (one full-length episode; compare
 * tools/bench/peer_train.py, the paper's program). */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli.h"
#include "cmds.h"
#include "threads.h"
#include "tinyq/dqn.h"
#include "tinyq/sim/racing.h"

/* CPU time of the whole process (all its threads) */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: tinyq bench train [--steps N] [--kernels ref|fast] [--threads T]\n"
               "                         [--double_dqn 0|1]\n\n"
               "Times N agent steps (default 200) of DQN training on CarRacing at the paper's\n"
               "settings after 64 warm-up steps; prints env_steps_per_s, grad_steps_per_s and\n"
               "the wall and CPU seconds of 1000 environment steps (s_per_1000_steps,\n"
               "cpu_s_per_1000_steps; compare tools/bench/peer_train.py).\n"
               "  --kernels K     ref: portable reference kernels; fast (default): FMA kernels\n"
               "  --threads T     tasks for the fast kernels, 1..%d (default 1)\n"
               "  --double_dqn D  1: the learn step of double DQN (three forwards; default 0,\n"
               "                  the paper's)\n", TQ_MAX_THREADS);
}

int tq_bench_train(int argc, char **argv)
{
    static const struct option opts[] = {
        {"steps", required_argument, 0, 's'}, {"kernels", required_argument, 0, 'k'},
        {"threads", required_argument, 0, 't'}, {"double_dqn", required_argument, 0, 'd'},
        {"help", no_argument, 0, 'h'}, {0, 0, 0, 0}};
    long steps = 200, threads = 1, double_dqn = 0;
    int c, kernels = TQ_KERNELS_FAST;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        if (c == 's') {
            if (!tq_cli_parse_long("bench train", "--steps", optarg, 1, 100000000L, &steps))
                return 2;
        } else if (c == 'k') {
            if (!tq_cli_parse_kernels("bench train", optarg, &kernels))
                return 2;
        } else if (c == 't') {
            if (!tq_cli_parse_long("bench train", "--threads", optarg, 1, TQ_MAX_THREADS, &threads))
                return 2;
        } else if (c == 'd') {
            if (!tq_cli_parse_long("bench train", "--double_dqn", optarg, 0, 1, &double_dqn))
                return 2;
        } else if (c == 'h') {
            usage(stdout);
            return 0;
        } else {
            usage(stderr);
            return 2;
        }
    }
    if (optind != argc) {
        fprintf(stderr, "tinyq bench train: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    tq_pool *pool;
    tq_exec ex;
    if (!tq_exec_make(&ex, &pool, "bench train", kernels, threads))
        return 2;
    tq_dqn_config cfg = tq_dqn_default_config();
    cfg.double_dqn = (int)double_dqn;
    size_t bytes = tq_dqn_mem_size(&cfg);
    void *mem = malloc(bytes);
    tq_dqn a;
    if (!mem || tq_dqn_init(&a, mem, bytes, &cfg, 1) != TQ_OK) {
        free(mem);
        tq_pool_destroy(pool);
        return tq_cli_fail("bench train", "allocation", TQ_ERR_NOMEM);
    }
    tq_racing *env = NULL;
    char err[512];
    tq_racing_config rc = tq_racing_default_config();
    tq_status st = tq_racing_create(&env, &rc, err, sizeof err);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq bench train: creating the environment: %s\n", err);
        free(mem);
        tq_pool_destroy(pool);
        return 1;
    }
    tq_dqn_set_exec(&a, &ex);
    tq_env e;
    tq_racing_as_env(env, &e);
    uint64_t episode = 0, env0 = 0, grad0 = 0;
    double t0 = 0, c0 = 0;
    const long warm = 64;
    for (long i = 0; i < warm + steps && st == TQ_OK; i++) {
        if (i == warm) {
            t0 = tq_cli_now_s();
            c0 = cpu_s();
            env0 = a.env_steps;
            grad0 = a.grad_steps;
        }
        if (!a.in_episode && (st = tq_dqn_episode_begin(&a, &e, episode++, 1)) != TQ_OK)
            break;
        tq_dqn_step_info info;
        st = tq_dqn_episode_step(&info, &a, &e);
    }
    const double dt = tq_cli_now_s() - t0, dc = cpu_s() - c0;
    if (st != TQ_OK) {
        tq_racing_destroy(env);
        free(mem);
        tq_pool_destroy(pool);
        return tq_cli_fail("bench train", "training step", st);
    }
    printf("kernels %s\nisa %s\nthreads %ld\n", kernels == TQ_KERNELS_FAST ? "fast" : "ref",
           tq_exec_isa_name(ex.isa), threads);
    printf("double_dqn %d\nagent_steps %ld\n", a.cfg.double_dqn, steps); /* what was timed */
    printf("env_steps_per_s %.1f\n", (double)(a.env_steps - env0) / dt);
    printf("grad_steps_per_s %.1f\n", (double)(a.grad_steps - grad0) / dt);
    printf("s_per_1000_steps %.3f\n", 1000.0 * dt / (double)(a.env_steps - env0));
    printf("cpu_s_per_1000_steps %.3f\n", 1000.0 * dc / (double)(a.env_steps - env0));
    tq_racing_destroy(env);
    free(mem);
    tq_pool_destroy(pool);
    return 0;
}
