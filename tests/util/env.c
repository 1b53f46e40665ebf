/* tinyq tests — knobs from the environment. */
#include "env.h"

#include <stdlib.h>

long tqt_env_long(const char *name, long dflt, long lo)
{
    const char *s = getenv(name);
    if (s == NULL || *s == '\0')
        return dflt;
    char *end;
    long v = strtol(s, &end, 10);
    return *end == '\0' && v >= lo ? v : dflt;
}

long tqt_slow_factor(void)
{
    return tqt_env_long("TQ_TEST_SLOW", 1, 1);
}
