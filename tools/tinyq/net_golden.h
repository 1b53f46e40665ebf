/* tinyq program — the inputs of the network golden vectors (tools/golden/gen_net_golden.py),
 * rebuilt in C: parameters from PCG32 + Xavier with the generator's bias pattern, and the
 * hashed observation batches. tests/data/net_golden.* holds PyTorch's results on them; the
 * tests (test_net, test_net_fx) and `tinyq bench fx` (its golden part) use them. */
#ifndef TINYQ_NET_GOLDEN_H
#define TINYQ_NET_GOLDEN_H

#include <stddef.h>
#include <stdint.h>

#define TQ_GOLDEN_SEED 1234
#define TQ_GOLDEN_STREAM 7
#define TQ_GOLDEN_SALT2 2654435769u
#define TQ_GOLDEN_BATCH 32

/* the generator's parameter block (TQ_NET_N_PARAMS floats) */
void tq_golden_params(float *p);
/* the first count gray levels (0..255) of the generator's hashed observations for a salt
 * (0: s, TQ_GOLDEN_SALT2: s'); element i is the same whatever count */
void tq_golden_gray(uint8_t *g, size_t count, uint32_t salt);
/* the generator's batch (TQ_GOLDEN_BATCH, 4, 84, 84) for a salt: the gray levels / 255 */
void tq_golden_input(float *x, uint32_t salt);

#endif /* TINYQ_NET_GOLDEN_H */
