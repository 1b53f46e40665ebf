/* Fuzz target: the model loader of `tinyq infer` / `tinyq export` (tools/tinyq/model.c,
 * tqm_load_buffer): a float32 network, an fx one (I16 tensors, model_parse_ex) or an int8 one
 * (tinyq export --numeric s8 --format safetensors: 27 tensors, tq_st_load, then
 * tq_net_s8_fold and tq_quant_check).
 *
 * An int8 file is 684 kB, 663,552 bytes of it fc1.weight, so the first input byte m picks:
 *   m bit 0 clear: the rest is the whole file;
 *   m bit 0 set:   the rest is u32 G, u8 V, then a file with a gap at offset G (clamped to
 *                  the file) where the target inserts 663,552 bytes of value V (the seeds
 *                  leave out fc1.weight there; V = -127 or 127 drives the folded biases to
 *                  their extremes);
 *   m bit 1: a loaded int8 network also runs tq_net_infer_s8 on a mid-gray input (UBSan:
 *            no signed overflow in the folded biases or the requantization).
 * Checked: 0 or 1 only; a refusal prints one "tinyq infer: in: ..." line (or out of memory)
 * and leaves nothing allocated; an accepted file is exactly one of float32 (finite weights)
 * (also fx: float32 values with the integers) or int8 (tq_quant_check passes again,
 * positive finite scales). */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "../../src/sim/outfile.c"
#include "../../tools/tinyq/fileio.c"
#include "../../tools/tinyq/model_file.c"
#include "../../tools/tinyq/model.c"

#define GAP ((size_t)256 * 2592)
#define MAX_REST ((size_t)1 << 16)

static uint8_t file_buf[GAP + MAX_REST];
static _Alignas(4) int8_t ws_s8[1 << 20];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    const uint8_t m = data[0];
    const uint8_t *file = data + 1;
    size_t n = size - 1;
    if (m & 1) {
        if (n < 5)
            return 0;
        size_t g = (size_t)data[1] | (size_t)data[2] << 8 | (size_t)data[3] << 16 |
                   (size_t)data[4] << 24;
        uint8_t v = data[5];
        const uint8_t *rest = data + 6;
        size_t rn = n - 5;
        if (rn > MAX_REST)
            rn = MAX_REST;
        if (g > rn)
            g = rn;
        memcpy(file_buf, rest, g);
        memset(file_buf + g, v, GAP);
        memcpy(file_buf + g + GAP, rest + g, rn - g);
        file = file_buf;
        n = rn + GAP;
    }
    char *msg = NULL;
    size_t msg_len = 0;
    FILE *saved = stderr, *cap = open_memstream(&msg, &msg_len);
    FUZZ_CHECK(cap != NULL);
    stderr = cap;
    tqm_model mod;
    memset(&mod, 0, sizeof mod);
    int rc = tqm_load_buffer("infer", &mod, file, n, "in");
    stderr = saved;
    fclose(cap);
    FUZZ_CHECK(rc == 0 || rc == 1);
    if (rc) {
        FUZZ_CHECK(strncmp(msg, "tinyq infer: in: ", 17) == 0 ||
                   strcmp(msg, "tinyq infer: out of memory\n") == 0);
        FUZZ_CHECK(msg_len > 0 && memchr(msg, '\n', msg_len) == msg + msg_len - 1);
        FUZZ_CHECK(mod.params == NULL && mod.s8 == NULL && mod.fx == NULL && !mod.has_f32 &&
                   !mod.has_s8 && !mod.has_fx);
    } else {
        FUZZ_ACCEPTED();
        FUZZ_CHECK(msg_len == 0);
        FUZZ_CHECK(mod.has_f32 + mod.has_s8 == 1 && (!mod.has_fx || mod.has_f32));
        FUZZ_CHECK(mod.action_repeat >= 1 && mod.action_repeat <= 64);
        if (mod.has_f32) {
            for (size_t i = 0; i < TQ_NET_N_PARAMS; i++)
                FUZZ_CHECK(isfinite(mod.params[i]));
        } else {
            const char *what;
            size_t idx;
            FUZZ_CHECK(tq_quant_check(mod.s8, &mod.scales, &what, &idx) == TQ_OK);
            const float sc[5] = {mod.scales.in, mod.scales.h1, mod.scales.h2, mod.scales.h3,
                                 mod.scales.q};
            for (int k = 0; k < 5; k++)
                FUZZ_CHECK(isfinite(sc[k]) && sc[k] > 0.0f);
            if (m & 2) {
                static _Alignas(4) int8_t x[TQ_NET_IN_SIZE];
                int32_t q[TQ_NET_N_ACTIONS];
                FUZZ_CHECK(tq_net_infer_ws_size_s8() <= sizeof ws_s8);
                memset(x, 0, sizeof x);
                FUZZ_CHECK(tq_net_infer_s8(q, ws_s8, mod.s8, x) == TQ_OK);
                int a = tq_net_greedy_s8(q);
                FUZZ_CHECK(a >= 0 && a < TQ_NET_N_ACTIONS);
            }
        }
        tqm_free(&mod);
    }
    free(msg);
    return 0;
}
