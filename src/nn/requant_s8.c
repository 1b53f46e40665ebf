/* tinyq — TFLite requantization and bias folding (integer only). */
#include "tinyq/config.h"
#include "tinyq/s8.h"

/* gemmlowp SaturatingRoundingDoublingHighMul: (a * b * 2 + 2^31 rounding) >> 32, with the
 * nudge towards away-from-zero and division truncating as C does */
static int32_t srdhm(int32_t a, int32_t b)
{
    if (a == INT32_MIN && b == INT32_MIN)
        return INT32_MAX;
    int64_t ab = (int64_t)a * (int64_t)b;
    int64_t nudge = ab >= 0 ? ((int64_t)1 << 30) : (1 - ((int64_t)1 << 30));
    return (int32_t)((ab + nudge) / ((int64_t)1 << 31));
}

/* gemmlowp RoundingDivideByPOT (e in 0..31); >> of a negative value is arithmetic (GCC,
 * Clang and every target compiler of the project define it so) */
static int32_t rdbpot(int32_t x, int e)
{
    int32_t mask = (int32_t)(((uint32_t)1 << e) - 1u);
    int32_t remainder = x & mask;
    int32_t threshold = (mask >> 1) + (x < 0 ? 1 : 0);
    return (x >> e) + (remainder > threshold ? 1 : 0);
}

int32_t tq_requant_s8(int32_t acc, int32_t mult, int32_t shift)
{
    TQ_ASSERT(shift >= TQ_S8_SHIFT_MIN && shift <= TQ_S8_SHIFT_MAX);
    if (shift > 0) {
        int64_t v = (int64_t)acc * ((int64_t)1 << shift);
        acc = v > INT32_MAX ? INT32_MAX : v < INT32_MIN ? INT32_MIN : (int32_t)v;
    }
    int32_t r = srdhm(acc, mult);
    return shift < 0 ? rdbpot(r, (int)-shift) : r;
}

void tq_s8_fold_bias(int32_t *kbias, const int32_t *bias, const int8_t *w, int32_t in_zp, int m,
                     int k)
{
    TQ_ASSERT(kbias && bias && w && m >= 0 && k >= 0);
    for (int o = 0; o < m; o++) {
        int32_t s = 0;
        for (int i = 0; i < k; i++)
            s += w[(size_t)o * (size_t)k + (size_t)i];
        kbias[o] = bias[o] - in_zp * s;
    }
}
