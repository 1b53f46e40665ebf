/* tinyq tests — a stand-in thread pool for the kernels' task splits (exec.h). */
#ifndef TINYQ_TESTS_TASKS_H
#define TINYQ_TESTS_TASKS_H

#include "tinyq/exec.h"

/* A tq_parallel_for_fn that runs the tasks on this thread in reverse order (a split whose
 * tasks depend on their order shows up as different bits) and, when pool is not NULL,
 * counts its calls in *(int *)pool. */
void tqt_reverse_for(void *pool, tq_task_fn fn, void *arg, int ntasks);

#endif /* TINYQ_TESTS_TASKS_H */
