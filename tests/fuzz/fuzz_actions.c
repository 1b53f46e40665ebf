/* Fuzz target: the action file reader of `tinyq rollout` (tools/tinyq/actions.c), discrete
 * and continuous, on the input as a file. Contract checked: one action per line (a file that
 * is accepted has as many actions as lines), discrete actions 0..4, continuous ones finite. */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "../../tools/tinyq/actions.c"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t lines = 0;
    for (size_t i = 0; i < size; i++)
        lines += data[i] == '\n';
    if (size > 0 && data[size - 1] != '\n')
        lines++;
    for (int continuous = 0; continuous < 2; continuous++) {
        /* fmemopen refuses a zero size: an empty file is a file with no line */
        FILE *f = size ? fmemopen((void *)data, size, "r") : NULL;
        if (size && !f)
            return 0;
        tq_action_list al = {0};
        char err[600] = "";
        int ok = f ? tq_actions_read(&al, err, f, "in", continuous, sizeof err) : 1;
        if (f)
            fclose(f);
        if (ok) {
            FUZZ_ACCEPTED();
            FUZZ_CHECK(al.n == lines);
            for (size_t i = 0; i < al.n; i++) {
                if (continuous) {
                    for (int k = 0; k < 3; k++)
                        FUZZ_CHECK(isfinite(al.a[i][k]));
                } else {
                    FUZZ_CHECK(al.a[i][0] >= 0 && al.a[i][0] <= 4 &&
                               al.a[i][0] == floor(al.a[i][0]));
                }
            }
        } else {
            FUZZ_CHECK(strncmp(err, "in:", 3) == 0 || strcmp(err, "out of memory") == 0);
            FUZZ_CHECK(memchr(data, '\0', size) != NULL || strstr(err, "NUL") == NULL);
        }
        free(al.a);
    }
    return 0;
}
