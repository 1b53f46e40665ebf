/* tinyq host — files that appear whole or not at all. Data goes to a temporary sibling of the
 * target (PATH.tmp.XXXXXX, created with O_CREAT | O_EXCL and mode 0666, so the umask applies
 * as with fopen; the process umask is never touched), which is
 * renamed over the target only when everything was written; on any failure it is removed, so
 * a failed write never leaves a partial file nor loses an earlier one. Host only (POSIX). */
#ifndef TINYQ_SIM_OUTFILE_H
#define TINYQ_SIM_OUTFILE_H

#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_OUTFILE_PATH_MAX 4096

typedef struct tq_outfile {
    FILE *f;                                   /* write the contents here */
    char tmp[TQ_OUTFILE_PATH_MAX + 16];        /* the temporary file's name */
} tq_outfile;

/* Creates the temporary file for path. Returns 0, or an errno value (ENAMETOOLONG for a
 * path of TQ_OUTFILE_PATH_MAX bytes or more); nothing is left behind on failure. */
int tq_outfile_open(tq_outfile *o, const char *path);

/* Finishes a file opened by tq_outfile_open. ok != 0: flush, fsync if durable (the data is
 * on disk before the name points at it), close, rename over path. ok == 0 (the caller's write
 * failed) or any failure: close and remove the temporary file. Returns 0, or the errno value
 * of the failing step, named in *step if step is not NULL ("write", "fsync", "close",
 * "rename"; NULL when ok was 0). */
int tq_outfile_close(tq_outfile *o, const char *path, int ok, int durable, const char **step);

/* Removes the temporary files a killed writer of path left behind (PATH.tmp.XXXXXX, six hex
 * digits: the names tq_outfile_open makes). Only for a caller that knows no other process is
 * writing path (e.g. `tinyq train --resume` on its own run). Returns how many it removed, or
 * -1 with errno set when path's folder cannot be read. */
int tq_outfile_remove_stale(const char *path);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_OUTFILE_H */
