/* tinyq program — subcommand entry points and small shared helpers. Each subcommand lives in
 * tools/tinyq/cmd_<name>.c and returns the process exit status (0 ok, 1 failure, 2 usage). */
#ifndef TINYQ_CLI_H
#define TINYQ_CLI_H

#include <stdio.h>

#include "tinyq/status.h"

typedef int (*tq_cmd_fn)(int argc, char **argv);

typedef struct tq_cmd {
    const char *name;
    tq_cmd_fn run;
    const char *summary; /* one line for `tinyq --help` */
} tq_cmd;

/* The command table (cmd_table.c). Terminated by a zero entry. */
extern const tq_cmd tq_cmds[];

/* Prints "tinyq <cmd>: <what>: <tq_status_str(st)>" to stderr; returns 1. */
int tq_cli_fail(const char *cmd, const char *what, tq_status st);

/* Strict number parsing for option values: the whole string must be a number in range, with
 * no leading space (and for u64 no sign: the first character is a digit).
 * On failure prints "tinyq <cmd>: invalid value for <opt>: '<text>'" and returns 0. */
int tq_cli_parse_u64(const char *cmd, const char *opt, const char *text, unsigned long long *out);
int tq_cli_parse_long(const char *cmd, const char *opt, const char *text, long min, long max,
                      long *out);
int tq_cli_parse_double(const char *cmd, const char *opt, const char *text, double *out);
/* --kernels value: "ref" -> TQ_KERNELS_REF, "fast" -> TQ_KERNELS_FAST (exec.h); otherwise
 * prints "tinyq <cmd>: invalid value for --kernels: '<text>' (ref or fast)" and returns 0. */
int tq_cli_parse_kernels(const char *cmd, const char *text, int *out);

/* After option parsing: 1 if nothing is wrong; else prints "tinyq <cmd>: unexpected argument
 * '<argv[first]>'" for a stray positional argument (first < argc) or "tinyq <cmd>: missing
 * <missing>" (missing != NULL: the first required option not given) and returns 0. */
int tq_cli_args_done(const char *cmd, int argc, char **argv, int first, const char *missing);

/* The name a subcommand's argv[0] carries: main() passes "tinyq <command>" (and `tinyq bench`
 * "tinyq bench <what>"), so getopt's own messages start like every other message. */
#define TQ_CLI_PROG_MAX 64

/* Seconds of CLOCK_MONOTONIC (for timings). */
double tq_cli_now_s(void);

#endif /* TINYQ_CLI_H */
