/* tinyq tests — knobs a test run takes from the environment. */
#ifndef TINYQ_TESTS_ENV_H
#define TINYQ_TESTS_ENV_H

/* The environment variable name as a number (strtol, base 10), or dflt when it is unset, empty
 * or not a whole number of at least lo. */
long tqt_env_long(const char *name, long dflt, long lo);

/* TQ_TEST_SLOW: how many times slower than usual the programs run (e.g. 50 under valgrind,
 * tests/valgrind-suite.sh); tests that wait for a program by the clock wait that many times
 * longer. 1 when unset. */
long tqt_slow_factor(void);

#endif /* TINYQ_TESTS_ENV_H */
