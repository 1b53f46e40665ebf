/* tinyq — Xavier-uniform initialisation (eq. 50). */
#include "tinyq/init.h"

#include <math.h>

#include "tinyq/config.h"

void tq_xavier_uniform_f32(float *w, size_t count, int fan_in, int fan_out, tq_rng *rng)
{
    TQ_ASSERT((count == 0 || w) && rng && fan_in >= 1 && fan_out >= 1);
    const float a = sqrtf(6.0f / (float)(fan_in + fan_out));
    for (size_t i = 0; i < count; i++) {
        float u = tq_rng_f32(rng);
        w[i] = (2.0f * u - 1.0f) * a; /* 2u - 1 is exact for 24-bit u */
    }
}
