/* tinyq tests — temporary directories. */
#include "tmpdir.h"

#include <stdio.h>
#include <stdlib.h>

int tqt_tmpdir_make(char *dir, size_t cap, const char *tag)
{
    const char *base = getenv("TMPDIR");
    if (base == NULL || base[0] == '\0')
        base = "/tmp";
    int n = snprintf(dir, cap, "%s/tq_test_%s_XXXXXX", base, tag);
    if (n < 0 || (size_t)n >= cap)
        return -1;
    return mkdtemp(dir) ? 0 : -1;
}

void tqt_tmpdir_remove(const char *dir)
{
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", dir);
}

int tqt_tmpdir_fixture_new(void **state, size_t size, const char *tag)
{
    char *f = size >= TQT_TMPDIR_CAP ? calloc(1, size) : NULL;
    if (f == NULL)
        return -1;
    if (tqt_tmpdir_make(f, TQT_TMPDIR_CAP, tag) != 0) {
        free(f);
        return -1;
    }
    *state = f;
    return 0;
}

int tqt_tmpdir_fixture_free(void **state)
{
    tqt_tmpdir_remove(*state); /* the fixture's first member, dir */
    free(*state);
    return 0;
}
