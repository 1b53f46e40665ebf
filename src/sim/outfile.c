/* tinyq host — write to a temporary sibling, rename into place when complete. */
#include "tinyq/sim/outfile.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int tq_outfile_open(tq_outfile *o, const char *path)
{
    o->f = NULL;
    if (strlen(path) >= TQ_OUTFILE_PATH_MAX)
        return ENAMETOOLONG;
    /* A fresh name, created exclusively with mode 0666: the kernel applies the umask, so the
     * file gets fopen's permissions without reading the umask (umask() would change it for
     * every thread meanwhile). The name mixes the pid, this call's stack address and the
     * clock; a name that exists already is never opened, the next one is tried. */
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    uint64_t seed = (uint64_t)ts.tv_sec * 1000000007u + (uint64_t)ts.tv_nsec;
    seed ^= (uint64_t)(uintptr_t)&ts * 0x9e3779b97f4a7c15u;
    seed ^= (uint64_t)getpid() << 40;
    int fd = -1;
    for (int attempt = 0; attempt < 100 && fd < 0; attempt++) {
        uint64_t x = seed + (uint64_t)attempt * 0x9e3779b97f4a7c15u;
        x ^= x >> 31;
        x *= 0xbf58476d1ce4e5b9u;
        x ^= x >> 29;
        snprintf(o->tmp, sizeof o->tmp, "%s.tmp.%06llx", path,
                 (unsigned long long)(x & 0xffffffu));
        fd = open(o->tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST)
            return errno;
    }
    if (fd < 0)
        return EEXIST;
    if ((o->f = fdopen(fd, "wb")) == NULL) {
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

int tq_outfile_remove_stale(const char *path)
{
    char folder[TQ_OUTFILE_PATH_MAX], victim[TQ_OUTFILE_PATH_MAX + 16];
    size_t n = strlen(path);
    if (n >= sizeof folder) {
        errno = ENAMETOOLONG;
        return -1;
    }
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    if (slash)
        snprintf(folder, sizeof folder, "%.*s", (int)(slash - path + (slash == path)), path);
    else
        snprintf(folder, sizeof folder, ".");
    size_t nb = strlen(base);
    DIR *d = opendir(folder);
    if (!d)
        return -1;
    int removed = 0;
    for (struct dirent *e; (e = readdir(d)) != NULL;) {
        const char *s = e->d_name;
        if (strncmp(s, base, nb) != 0 || strncmp(s + nb, ".tmp.", 5) != 0 ||
            strlen(s + nb + 5) != 6 || strspn(s + nb + 5, "0123456789abcdef") != 6)
            continue;
        snprintf(victim, sizeof victim, "%.*s%s", (int)(base - path), path, s);
        if (unlink(victim) == 0)
            removed++;
    }
    closedir(d);
    return removed;
}
