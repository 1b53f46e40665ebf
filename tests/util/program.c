/* tinyq tests — locating the `tinyq` program. */
#include "program.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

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

int tqt_run_tinyq(const char *bin, const char *dir, const char *args, const char *out,
                  char *err, size_t cap)
{
    char cmd[8192], epath[600], supp[600];
    snprintf(supp, sizeof supp, "%s/lsan.supp", dir);
    FILE *sf = fopen(supp, "w");
    if (!sf)
        return -1;
    fputs("leak:libOSMesa.so\n", sf);
    fclose(sf);
    snprintf(epath, sizeof epath, "%s/stderr.txt", dir);
    snprintf(cmd, sizeof cmd, "LSAN_OPTIONS=suppressions='%s' '%s' %s >'%s' 2>'%s'", supp, bin,
             args, out, epath);
    int rc = system(cmd);
    if (cap > 0)
        err[0] = '\0';
    FILE *f = fopen(epath, "r");
    if (f && cap > 0) {
        size_t n = fread(err, 1, cap - 1, f);
        err[n] = '\0';
    }
    if (f)
        fclose(f);
    return rc != -1 && WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
