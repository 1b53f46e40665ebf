/* tinyq tests — the golden vectors' inputs (see net_golden.h). */
#include "net_golden.h"

#include <stddef.h>

#include "tinyq/net.h"

void tqt_golden_params(float *p)
{
    tq_rng r;
    tq_rng_seed(&r, TQT_GOLDEN_SEED, TQT_GOLDEN_STREAM);
    tq_net_init_f32(p, &r);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++)
        if (t[i].ndim == 1)
            for (size_t j = 0; j < t[i].count; j++)
                p[t[i].offset + j] = (float)((int)(j * 37 % 11) - 5) * 0.05f;
}

void tqt_golden_input(float *x, uint32_t salt)
{
    for (size_t i = 0; i < (size_t)TQT_GOLDEN_BATCH * TQ_NET_IN_SIZE; i++) {
        uint32_t h = (uint32_t)i * 2654435761u + salt;
        x[i] = (float)(h >> 24) / 255.0f;
    }
}
