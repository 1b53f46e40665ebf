/* tinyq tests — running the `tinyq` program built beside the tests: one helper for every
 * test that runs it. */
#ifndef TINYQ_TESTS_PROGRAM_H
#define TINYQ_TESTS_PROGRAM_H

#include <stdarg.h>
#include <stddef.h>

/* From the test binary's argv[0] (BUILD/tests/test_x) writes BUILD/tinyq into out. */
void tqt_tinyq_path(char *out, size_t cap, const char *argv0);

/* Remembers BUILD/tinyq (from argv[0], as tqt_tinyq_path, made absolute) for tqt_run_tinyq;
 * returns the path. Call once from main. */
const char *tqt_program_init(const char *argv0);

/* Runs `PREFIX tinyq ARGS 2>DIR/stderr.txt STDOUT_TO` through the shell and returns the
 * exit status (-1 if it did not exit normally). prefix ("" or e.g. "cat f |") comes before
 * the program; stdout_to is the rest of the command for stdout (e.g. ">/dev/null",
 * "| head -c 10 >/dev/null"), or NULL to capture it in DIR/stdout.txt. *out (when stdout_to
 * is NULL and out != NULL) and *err (err != NULL) receive what was written, NUL-terminated
 * (free them). Under LeakSanitizer (make asan) the program gets the tests' Mesa suppression
 * (libOSMesa keeps its framebuffers to the end), written to DIR/lsan.supp. */
int tqt_run_tinyq(const char *dir, const char *prefix, const char *args, const char *stdout_to,
                  char **out, char **err);

/* tqt_run_tinyq with `cd 'DIR' && PREFIX` before the program (the run's files, relative
 * paths included, are in dir) and ARGS made from a printf format. */
int tqt_run_tinyq_in(const char *dir, const char *prefix, const char *stdout_to, char **out,
                     char **err, const char *fmt, ...) __attribute__((format(printf, 6, 7)));
/* The same with a va_list, for a test's own printf-style wrapper. */
int tqt_run_tinyq_v(const char *dir, const char *prefix, const char *stdout_to, char **out,
                    char **err, const char *fmt, va_list ap) __attribute__((format(printf, 6, 0)));

#endif /* TINYQ_TESTS_PROGRAM_H */
