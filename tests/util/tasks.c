/* tinyq tests — a stand-in thread pool for the kernels' task splits. */
#include "tasks.h"

void tqt_reverse_for(void *pool, tq_task_fn fn, void *arg, int ntasks)
{
    for (int t = ntasks - 1; t >= 0; t--)
        fn(arg, t);
    if (pool)
        ++*(int *)pool;
}
