/* tinyq program — `tinyq learn`: fixed-point DQN learn steps on recorded transitions, the host
 * twin of the training firmware (tools/mcu/train.c; the run is tools/mcu/learn.h), and the
 * writer of that firmware's data header. */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "learn_data.h"
#include "model.h"

static void learn_usage(FILE *f)
{
    fprintf(f,
            "usage: tinyq learn --model FILE --stacks STACKS --trajectory CSV [--steps K]\n"
            "                   [--batch B] [--sync S] [--seed N] [--header OUT.h]\n\n"
            "Runs K DQN learn steps of the paper's network in fixed point (tq_net_learn_fx:\n"
            "target forward on s', TD target, online forward and backward, gradient clipping,\n"
            "Adam; the target network synced every S steps) on recorded transitions, exactly as\n"
            "the Cortex-M4 training firmware (build/mcu/train-m4.elf) does, and prints the same\n"
            "lines: 'step K loss Q E grad_norm G E' per step, then 'hash params H target H\n"
            "adam_m H adam_r H' (FNV-1a 32 of the int16/int32 blocks and their exponents) and\n"
            "'value TENSOR first Q last Q exp E' per tensor. make mcu-check compares them.\n"
            "  --model FILE       float32 safetensors, converted to fx (14-bit parameters)\n"
            "  --stacks STACKS    observation stacks of tinyq rollout --stacks (N+1 stacks:\n"
            "                     the reset and one per step)\n"
            "  --trajectory CSV   the same rollout's CSV (N steps): action, reward, terminated\n"
            "                     (done) of transition t = stack t-1 -> stack t; a slice of\n"
            "                     consecutive steps s..s+N-1 goes with the stacks of s-1..s+N-1\n"
            "  --steps K          learn steps, 1..1000 (default 3)\n"
            "  --batch B          transitions per step, drawn with replacement, 1..32\n"
            "                     (default 4)\n"
            "  --sync S           target sync after every S steps, 1..1000 (default 2)\n"
            "  --seed N           the run's PCG32 (sampling, stochastic rounding; default 1)\n"
            "  --header OUT.h     instead of running, write the firmware's train_data.h\n"
            "                     (actions, rewards, done flags, the fx model, K, B, S, N); the\n"
            "                     frames go in with tinyq export --stacks STACKS --out FILE\n");
}

int tq_cmd_learn(int argc, char **argv)
{
    static const struct option opts[] = {
        {"model", required_argument, 0, 'm'},  {"stacks", required_argument, 0, 'x'},
        {"trajectory", required_argument, 0, 't'}, {"steps", required_argument, 0, 'k'},
        {"batch", required_argument, 0, 'b'},  {"sync", required_argument, 0, 's'},
        {"seed", required_argument, 0, 'S'},   {"header", required_argument, 0, 'o'},
        {"help", no_argument, 0, 'h'},         {0, 0, 0, 0},
    };
    const char *model = NULL, *stacks = NULL, *traj = NULL, *header = NULL;
    tq_mcu_learn_setup su = {3, 4, 2, 1};
    long v;
    unsigned long long u;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'm':
            model = optarg;
            break;
        case 'x':
            stacks = optarg;
            break;
        case 't':
            traj = optarg;
            break;
        case 'o':
            header = optarg;
            break;
        case 'k':
            if (!tq_cli_parse_long("learn", "--steps", optarg, 1, 1000, &v))
                return 2;
            su.steps = (int)v;
            break;
        case 'b':
            if (!tq_cli_parse_long("learn", "--batch", optarg, 1, TQ_MAX_BATCH, &v))
                return 2;
            su.batch = (int)v;
            break;
        case 's':
            if (!tq_cli_parse_long("learn", "--sync", optarg, 1, 1000, &v))
                return 2;
            su.sync = (int)v;
            break;
        case 'S':
            if (!tq_cli_parse_u64("learn", "--seed", optarg, &u))
                return 2;
            su.seed = u;
            break;
        case 'h':
            learn_usage(stdout);
            return 0;
        default:
            learn_usage(stderr);
            return 2;
        }
    }
    if (!tq_cli_args_done("learn", argc, argv, optind,
                          !model    ? "--model FILE"
                          : !stacks ? "--stacks STACKS"
                          : !traj   ? "--trajectory CSV"
                                    : NULL)) {
        learn_usage(stderr);
        return 2;
    }
    tqm_model m;
    if (tqm_load("learn", &m, model, 0, NULL) != 0)
        return 1;
    if (!m.has_f32) {
        fprintf(stderr, "tinyq learn: %s is an int8 network: give a float32 model\n", model);
        tqm_free(&m);
        return 1;
    }
    float *x = NULL;
    size_t n = 0;
    tql_data d;
    int rc = tqm_read_stacks("learn", &x, &n, stacks);
    if (!rc)
        rc = tql_prepare("learn", &d, m.params, x, n, stacks, traj);
    free(x);
    tqm_free(&m);
    if (rc)
        return 1;
    if (header)
        rc = tql_write_header("learn", header, &d, &su, model);
    else
        rc = tql_run_host("learn", &d, &su);
    tql_free(&d);
    return rc;
}
