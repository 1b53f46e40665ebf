/* Fuzz target: the network loader tq_st_net_load (safetensors header parser + network tensor
 * list + value checks) and the error message. Inputs are whole files. */
#include <string.h>

#include "fuzz.h"
#include "tinyq/net.h"
#include "tinyq/safetensors.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static float params[TQ_NET_N_PARAMS];
    static float before[8];
    memcpy(before, params, sizeof before);
    tq_st_error e;
    tq_status st = tq_st_net_load(params, &e, data, size);
    FUZZ_CHECK(st == TQ_OK || st == TQ_ERR_FORMAT || st == TQ_ERR_RANGE);
    if (st == TQ_OK)
        FUZZ_ACCEPTED();
    else {
        /* a refused file leaves the parameters untouched */
        FUZZ_CHECK(memcmp(before, params, sizeof before) == 0);
        char msg[300];
        size_t len = tq_st_error_message(msg, &e, sizeof msg);
        FUZZ_CHECK(len > 0 && strlen(msg) == (len < sizeof msg ? len : sizeof msg - 1));
        char small[9];
        size_t len2 = tq_st_error_message(small, &e, sizeof small);
        FUZZ_CHECK(len2 == len && strlen(small) == (len < sizeof small ? len : sizeof small - 1));
    }
    return 0;
}
