/* tinyq program — `tinyq bench <what>`: benchmarks print "name value" lines. */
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
        bench_usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        bench_usage(stdout);
        return 0;
    }
    for (const bench_entry *b = benches; b->name; b++)
        if (strcmp(argv[1], b->name) == 0)
            return b->run(argc - 1, argv + 1);
    fprintf(stderr, "tinyq bench: unknown benchmark '%s'\n", argv[1]);
    bench_usage(stderr);
    return 2;
}
