/* tinyq tests — reading a whole file into memory, and writing one. */
#ifndef TINYQ_TESTS_SLURP_H
#define TINYQ_TESTS_SLURP_H

#include <stddef.h>

/* Reads dir/name into *out (malloc'd, NUL-terminated; free it) and returns its size, or -1
 * with *out NULL when it cannot be opened. */
long tqt_slurp(const char *dir, const char *name, char **out);
/* The same for a path. */
long tqt_slurp_path(const char *path, char **out);
/* The whole file at path (malloc'd, NUL-terminated; free it), its size in *n (n may be NULL);
 * fails the running CMocka test ("cannot read PATH") when it cannot be read. */
char *tqt_slurp_must(const char *path, size_t *n);

/* Writes n bytes of data to dir/name (created or truncated); fails the running CMocka test
 * ("cannot write PATH") unless all of it is written and the file closed. */
void tqt_spit(const char *dir, const char *name, const void *data, size_t n);
/* The same for a path. */
void tqt_spit_path(const char *path, const void *data, size_t n);

#endif /* TINYQ_TESTS_SLURP_H */
