/* tinyq program — bounded whole-file reads and atomic writes (host code, POSIX).
 *
 * Every failure writes one line "PATH: reason" (no newline) into the caller's err buffer
 * (errcap bytes, always NUL-terminated, cut short if needed), so a command can print
 * "tinyq <cmd>: <err>" and exit non-zero. */
#ifndef TINYQ_FILEIO_H
#define TINYQ_FILEIO_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "tinyq/status.h"

/* Reads the whole file at path into a new malloc()ed buffer (*data, free() it; at least one
 * byte is allocated, so *data is non-NULL on success even for an empty file). A file larger
 * than max_size bytes is refused before anything is allocated (TQ_ERR_SIZE); pipes and other
 * non-regular files are read up to max_size + 1 bytes to tell. Returns TQ_ERR_IO when the
 * file cannot be opened or read (or is a directory), TQ_ERR_NOMEM. */
tq_status tq_file_read(uint8_t **data, size_t *size, char *err, const char *path,
                       size_t max_size, size_t errcap);

/* Opens path for binary reading. *size receives its size for a regular file and UINT64_MAX
 * for a stream whose size is unknown (pipe, terminal). Directories are refused. */
tq_status tq_file_open(FILE **f, uint64_t *size, char *err, const char *path, size_t errcap);

/* Writes size bytes to path so that it either holds all of them or is left as it was: the
 * data goes to a temporary file in the same directory (PATH.tmp.XXXXXX, permissions 0666 less
 * the umask), is flushed to disk, then renamed over path. The temporary file is removed on
 * failure (sim/outfile.h). Returns TQ_ERR_IO. */
tq_status tq_file_write_atomic(char *err, const char *path, const void *data, size_t size,
                               size_t errcap);

/* Creates directory path and any missing parents (mkdir -p); an existing directory is fine,
 * an existing non-directory is TQ_ERR_IO. */
tq_status tq_dir_make(char *err, const char *path, size_t errcap);

#endif /* TINYQ_FILEIO_H */
