/* tinyq tests — locating the `tinyq` program built beside the tests. */
#ifndef TINYQ_TESTS_PROGRAM_H
#define TINYQ_TESTS_PROGRAM_H

#include <stddef.h>

/* From the test binary's argv[0] (BUILD/tests/test_x) writes BUILD/tinyq into out. */
void tqt_tinyq_path(char *out, size_t cap, const char *argv0);

#endif /* TINYQ_TESTS_PROGRAM_H */
