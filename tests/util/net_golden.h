/* tinyq tests — the inputs of the network golden vectors (tools/golden/gen_net_golden.py),
 * rebuilt in C: parameters from PCG32 + Xavier with the generator's bias pattern, and the
 * hashed observation batches. tests/data/net_golden.* holds PyTorch's results on them. */
#ifndef TINYQ_TESTS_NET_GOLDEN_H
#define TINYQ_TESTS_NET_GOLDEN_H

#include <stdint.h>

#define TQT_GOLDEN_SEED 1234
#define TQT_GOLDEN_STREAM 7
#define TQT_GOLDEN_SALT2 2654435769u
#define TQT_GOLDEN_BATCH 32

/* the generator's parameter block (TQ_NET_N_PARAMS floats) */
void tqt_golden_params(float *p);
/* the generator's batch (TQT_GOLDEN_BATCH, 4, 84, 84) for a salt (0: s, SALT2: s') */
void tqt_golden_input(float *x, uint32_t salt);

#endif /* TINYQ_TESTS_NET_GOLDEN_H */
