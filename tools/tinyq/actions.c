/* tinyq program — the action file of `tinyq rollout` (see actions.h). */
#include "actions.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#include "tinyq/sim/racing.h"

int tq_actions_read(tq_action_list *out, char *err, FILE *f, const char *path, int continuous,
                    size_t errcap)
{
    /* whole lines (getline), so a long line is one line and a NUL byte inside one is seen:
     * fgets cut lines at 255 bytes (one long line read as two actions) and a NUL ended the
     * parse silently ("3\0junk" read as 3); both found by tests/fuzz/fuzz_actions.c */
    char *line = NULL;
    size_t linecap = 0, lineno = 0;
    ssize_t len;
    int ok = 1;
    while (ok && (len = getline(&line, &linecap, f)) >= 0) {
        lineno++;
        if (memchr(line, '\0', (size_t)len) != NULL) {
            snprintf(err, errcap, "%s:%zu: NUL byte in the line", path, lineno);
            ok = 0;
            break;
        }
        if (out->n == out->cap) {
            size_t cap = out->cap ? 2 * out->cap : 1024;
            double(*a)[3] = realloc(out->a, cap * sizeof *a);
            if (!a) {
                snprintf(err, errcap, "out of memory");
                ok = 0;
                break;
            }
            out->a = a;
            out->cap = cap;
        }
        char *s = line, *end = NULL;
        double *dst = out->a[out->n];
        if (continuous) {
            for (int k = 0; k < 3 && ok; k++) {
                errno = 0;
                dst[k] = strtod(s, &end);
                ok = end != s && errno == 0 && isfinite(dst[k]);
                s = end;
            }
        } else {
            errno = 0;
            long v = strtol(s, &end, 10);
            ok = end != s && errno == 0 && v >= 0 && v < TQ_RACING_N_ACTIONS;
            dst[0] = (double)v;
            dst[1] = dst[2] = 0.0;
            s = end;
        }
        while (ok && (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n'))
            s++;
        if (!ok || *s != '\0') {
            snprintf(err, errcap, "%s:%zu: expected %s", path, lineno,
                     continuous ? "'steer gas brake' (finite numbers)" : "one action 0..4");
            ok = 0;
        }
        out->n++;
    }
    if (ok && ferror(f)) {
        snprintf(err, errcap, "%s: read error", path);
        ok = 0;
    }
    free(line);
    return ok;
}
