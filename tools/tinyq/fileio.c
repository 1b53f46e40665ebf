/* tinyq program — bounded whole-file reads and atomic writes (see fileio.h). */
#include "fileio.h"

#include "tinyq/sim/outfile.h"

#include <errno.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static tq_status io_fail(tq_status st, char *err, size_t errcap, const char *fmt, ...)
{
    if (err && errcap) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, errcap, fmt, ap);
        va_end(ap);
    }
    return st;
}

tq_status tq_file_open(FILE **f, uint64_t *size, char *err, const char *path, size_t errcap)
{
    struct stat sb;
    *f = NULL;
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return io_fail(TQ_ERR_IO, err, errcap, "%s: %s", path, strerror(errno));
    if (fstat(fileno(fp), &sb) != 0) {
        int e = errno;
        fclose(fp);
        return io_fail(TQ_ERR_IO, err, errcap, "%s: %s", path, strerror(e));
    }
    if (S_ISDIR(sb.st_mode)) {
        fclose(fp);
        return io_fail(TQ_ERR_IO, err, errcap, "%s: is a directory", path);
    }
    *size = S_ISREG(sb.st_mode) ? (uint64_t)sb.st_size : UINT64_MAX;
    *f = fp;
    return TQ_OK;
}

tq_status tq_file_read(uint8_t **data, size_t *size, char *err, const char *path,
                       size_t max_size, size_t errcap)
{
    FILE *f;
    uint64_t known;
    *data = NULL;
    *size = 0;
    tq_status st = tq_file_open(&f, &known, err, path, errcap);
    if (st)
        return st;
    if (known != UINT64_MAX && known > max_size) {
        fclose(f);
        return io_fail(TQ_ERR_SIZE, err, errcap, "%s: %llu bytes, over the limit of %zu bytes",
                    path, (unsigned long long)known, max_size);
    }
    /* a regular file is read in one go (+1 byte to notice growth); a stream grows the
     * buffer, never past max_size + 1 */
    size_t cap = known != UINT64_MAX ? (size_t)known + 1
                                     : (max_size < 65536 ? max_size + 1 : 65536);
    size_t n = 0;
    uint8_t *buf = malloc(cap);
    if (!buf) {
        fclose(f);
        return io_fail(TQ_ERR_NOMEM, err, errcap, "%s: out of memory for %zu bytes", path, cap);
    }
    for (;;) {
        if (n == cap) {
            if (cap > max_size) /* read max_size + 1 bytes: too big */
                break;
            size_t ncap = cap > max_size / 2 ? max_size + 1 : cap * 2;
            uint8_t *nb = realloc(buf, ncap);
            if (!nb) {
                free(buf);
                fclose(f);
                return io_fail(TQ_ERR_NOMEM, err, errcap, "%s: out of memory for %zu bytes", path,
                            ncap);
            }
            buf = nb;
            cap = ncap;
        }
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (got == 0 || n < cap) {
            if (ferror(f)) {
                int e = errno;
                free(buf);
                fclose(f);
                return io_fail(TQ_ERR_IO, err, errcap, "%s: read error: %s", path, strerror(e));
            }
            if (feof(f))
                break;
        }
    }
    fclose(f);
    if (n > max_size) {
        free(buf);
        return io_fail(TQ_ERR_SIZE, err, errcap, "%s: more than the limit of %zu bytes", path,
                    max_size);
    }
    *data = buf;
    *size = n;
    return TQ_OK;
}

tq_status tq_file_write_atomic(char *err, const char *path, const void *data, size_t size,
                               size_t errcap)
{
    tq_outfile o;
    int e = tq_outfile_open(&o, path);
    if (e != 0)
        return io_fail(TQ_ERR_IO, err, errcap, "%s: cannot create a temporary file: %s", path,
                       strerror(e));
    int ok = fwrite(data, 1, size, o.f) == size;
    e = ok ? 0 : errno;
    const char *step = NULL;
    int ce = tq_outfile_close(&o, path, ok, 1, &step);
    if (ok && ce == 0)
        return TQ_OK;
    if (step)
        e = ce;
    return io_fail(TQ_ERR_IO, err, errcap, "%s: %s failed: %s", path, step ? step : "write",
                   strerror(e));
}

tq_status tq_dir_make(char *err, const char *path, size_t errcap)
{
    char buf[4096];
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof buf)
        return io_fail(TQ_ERR_ARG, err, errcap, "%s: invalid directory name", path);
    memcpy(buf, path, n + 1);
    /* create each missing parent in turn, like mkdir -p */
    for (size_t i = 1; i <= n; i++) {
        if (buf[i] != '/' && buf[i] != '\0')
            continue;
        char saved = buf[i];
        buf[i] = '\0';
        struct stat sb;
        if (stat(buf, &sb) != 0) {
            if (mkdir(buf, 0777) != 0 && errno != EEXIST)
                return io_fail(TQ_ERR_IO, err, errcap, "%s: cannot create directory: %s", buf,
                               strerror(errno));
        } else if (!S_ISDIR(sb.st_mode)) {
            return io_fail(TQ_ERR_IO, err, errcap, "%s: exists and is not a directory", buf);
        }
        buf[i] = saved;
    }
    return TQ_OK;
}
