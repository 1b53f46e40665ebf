/* tinyq host — write to a temporary sibling, rename into place when complete. */
#include "tinyq/sim/outfile.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int tq_outfile_open(tq_outfile *o, const char *path)
{
    o->f = NULL;
    if (strlen(path) >= TQ_OUTFILE_PATH_MAX)
        return ENAMETOOLONG;
    snprintf(o->tmp, sizeof o->tmp, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(o->tmp);
    if (fd < 0)
        return errno;
    /* mkstemp makes 0600; give the file the permissions fopen would */
    mode_t mask = umask(0);
    umask(mask);
    if (fchmod(fd, 0666 & ~mask) != 0 || (o->f = fdopen(fd, "wb")) == NULL) {
        int e = errno;
        close(fd);
        unlink(o->tmp);
        return e;
    }
    return 0;
}

int tq_outfile_close(tq_outfile *o, const char *path, int ok, int durable, const char **step)
{
    const char *failed = NULL;
    int e = 0;
    if (ok) {
        if (fflush(o->f) != 0)
            failed = "write";
        else if (durable && fsync(fileno(o->f)) != 0)
            failed = "fsync";
        if (failed)
            e = errno;
    }
    if (fclose(o->f) != 0 && ok && !failed) {
        failed = "close";
        e = errno;
    }
    o->f = NULL;
    if (ok && !failed && rename(o->tmp, path) != 0) {
        failed = "rename";
        e = errno;
    }
    if (step)
        *step = failed;
    if (!ok || failed) {
        unlink(o->tmp);
        return ok ? e : EIO;
    }
    return 0;
}
