/* tinyq program — `tinyq bench <what>`: benchmarks print "name value" lines. */
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"

typedef struct bench_entry {
    const char *name;
    tq_cmd_fn run;
    const char *summary;
} bench_entry;

static const bench_entry benches[] = {
    /* BENCH-TABLE: one line per benchmark */
    {"env", tq_bench_env, "CarRacing steps/s, random actions (--no-render: physics only)"},
    {"render", tq_bench_render, "ms per observation (software, OSMesa) and per 600x400 view"},
    {"nn", tq_bench_nn, "float32 network: DQN train step (batch 32) and batch-1 forward"},
    {"fx", tq_bench_fx, "fixed-point network: error against float32 per layer and phase; speed"},
    {"train", tq_bench_train, "DQN training on CarRacing at the paper's settings (steps/s)"},
    {0, 0, 0},
};

static void bench_usage(FILE *f)
{
    fprintf(f, "usage: tinyq bench <what> [options]\n\nbenchmarks:\n");
    for (const bench_entry *b = benches; b->name; b++)
        fprintf(f, "  %-6s %s\n", b->name, b->summary);
}

int tq_cmd_bench(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "tinyq bench: missing the benchmark to run\n");
        bench_usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        bench_usage(stdout);
        return 0;
    }
    static char prog[TQ_CLI_PROG_MAX];
    for (const bench_entry *b = benches; b->name; b++)
        if (strcmp(argv[1], b->name) == 0) {
            snprintf(prog, sizeof prog, "tinyq bench %s", b->name);
            argv[1] = prog; /* for getopt's messages */
            return b->run(argc - 1, argv + 1);
        }
    fprintf(stderr, "tinyq bench: unknown benchmark '%s'\n", argv[1]);
    bench_usage(stderr);
    return 2;
}
