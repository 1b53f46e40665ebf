/* Fuzz target: the generic safetensors reader (tq_st_parse, tq_st_load) with a small tensor
 * list of every rank 0..3, an escaped and a non-ASCII name (the list of tests/data/
 * ok_st_small.safetensors, the seed), then the writer: a file that loads is saved again and must
 * load to the same bits. */
#include <string.h>

#include "fuzz.h"
#include "tinyq/safetensors.h"

#define N 6
#define FLOATS (6 + 3 + 1 + 8 + 1 + 4)

static void make_spec(tq_st_tensor *spec, float *dst, const float *src)
{
    static const struct {
        const char *name;
        int ndim;
        uint64_t shape[3];
        size_t count;
    } list[N] = {
        {"a.weight", 2, {2, 3, 0}, 6}, {"b.bias", 1, {3, 0, 0}, 3}, {"c.scalar", 0, {0, 0, 0}, 1},
        {"d.cube", 3, {2, 2, 2}, 8},   {"e\"q\n", 1, {1, 0, 0}, 1}, {"f.\xc3\xbc", 1, {4, 0, 0}, 4},
    };
    size_t off = 0;
    for (int k = 0; k < N; k++) {
        memset(&spec[k], 0, sizeof spec[k]);
        spec[k].name = list[k].name;
        spec[k].ndim = list[k].ndim;
        memcpy(spec[k].shape, list[k].shape, sizeof list[k].shape);
        spec[k].dst = dst ? dst + off : NULL;
        spec[k].src = src ? src + off : NULL;
        off += list[k].count;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tq_st_tensor spec[N];
    tq_st_span spans[N], spans2[N];
    tq_st_error e;
    float got[FLOATS], again[FLOATS];
    memset(got, 0x5a, sizeof got);
    make_spec(spec, NULL, NULL);
    tq_status parsed = tq_st_parse(spans, &e, spec, data, N, size);
    FUZZ_CHECK(parsed == TQ_OK || parsed == TQ_ERR_FORMAT);
    make_spec(spec, got, NULL);
    tq_status st = tq_st_load(spans, &e, spec, data, N, size);
    FUZZ_CHECK(st == TQ_OK || st == TQ_ERR_FORMAT || st == TQ_ERR_RANGE);
    /* load = parse + the value check */
    FUZZ_CHECK((parsed == TQ_OK) == (st == TQ_OK || st == TQ_ERR_RANGE));
    if (st != TQ_OK) {
        float untouched[FLOATS];
        memset(untouched, 0x5a, sizeof untouched);
        FUZZ_CHECK(memcmp(got, untouched, sizeof got) == 0);
        char msg[300];
        size_t len = tq_st_error_message(msg, &e, sizeof msg);
        FUZZ_CHECK(len > 0 && strlen(msg) == (len < sizeof msg ? len : sizeof msg - 1));
        return 0;
    }
    FUZZ_ACCEPTED();
    for (int k = 0; k < N; k++)
        FUZZ_CHECK(spans[k].found && spans[k].offset + spans[k].nbytes <= size);
    /* round trip through the writer */
    make_spec(spec, NULL, got);
    size_t need, written;
    FUZZ_CHECK(tq_st_save_size(&need, NULL, spec, N) == TQ_OK);
    uint8_t *buf = malloc(need);
    FUZZ_CHECK(buf != NULL);
    FUZZ_CHECK(tq_st_save(buf, &written, NULL, spec, need, N) == TQ_OK && written == need);
    make_spec(spec, again, NULL);
    FUZZ_CHECK(tq_st_load(spans2, NULL, spec, buf, N, written) == TQ_OK);
    FUZZ_CHECK(memcmp(got, again, sizeof got) == 0);
    free(buf);
    return 0;
}
