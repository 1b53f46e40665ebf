/* tinyq — TFLite requantization and bias folding (integer only). */
#include "tinyq/config.h"
#include "tinyq/s8.h"

#include "s8_dot.h"

int32_t tq_requant_s8(int32_t acc, int32_t mult, int32_t shift)
{
    TQ_ASSERT(shift >= TQ_S8_SHIFT_MIN && shift <= TQ_S8_SHIFT_MAX);
    return tq_s8_requant_inline(acc, mult, shift);
}

void tq_s8_fold_bias(int32_t *kbias, const int32_t *bias, const int8_t *w, int32_t in_zp, int m,
                     int k)
{
    TQ_ASSERT(kbias && bias && w && m >= 0 && k >= 0);
    for (int o = 0; o < m; o++) {
        int64_t s = 0;
        for (int i = 0; i < k; i++)
            s += w[(size_t)o * (size_t)k + (size_t)i];
        /* in 64 bits: a bias or zero point read from a file may overflow int32 here; the
         * result wraps to int32 without undefined behaviour, and tq_net_s8_check (which
         * recomputes it in 64 bits) refuses the network */
        int64_t v = (int64_t)bias[o] - (int64_t)in_zp * s;
        kbias[o] = (int32_t)(uint32_t)(uint64_t)v;
    }
}
