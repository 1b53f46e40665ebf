/* tinyq tests — reading a whole file into memory. */
#ifndef TINYQ_TESTS_SLURP_H
#define TINYQ_TESTS_SLURP_H

/* Reads dir/name into *out (malloc'd, NUL-terminated; free it) and returns its size, or -1
 * with *out NULL when it cannot be opened. */
long tqt_slurp(const char *dir, const char *name, char **out);
/* The same for a path. */
long tqt_slurp_path(const char *path, char **out);

#endif /* TINYQ_TESTS_SLURP_H */
