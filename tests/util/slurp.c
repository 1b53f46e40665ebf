/* tinyq tests — reading a whole file into memory, and writing one. */
#include "slurp.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <cmocka.h>

long tqt_slurp(const char *dir, const char *name, char **out)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return tqt_slurp_path(path, out);
}

long tqt_slurp_path(const char *path, char **out)
{
    *out = NULL;
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    long n = -1;
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (*out = malloc((size_t)n + 1)) != NULL) {
        if (fread(*out, 1, (size_t)n, f) == (size_t)n) {
            (*out)[n] = '\0';
        } else {
            free(*out);
            *out = NULL;
        }
    }
    fclose(f);
    return *out ? n : -1;
}

char *tqt_slurp_must(const char *path, size_t *n)
{
    char *s;
    long len = tqt_slurp_path(path, &s);
    if (len < 0)
        fail_msg("cannot read %s", path);
    if (n)
        *n = (size_t)len;
    return s;
}

void tqt_spit(const char *dir, const char *name, const void *data, size_t n)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    tqt_spit_path(path, data, n);
}

void tqt_spit_path(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    int ok = f != NULL && fwrite(data, 1, n, f) == n;
    if (f != NULL && fclose(f) != 0)
        ok = 0;
    if (!ok)
        fail_msg("cannot write %s", path);
}
