/* tinyq program — the action file of `tinyq rollout` (one action a line), read apart from the
 * command so the tests and the fuzzer (tests/fuzz/fuzz_actions.c) can drive it. Host code. */
#ifndef TINYQ_ACTIONS_H
#define TINYQ_ACTIONS_H

#include <stddef.h>
#include <stdio.h>

typedef struct tq_action_list {
    double (*a)[3]; /* steer, gas, brake (continuous) or a[i][0] = discrete action */
    size_t n, cap;  /* actions read; room (malloc()ed: free(a) when done, even on failure) */
} tq_action_list;

/* Appends the actions of f to out: one a line, a discrete action 0..TQ_RACING_N_ACTIONS-1
 * (strtol syntax) or with continuous three finite numbers 'steer gas brake' (strtod); spaces,
 * tabs, CR after them. Blank lines are errors too (a line is a step), and so is a NUL byte.
 * Returns 1, or 0 with err = "PATH:LINE: expected ...", "PATH:LINE: NUL byte in the line",
 * "PATH: read error" or "out of memory" (errcap bytes). */
int tq_actions_read(tq_action_list *out, char *err, FILE *f, const char *path, int continuous,
                    size_t errcap);

#endif /* TINYQ_ACTIONS_H */
