/* tinyq program — dispatch to subcommands. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli.h"
#include "tinyq/exec.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: tinyq <command> [options]   (tinyq <command> --help for each)\n\ncommands:\n");
    /* alphabetical whatever the table's order: each round prints the next name after prev */
    const char *prev = "";
    for (;;) {
        const tq_cmd *next = NULL;
        for (const tq_cmd *c = tq_cmds; c->name; c++)
            if (strcmp(c->name, prev) > 0 && (!next || strcmp(c->name, next->name) < 0))
                next = c;
        if (!next)
            break;
        fprintf(f, "  %-10s %s\n", next->name, next->summary);
        prev = next->name;
    }
}

int tq_cli_args_done(const char *cmd, int argc, char **argv, int first, const char *missing)
{
    if (first < argc)
        fprintf(stderr, "tinyq %s: unexpected argument '%s'\n", cmd, argv[first]);
    else if (missing)
        fprintf(stderr, "tinyq %s: missing %s\n", cmd, missing);
    else
        return 1;
    return 0;
}

int tq_cli_fail(const char *cmd, const char *what, tq_status st)
{
    fprintf(stderr, "tinyq %s: %s: %s\n", cmd, what, tq_status_str(st));
    return 1;
}

int tq_cli_parse_u64(const char *cmd, const char *opt, const char *text, unsigned long long *out)
{
    char *end = NULL;
    errno = 0;
    /* strtoull would skip leading spaces and negate a '-' after them (" -1" -> 2^64 - 1) */
    if (text == NULL || *text < '0' || *text > '9')
        goto bad;
    unsigned long long v = strtoull(text, &end, 10);
    if (errno != 0 || *end != '\0')
        goto bad;
    *out = v;
    return 1;
bad:
    fprintf(stderr, "tinyq %s: invalid value for %s: '%s' (expected a non-negative integer)\n",
            cmd, opt, text ? text : "");
    return 0;
}

int tq_cli_parse_kernels(const char *cmd, const char *text, int *out)
{
    if (strcmp(text, "ref") == 0)
        *out = TQ_KERNELS_REF;
    else if (strcmp(text, "fast") == 0)
        *out = TQ_KERNELS_FAST;
    else {
        fprintf(stderr, "tinyq %s: invalid value for --kernels: '%s' (ref or fast)\n", cmd, text);
        return 0;
    }
    return 1;
}

int tq_cli_parse_long(const char *cmd, const char *opt, const char *text, long min, long max,
                      long *out)
{
    char *end = NULL;
    errno = 0;
    long v = text ? strtol(text, &end, 10) : 0;
    if (text == NULL || *text == '\0' || isspace((unsigned char)*text) || errno != 0 ||
        *end != '\0' || v < min || v > max) {
        fprintf(stderr, "tinyq %s: invalid value for %s: '%s' (expected an integer in %ld..%ld)\n",
                cmd, opt, text ? text : "", min, max);
        return 0;
    }
    *out = v;
    return 1;
}

int tq_cli_parse_double(const char *cmd, const char *opt, const char *text, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = text ? strtod(text, &end) : 0.0;
    if (text == NULL || *text == '\0' || isspace((unsigned char)*text) || errno != 0 ||
        *end != '\0' || !isfinite(v)) {
        fprintf(stderr, "tinyq %s: invalid value for %s: '%s' (expected a finite number)\n",
                cmd, opt, text ? text : "");
        return 0;
    }
    *out = v;
    return 1;
}

double tq_cli_now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    /* Over a file-size limit (ulimit -f) a write fails with EFBIG and the command reports it
     * naming the file; by default SIGXFSZ would kill the process without a word. */
    signal(SIGXFSZ, SIG_IGN);
    if (argc < 2) {
        fprintf(stderr, "tinyq: missing the command\n");
        usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 ||
        strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return 0;
    }
    static char prog[TQ_CLI_PROG_MAX];
    for (const tq_cmd *c = tq_cmds; c->name; c++)
        if (strcmp(argv[1], c->name) == 0) {
            snprintf(prog, sizeof prog, "tinyq %s", c->name);
            argv[1] = prog; /* getopt names the program this way in its messages */
            return c->run(argc - 1, argv + 1);
        }
    fprintf(stderr, "tinyq: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
