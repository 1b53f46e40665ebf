/* tinyq fuzz targets — what every target shares. A target is tests/fuzz/fuzz_<name>.c: it
 * defines LLVMFuzzerTestOneInput and #includes the program files it tests (like the tests do),
 * so the same file builds as a libFuzzer binary (`make fuzz`, clang) and as a replay of its
 * corpus and regression inputs in `make test` (replay.c). A broken invariant aborts: libFuzzer
 * saves the input, the replay test fails. */
#ifndef TINYQ_FUZZ_H
#define TINYQ_FUZZ_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_CHECK(cond)                                                                       \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            fprintf(stderr, "%s:%d: invariant broken: %s\n", __FILE__, __LINE__, #cond);       \
            abort();                                                                           \
        }                                                                                      \
    } while (0)

/* Inputs the target took whole: a target counts them with FUZZ_ACCEPTED() where the code under
 * test accepted its input. The replay (make test) checks that every seed named ok_* was
 * accepted, so a seed that the code has come to refuse (its file format changed under it: the
 * fuzzer would then only exercise the refusal) fails the test instead of going unnoticed. */
static size_t fuzz_accepted __attribute__((unused));
#define FUZZ_ACCEPTED() ((void)fuzz_accepted++)

#endif /* TINYQ_FUZZ_H */
