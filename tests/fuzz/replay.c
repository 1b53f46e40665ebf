/* tinyq tests — replays a fuzz target's committed inputs in `make test`: every file of
 * tests/fuzz/corpus/<name>/ (the seeds) and tests/fuzz/regress/<name>/ (inputs that once broke
 * the code: each libFuzzer finding is added there) through the target's
 * LLVMFuzzerTestOneInput, built with the normal (or make asan's) flags. The Makefile builds one
 * binary per target, BUILD/tests/test_fuzz_<name>, with FUZZ_NAME and FUZZ_FILE defined. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include FUZZ_FILE

/* Runs every regular file of dir through the target; returns how many (0 if dir is absent).
 * A file named ok_* must be accepted (fuzz.h's FUZZ_ACCEPTED). */
static size_t replay_dir(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    size_t n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.')
            continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        FILE *f = fopen(path, "rb");
        assert_non_null(f);
        size_t cap = 1 << 16, len = 0, got;
        uint8_t *buf = malloc(cap);
        assert_non_null(buf);
        while ((got = fread(buf + len, 1, cap - len, f)) > 0) {
            len += got;
            if (len == cap) {
                cap *= 2;
                buf = realloc(buf, cap);
                assert_non_null(buf);
            }
        }
        fclose(f);
        /* an exact-size copy, so reading past the input is caught under make asan */
        uint8_t *exact = malloc(len ? len : 1);
        assert_non_null(exact);
        memcpy(exact, buf, len);
        free(buf);
        print_message("%s (%zu bytes)\n", path, len); /* first: a broken invariant aborts */
        const size_t accepted = fuzz_accepted;
        LLVMFuzzerTestOneInput(exact, len);
        free(exact);
        if (fuzz_accepted > accepted)
            print_message("  accepted\n");
        if (strncmp(e->d_name, "ok_", 3) == 0 && fuzz_accepted == accepted)
            fail_msg("%s: a seed named ok_ was refused: the format changed under it (make its "
                     "seeds again, e.g. tests/fuzz/make-s8model-seeds.py)", path);
        n++;
    }
    closedir(d);
    return n;
}

static void test_replay_corpus(void **state)
{
    (void)state;
    size_t n = replay_dir("tests/fuzz/corpus/" FUZZ_NAME);
    if (n == 0)
        fail_msg("tests/fuzz/corpus/%s: no seed inputs", FUZZ_NAME);
}

static void test_replay_regressions(void **state)
{
    (void)state;
    replay_dir("tests/fuzz/regress/" FUZZ_NAME);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_replay_corpus),
        cmocka_unit_test(test_replay_regressions),
    };
    return cmocka_run_group_tests_name("fuzz_" FUZZ_NAME, tests, NULL, NULL);
}
