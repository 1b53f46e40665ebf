/* tinyq tests — locating and running the `tinyq` program. */
#define _XOPEN_SOURCE 700 /* realpath */
#include "program.h"
#include "slurp.h"

#include <limits.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

static char tinyq_bin[4096];

void tqt_tinyq_path(char *out, size_t cap, const char *argv0)
{
    /* BUILD/tests/test_x -> BUILD/tests -> BUILD/tests/../tinyq */
    snprintf(out, cap, "%s", argv0);
    char *slash = strrchr(out, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(out, cap, ".");
    size_t len = strlen(out);
    snprintf(out + len, cap - len, "/../tinyq");
}

const char *tqt_program_init(const char *argv0)
{
    char rel[sizeof tinyq_bin];
    tqt_tinyq_path(rel, sizeof rel, argv0);
    /* absolute, so a run may cd first; as given when it does not exist (the caller says so) */
    if (realpath(rel, tinyq_bin) == NULL)
        snprintf(tinyq_bin, sizeof tinyq_bin, "%s", rel);
    return tinyq_bin;
}

/* the whole file as a NUL-terminated malloc()ed string ("" if unreadable; NULL without memory) */
static char *slurp_or_empty(const char *path)
{
    char *s;
    if (tqt_slurp_path(path, &s) < 0 && (s = malloc(1)) != NULL)
        s[0] = '\0';
    return s;
}

int tqt_run_tinyq(const char *dir, const char *prefix, const char *args, const char *stdout_to,
                  char **out, char **err)
{
    char supp[1024], opath[1024], epath[1024];
    snprintf(supp, sizeof supp, "%s/lsan.supp", dir);
    snprintf(opath, sizeof opath, "%s/stdout.txt", dir);
    snprintf(epath, sizeof epath, "%s/stderr.txt", dir);
    FILE *sf = fopen(supp, "w");
    if (sf == NULL)
        return -1;
    fputs("leak:libOSMesa.so\n", sf);
    fclose(sf);
    char redirect[1100];
    if (stdout_to == NULL)
        snprintf(redirect, sizeof redirect, ">'%s'", opath);
    size_t cap = strlen(prefix) + strlen(tinyq_bin) + strlen(args) + strlen(supp) +
                 strlen(epath) + strlen(stdout_to ? stdout_to : redirect) + 64;
    char *cmd = malloc(cap);
    if (cmd == NULL)
        return -1;
    /* stderr first, so a pipe in stdout_to takes the program's stdout only */
    snprintf(cmd, cap, "%s LSAN_OPTIONS=suppressions='%s' '%s' %s 2>'%s' %s", prefix, supp,
             tinyq_bin, args, epath, stdout_to ? stdout_to : redirect);
    int rc = system(cmd);
    free(cmd);
    if (out != NULL)
        *out = stdout_to == NULL ? slurp_or_empty(opath) : NULL;
    if (err != NULL)
        *err = slurp_or_empty(epath);
    return rc != -1 && WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

int tqt_run_tinyq_v(const char *dir, const char *prefix, const char *stdout_to, char **out,
                    char **err, const char *fmt, va_list ap)
{
    char args[4096], pre[1024];
    int n = vsnprintf(args, sizeof args, fmt, ap);
    if (n < 0 || (size_t)n >= sizeof args ||
        (size_t)snprintf(pre, sizeof pre, "cd '%s' && %s", dir, prefix) >= sizeof pre)
    {
        if (out != NULL)
            *out = NULL;
        if (err != NULL)
            *err = NULL;
        return -1; /* a command cut short would run something else */
    }
    return tqt_run_tinyq(dir, pre, args, stdout_to, out, err);
}

int tqt_run_tinyq_in(const char *dir, const char *prefix, const char *stdout_to, char **out,
                     char **err, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int rc = tqt_run_tinyq_v(dir, prefix, stdout_to, out, err, fmt, ap);
    va_end(ap);
    return rc;
}
