/* tinyq program — recorded transitions and an fx model for the training firmware
 * (tools/mcu/train.c) and its host twin (`tinyq learn`, tools/mcu/learn.h). Every function
 * prints "tinyq <cmd>: ..." on failure and returns non-zero. */
#ifndef TINYQ_TOOL_LEARN_DATA_H
#define TINYQ_TOOL_LEARN_DATA_H

#include <stddef.h>
#include <stdint.h>

#include "../mcu/learn.h"

/* The CSV header of tinyq rollout, the only trajectory format read. */
#define TQL_TRAJECTORY_HEADER "step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated"

typedef struct tql_data {
    int n;                            /* transitions */
    int8_t (*frames)[TQ_MCU_FRAME];   /* (4 (n + 1), 84*84): every stack's frames, gray - 128 */
    uint16_t (*index)[4];             /* (n + 1, 4): index[i][k] = 4 i + k */
    uint8_t *action, *done;           /* (n) */
    int16_t *reward;                  /* (n) at e_reward */
    int e_reward;
    int16_t *params;                  /* (TQ_NET_N_PARAMS) the initial fx model */
    tq_net_fx_scales scales;
    int synthetic;                    /* 1: no trajectory (actions t mod 5, rewards 0) */
} tql_data;

/* From n_stacks observation stacks (tinyq rollout --stacks: step 0 = the reset) and the
 * rollout's CSV at traj_path (one row per step: transition t = stack t-1 -> stack t, action,
 * reward, done = terminated): exactly n_stacks - 1 rows are required, of consecutive steps
 * (a slice of a rollout: rows of steps s..s+n-1 with the stacks of steps s-1..s+n-1). traj_path NULL: the
 * stacks as consecutive transitions with action t mod 5, reward 0, not done (timing only).
 * stacks_path names the stacks in messages. params_f32 becomes the fx model
 * (tq_net_fx_from_f32). */
int tql_prepare(const char *cmd, tql_data *d, const float *params_f32, const float *stacks,
                size_t n_stacks, const char *stacks_path, const char *traj_path);
void tql_free(tql_data *d);
/* The view learn.h runs on. */
tq_mcu_learn_data tql_view(const tql_data *d);

/* train_data.h for the firmware (temporary file + rename): TQ_TR_N, TQ_TR_STEPS,
 * TQ_TR_BATCH, TQ_TR_SYNC, TQ_TR_SEED, TQ_TR_E_REWARD, tq_tr_action, tq_tr_reward,
 * tq_tr_done, tq_tr_init_scales, tq_tr_init_params. The frames go in a separate header
 * (tqm_write_c_stacks). */
int tql_write_header(const char *cmd, const char *path, const tql_data *d,
                     const tq_mcu_learn_setup *su, const char *source);

/* The learn.h run on the host, its lines on stdout. */
int tql_run_host(const char *cmd, const tql_data *d, const tq_mcu_learn_setup *su);

#endif /* TINYQ_TOOL_LEARN_DATA_H */
