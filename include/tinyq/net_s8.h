/* tinyq — the paper's network (net.h) in int8, batch 1 (integer only).
 *
 *   x int8 (4,84,84), scale 1/255, zero point in_zp (-128: q = gray - 128)
 *   conv1 -> ReLU -> h1 int8 (16,20,20)
 *   conv2 -> ReLU -> h2 int16 (32,9,9) = fc1 input 2592, 0..TQ_NET_S8_H2_MAX (zero point 0)
 *   fc1 -> ReLU -> h3 int16 (256), 0..32767 (zero point 0)
 *   fc2 (int16 weights, int64 sums) -> q int32 (5): the sums in units of 2^TQ_S8_ACC16_SHIFT
 *
 * Weights symmetric int8, per output channel for conv1, conv2 and fc1; fc2's weights int16
 * with one scale (so the Q accumulators of the 5 actions share a scale and compare directly:
 * the greedy action is the argmax of q, and Q = q * q_scale, see quant.h). h2, h3 and fc2 are
 * wider than int8 because the greedy action hangs on Q gaps of well under 1 % of Q: int8 h2,
 * h3 or fc2 weights flip it on 1 to several % of the agent's own observations (README, int8
 * section). h2 has 12 bits, the most that keeps fc1's int32 sums exact for any int8 weights:
 * 2592 * 4095 * 127 = 1,348,008,480 < 2^31 (tq_net_s8_check also bounds |bias| + 4095 *
 * sum |w| per row). All parameters sit in
 * one struct of fixed arrays (tq_net_s8): on a microcontroller a const object in flash (tinyq
 * export --format c writes one), on a host filled by tq_quant_net_s8 (quant.h) or read from an
 * exported safetensors file.
 *
 * Memory: the input buffer x (TQ_NET_IN_SIZE bytes, RAM, 4-byte aligned) is consumed: conv1
 * is the only reader of x, so conv2 writes h2 (2592 int16 = 5,184 bytes) over its start and
 * fc1 reads it there. The workspace (tq_net_infer_ws_size_s8() bytes, caller-owned, 4-byte
 * aligned) is [h1 6400][conv scratch], h3 (256 int16) over h1 once conv2 has read it: the
 * scratch holds 2 patches of 256 taps, as int8 (512 bytes, 6,912 in all) or on DSP targets as
 * int16 (1,024 bytes, 7,424 in all: at most TQ_NET_S8_WS_MAX). Peak: x + h1 + scratch, as
 * during conv1 (35,648 bytes with DSP). */
#define TQ_NET_S8_WS_MAX 7424
#define TQ_NET_S8_H2_MAX 4095 /* h2 of the largest calibrated activation (12 bits) */
/* Version of the parameters' meaning: 1 all int8, 2 int16 h3 and fc2 weights, 3 int16 h2 as
 * well. Headers of tinyq export --format c check it at compile time. */
#define TQ_NET_S8_FORMAT 3
#ifndef TINYQ_NET_S8_H
#define TINYQ_NET_S8_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net.h"
#include "tinyq/s8.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_NET_S8_LAYERS 4

/* Every integer parameter of the int8 network (the float scales are in quant.h). */
typedef struct tq_net_s8 {
    int8_t conv1_w[16 * 4 * 8 * 8];  /* (16, 4, 8, 8) */
    int8_t conv2_w[32 * 16 * 4 * 4]; /* (32, 16, 4, 4) */
    int8_t fc1_w[256 * 2592];        /* (256, 2592), columns in (C, H, W) flatten order */
    int16_t fc2_w[5 * 256];          /* (5, 256), -32767..32767 */
    int32_t conv1_b[16], conv2_b[32], fc1_b[256], fc2_b[5];         /* TFLite int32 bias (fc2:
                                                                       product units) */
    int32_t conv1_kb[16], conv2_kb[32], fc1_kb[256], fc2_kb[5];     /* tq_s8_fold_bias */
    int32_t conv1_m[16], conv2_m[32], fc1_m[256];  /* Q31 multipliers of h1, h2, h3 */
    int32_t conv1_s[16], conv2_s[32], fc1_s[256];  /* their shifts */
    int32_t in_zp, h1_zp, h2_zp, h3_zp;            /* zero points of x, h1, h2, h3 (0) */
} tq_net_s8;

/* Bytes of the batch-1 workspace. */
size_t tq_net_infer_ws_size_s8(void);

/* One layer (0 conv1, 1 conv2, 2 fc1, 3 fc2): layer 0 reads x and writes h1 in ws, layer 1
 * writes h2 over x, layer 2 reads it, layer 3 writes q. tq_net_infer_s8 runs the four in
 * order; this entry lets firmware time the layers one by one. ws and x 4-byte aligned
 * (TQ_ASSERT). */
void tq_net_layer_s8(int layer, int32_t *q, /* (5), written by layer 3 only */
                     int8_t *ws,            /* (tq_net_infer_ws_size_s8()) */
                     const tq_net_s8 *m,
                     int8_t *x);            /* (4, 84, 84): read by layer 0, then h2 */

/* Q accumulators of one observation (Q-value a = q[a] * q_scale). x is consumed (h2 lies over
 * it afterwards). TQ_ERR_ARG on NULL or on ws or x not 4-byte aligned; TQ_ERR_RANGE for a
 * network of an earlier format (h2 or h3 zero point not 0, as in a header exported before
 * TQ_NET_S8_FORMAT 3: export it again). */
tq_status tq_net_infer_s8(int32_t *q,         /* (5) */
                          int8_t *ws,         /* (tq_net_infer_ws_size_s8()) */
                          const tq_net_s8 *m,
                          int8_t *x);         /* (4, 84, 84), overwritten */

/* Index of the first largest of the 5 Q accumulators. */
int tq_net_greedy_s8(const int32_t *q /* (5) */);

/* Recomputes the folded biases (*_kb) from the TFLite biases, weights and zero points. */
void tq_net_s8_fold(tq_net_s8 *m);

/* Checks what a loaded network must satisfy for the kernels (zero points of x, h1 in
 * -128..127 and of h2, h3 0, fc1's rows within the int32 bound above, shifts in TQ_S8_SHIFT_MIN..MAX, multipliers 0 or in [2^30, 2^31),
 * int8 weights -127..127 and fc2's -32767..32767, kbias consistent with the biases). Returns TQ_OK or TQ_ERR_RANGE with *what naming the first problem (static
 * text) and *index its element. */
tq_status tq_net_s8_check(const tq_net_s8 *m, const char **what, size_t *index);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_NET_S8_H */
