/* tinyq — compile-time configuration. Every option is listed here with its unit and range.
 * Override any of them with -D on the command line, or put them in a header of your own and
 * build with -DTQ_USER_CONFIG='"my_config.h"' (it is included first). */
#ifndef TINYQ_CONFIG_H
#define TINYQ_CONFIG_H

#ifdef TQ_USER_CONFIG
#include TQ_USER_CONFIG
#endif

/* Largest minibatch the static network plan keeps activations for (samples, 1..1024). */
#ifndef TQ_MAX_BATCH
#define TQ_MAX_BATCH 32
#endif
#if TQ_MAX_BATCH < 1 || TQ_MAX_BATCH > 1024
#error "TQ_MAX_BATCH must be in 1..1024"
#endif

/* Most tasks the fast kernels split work into (tq_exec.threads, exec.h), 1..64. The
 * workspace size queries hold for any thread count up to this: the convolutions keep one
 * scratch slot per task (about 0.5 MB of training workspace each), and their weight
 * gradient is summed over this many fixed groups of samples whatever the thread count. */
#ifndef TQ_MAX_THREADS
#define TQ_MAX_THREADS 4
#endif
#if TQ_MAX_THREADS < 1 || TQ_MAX_THREADS > 64
#error "TQ_MAX_THREADS must be in 1..64"
#endif

/* Programmer errors (violated preconditions that a status cannot report) go here.
 * Default: the C library's assert (compiled out with NDEBUG). Firmware may map it to a
 * breakpoint or a fault handler. It must not return if it fires. */
#ifndef TQ_ASSERT
#include <assert.h>
#define TQ_ASSERT(cond) assert(cond)
#endif

#endif /* TINYQ_CONFIG_H */
