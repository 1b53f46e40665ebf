/* Fuzz target: the observation stacks reader of `tinyq infer` (tools/tinyq/obsfile.c). The
 * first input byte picks a regular file (size known, bit 0 clear) or a stream (size unknown);
 * the rest is the file. Checked: accepted samples are finite and lie inside the file; a file
 * whose size is a positive multiple of a sample and holds only finite values is read whole. */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "../../tools/tinyq/obsfile.c"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 2) /* fmemopen needs a non-empty file */
        return 0;
    int stream = data[0] & 1;
    data++, size--;
    FILE *f = fmemopen((void *)data, size, "r");
    if (!f)
        return 0;
    static uint8_t raw[TQ_OBS_SAMPLE_BYTES];
    static float x[TQ_NET_IN_SIZE];
    char err[600];
    tq_obs_reader r;
    int got = 0;
    if (tq_obs_begin(&r, err, f, stream ? UINT64_MAX : (uint64_t)size, "in", raw, sizeof err)) {
        while ((got = tq_obs_next(&r, x, err, sizeof err)) == 1) {
            FUZZ_CHECK(r.n * TQ_OBS_SAMPLE_BYTES <= size);
            for (size_t i = 0; i < TQ_NET_IN_SIZE; i++)
                FUZZ_CHECK(isfinite(x[i]));
        }
    } else {
        FUZZ_CHECK(!stream);
        got = -1;
    }
    fclose(f);
    int whole = size % TQ_OBS_SAMPLE_BYTES == 0;
    int finite = 1;
    for (size_t i = 0; whole && i + 3 < size; i += 4)
        finite &= (data[i + 3] & 0x7f) != 0x7f || (data[i + 2] & 0x80) == 0;
    FUZZ_CHECK((got == 0) == (whole && finite));
    if (got == 0) {
        FUZZ_ACCEPTED();
        FUZZ_CHECK(r.n * TQ_OBS_SAMPLE_BYTES == size);
    }
    return 0;
}
