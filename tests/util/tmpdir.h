/* tinyq tests — a private temporary directory per test group. */
#ifndef TINYQ_TESTS_TMPDIR_H
#define TINYQ_TESTS_TMPDIR_H

#include <stddef.h>

/* Creates $TMPDIR/tq_test_<tag>_XXXXXX (/tmp when TMPDIR is unset or empty) and writes its
 * name into dir (cap bytes); 0 on success, -1 on failure (a name that does not fit too). */
int tqt_tmpdir_make(char *dir, size_t cap, const char *tag);
/* Removes dir and everything in it (complains on stderr if it cannot). */
void tqt_tmpdir_remove(const char *dir);

/* A CMocka group fixture with a directory: a zeroed malloc()ed block of size bytes into
 * *state, whose first member is char dir[TQT_TMPDIR_CAP], holding a new tqt_tmpdir_make(tag)
 * directory; -1 (nothing left behind) if that fails. */
#define TQT_TMPDIR_CAP 256
int tqt_tmpdir_fixture_new(void **state, size_t size, const char *tag);
/* Removes the fixture's directory and frees it (a group teardown). */
int tqt_tmpdir_fixture_free(void **state);

#endif /* TINYQ_TESTS_TMPDIR_H */
