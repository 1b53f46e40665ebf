/* Fuzz target: the training log reader of `tinyq plot` (tools/tinyq/plot_data.c). Checked: a
 * log that is accepted has one row per line after the header, episodes 1, 2, 3, ..., finite
 * numbers, epsilon in 0..1; a refused one names the file. */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "../../tools/tinyq/plot_data.c"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tq_runlog_row *rows;
    size_t n;
    char err[300];
    tq_status st = tq_runlog_parse(&rows, &n, err, (const char *)data, size, "in", sizeof err);
    if (st != TQ_OK) {
        FUZZ_CHECK(rows == NULL && n == 0 && strncmp(err, "in", 2) == 0);
        return 0;
    }
    FUZZ_ACCEPTED();
    size_t lines = 0;
    for (size_t i = 0; i < size; i++)
        lines += data[i] == '\n';
    if (size > 0 && data[size - 1] != '\n')
        lines++;
    FUZZ_CHECK(rows != NULL && n + 1 == lines);
    for (size_t i = 0; i < n; i++) {
        FUZZ_CHECK(rows[i].episode == i + 1);
        FUZZ_CHECK(isfinite(rows[i].ret) && rows[i].epsilon >= 0.0 && rows[i].epsilon <= 1.0);
        FUZZ_CHECK(!rows[i].has_loss || isfinite(rows[i].mean_loss));
    }
    if (n > 0) {
        double avg[4];
        double x[4];
        size_t m = n < 4 ? n : 4;
        double big = 0.0;
        for (size_t i = 0; i < m; i++) {
            x[i] = rows[i].ret;
            big = fmax(big, fabs(x[i]));
        }
        tq_moving_average(avg, x, m, 2);
        for (size_t i = 0; i < m; i++) /* a mean of finite values is finite unless the sum
                                          overflows */
            FUZZ_CHECK(isfinite(avg[i]) || big > 1e307);
    }
    free(rows);
    return 0;
}
