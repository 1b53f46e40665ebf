/* tinyq program — the golden vectors' inputs (see net_golden.h). */
#include "net_golden.h"

#include "tinyq/net.h"

void tq_golden_params(float *p)
{
    tq_rng r;
    tq_rng_seed(&r, TQ_GOLDEN_SEED, TQ_GOLDEN_STREAM);
    tq_net_init_f32(p, &r);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++)
        if (t[i].ndim == 1)
            for (size_t j = 0; j < t[i].count; j++)
                p[t[i].offset + j] = (float)((int)(j * 37 % 11) - 5) * 0.05f;
}

/* gray level of element i: the top byte of a Knuth multiplicative hash */
static uint8_t golden_level(size_t i, uint32_t salt)
{
    uint32_t h = (uint32_t)i * 2654435761u + salt;
    return (uint8_t)(h >> 24);
}

void tq_golden_gray(uint8_t *g, size_t count, uint32_t salt)
{
    for (size_t i = 0; i < count; i++)
        g[i] = golden_level(i, salt);
}

void tq_golden_input(float *x, uint32_t salt)
{
    for (size_t i = 0; i < (size_t)TQ_GOLDEN_BATCH * TQ_NET_IN_SIZE; i++)
        x[i] = (float)golden_level(i, salt) / 255.0f;
}
