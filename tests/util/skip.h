/* tinyq tests — skipping a test with a reason tests/run.sh can list. Include after cmocka.h. */
#ifndef TINYQ_TESTS_SKIP_H
#define TINYQ_TESTS_SKIP_H

#include <stdio.h>

/* Prints "[  REASON  ] why" (tests/run.sh shows it beside the skipped test), then skips. */
#define tqt_skip(why)                                                                        \
    do {                                                                                     \
        printf("[  REASON  ] %s\n", (why));                                                  \
        fflush(stdout);                                                                      \
        skip();                                                                              \
    } while (0)

#endif /* TINYQ_TESTS_SKIP_H */
