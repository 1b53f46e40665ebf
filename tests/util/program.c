/* tinyq tests — locating the `tinyq` program. */
#include "program.h"

#include <stdio.h>
#include <string.h>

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
