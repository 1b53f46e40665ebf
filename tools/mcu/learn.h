/* tinyq firmware — DQN learn steps in fixed point on recorded transitions, shared by the
 * training firmware (tools/mcu/train.c, Cortex-M4 under QEMU) and its host twin (`tinyq learn`),
 * so `make mcu-check` can compare the two bit for bit. Integer only, no stdio: lines go out
 * through the caller's put().
 *
 * The run (tq_mcu_learn_run): online and target parameters start as the initial fx model,
 * Adam's moments at zero; then for k = 1..steps: batch of `batch` transitions drawn uniformly
 * with replacement (tq_rng_below on the run's PCG32, seeded (seed, stream 11)), their stacks
 * built from the int8 frames (gray - 128) to fx at TQ_NET_FX_OBS_EXP, one tq_net_learn_fx
 * (target forward on s', TD target, online forward and backward, clip, Adam; the same RNG does
 * the stochastic rounding) with tq_net_fx_learn_default_config(), a line
 *   step K loss Q E_LOSS grad_norm G E_NORM
 * and, after every `sync` steps, the target sync (a copy of the parameters and their scales).
 * At the end: FNV-1a 32-bit hashes of the online parameters, the target parameters, Adam's
 * m and r (each block's int16/int32 values as little-endian bytes followed by its 8 exponents
 * as little-endian int32), and the first and last value of every parameter tensor:
 *   hash params H target H adam_m H adam_r H
 *   value TENSOR first Q last Q exp E
 * Every number is a decimal integer (hashes as 8 hex digits), so host and firmware print the
 * same bytes. */
#ifndef TINYQ_MCU_LEARN_H
#define TINYQ_MCU_LEARN_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net_fx.h"

#define TQ_MCU_FRAME 7056 /* 84 * 84 */

/* Recorded transitions: transition t goes from stack s_index[t] to stack s_index[t] + 1 of
 * the stack table (stack i = frames[index[i][0..3]], oldest first). */
typedef struct tq_mcu_learn_data {
    const int8_t (*frames)[TQ_MCU_FRAME]; /* (n_frames, 84*84) gray - 128 */
    const uint16_t (*index)[4];           /* (n_transitions + 1, 4) frame of each stack slot */
    const uint8_t *action;                /* (n_transitions) 0..4 */
    const int16_t *reward;                /* (n_transitions) at e_reward */
    const uint8_t *done;                  /* (n_transitions) 1: terminated, no bootstrap */
    int e_reward;
    int n_transitions;                    /* >= 1 */
    const int16_t *init_params;           /* (TQ_NET_N_PARAMS) */
    const int *init_scales;               /* (TQ_NET_N_TENSORS) exponents */
} tq_mcu_learn_data;

typedef struct tq_mcu_learn_setup {
    int steps;     /* learn steps K, >= 1 */
    int batch;     /* transitions per step, 1..TQ_MAX_BATCH */
    int sync;      /* target sync after every `sync` steps, >= 1 */
    uint64_t seed; /* the run's RNG (sampling and stochastic rounding) */
} tq_mcu_learn_setup;

/* Caller-owned memory (the firmware's static blocks). */
typedef struct tq_mcu_learn_mem {
    int16_t *params, *target, *grads; /* (TQ_NET_N_PARAMS) each */
    int32_t *m, *r;                   /* (TQ_NET_N_PARAMS) each */
    void *ws;                         /* (tq_net_train_ws_size_fx() bytes, 8-byte aligned) */
    int16_t *s, *s_next;              /* (TQ_MAX_BATCH, 4, 84, 84) each */
} tq_mcu_learn_mem;

/* The state a run leaves (for the timing build, which continues from it). */
typedef struct tq_mcu_learn_state {
    tq_net_fx_scales scales, target_scales, g_scales;
    tq_net_fx_opt opt;
    tq_rng rng;
    uint8_t action[TQ_MAX_BATCH], done[TQ_MAX_BATCH];
    int16_t reward[TQ_MAX_BATCH];
} tq_mcu_learn_state;

typedef void (*tq_mcu_put_fn)(const char *line, void *ctx);

/* Sets up the state (parameters, target, Adam at zero, RNG). */
void tq_mcu_learn_begin(tq_mcu_learn_state *st, const tq_mcu_learn_data *d,
                        const tq_mcu_learn_setup *su, const tq_mcu_learn_mem *mem);
/* Draws the next batch into mem->s, mem->s_next and st's action, reward, done. */
void tq_mcu_learn_batch(tq_mcu_learn_state *st, const tq_mcu_learn_data *d, int batch,
                        const tq_mcu_learn_mem *mem);
/* The whole run described above; returns 0, or the failing step's tq_status (a line
 * `error step K status S` is printed). */
int tq_mcu_learn_run(const tq_mcu_learn_data *d, const tq_mcu_learn_setup *su,
                     const tq_mcu_learn_mem *mem, tq_mcu_put_fn put, void *ctx);

/* FNV-1a 32-bit of n bytes continuing from h (start with 2166136261). */
uint32_t tq_mcu_fnv1a(uint32_t h, const void *p, size_t n);
/* decimal of v at p, returns the end (no terminator) */
char *tq_mcu_fmt_i64(char *p, int64_t v);

#endif /* TINYQ_MCU_LEARN_H */
