/* tinyq tests — locating the `tinyq` program built beside the tests. */
#ifndef TINYQ_TESTS_PROGRAM_H
#define TINYQ_TESTS_PROGRAM_H

#include <stddef.h>

/* From the test binary's argv[0] (BUILD/tests/test_x) writes BUILD/tinyq into out. */
void tqt_tinyq_path(char *out, size_t cap, const char *argv0);

/* Runs `BIN ARGS >OUT 2>DIR/stderr.txt` through the shell (OUT a path or /dev/null) and
 * puts stderr into err (cap bytes, NUL-terminated). Under LeakSanitizer the program gets the
 * Mesa suppression (DIR/lsan.supp is written). Returns the exit status, or -1 if the program
 * did not exit normally. */
int tqt_run_tinyq(const char *bin, const char *dir, const char *args, const char *out,
                  char *err, size_t cap);

#endif /* TINYQ_TESTS_PROGRAM_H */
