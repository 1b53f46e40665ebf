/* tinyq program — loading and writing networks in their numeric variants (f32 safetensors,
 * int8 safetensors, C headers), observation stacks, and calibration. Every function prints
 * "tinyq <cmd>: ..." on failure and returns non-zero. */
#ifndef TINYQ_TOOL_MODEL_H
#define TINYQ_TOOL_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net.h"
#include "tinyq/net_fx.h"
#include "tinyq/net_s8.h"
#include "tinyq/quant.h"

#define TQM_STACK_BYTES ((size_t)TQ_NET_IN_SIZE * 4)

/* A network in every form a command may need. */
typedef struct tqm_model {
    int has_f32, has_s8, has_fx;
    float *params;          /* (TQ_NET_N_PARAMS) when has_f32 (an fx file's exact values) */
    int16_t *fx;            /* (TQ_NET_N_PARAMS) when has_fx: an fx file (model_file.h) */
    tq_net_fx_scales fx_scales;
    int action_repeat;      /* of an fx file's metadata (1 otherwise) */
    void *infer_ws_fx;      /* (tq_net_infer_ws_size_fx() bytes) when a command runs fx */
    tq_net_s8 *s8;          /* when has_s8 */
    tq_net_s8_scales scales;
    int nearest;            /* tqm_quantize: round weights to nearest instead of GPTQ */
} tqm_model;

/* Reads observation stacks (N,4,84,84) float32 LE: N >= 1, every value finite and in
 * [0, 1] (gray / 255). *x is malloc()ed. */
int tqm_read_stacks(const char *cmd, float **x, size_t *n, const char *path);

/* Loads path: an F32 network (tinyq's or PyTorch's safetensors), an fx network (tinyq train
 * --numeric fx, tinyq export --numeric fx: has_fx and has_f32, its exact float values) or an
 * int8 network written by tinyq export --numeric s8 --format safetensors (told apart by
 * conv1.weight's dtype). With want_s8 and an F32 file, quantizes it with calibration stacks
 * calib (required then): want_s8 1 with GPTQ weight rounding, TQM_S8_NEAREST with
 * round-to-nearest weights. */
#define TQM_S8_NEAREST 2
int tqm_load(const char *cmd, tqm_model *m, const char *path, int want_s8, const char *calib);
/* The same from a file's bytes (path only names it in messages); no quantization. */
int tqm_load_buffer(const char *cmd, tqm_model *m, const uint8_t *file, size_t size,
                    const char *path);
void tqm_free(tqm_model *m);

/* Quantizes m->params (has_f32) with the stacks (n of them), the int8 weights by GPTQ (quant.h)
 * unless m->nearest; sets has_s8. */
int tqm_quantize(const char *cmd, tqm_model *m, const float *stacks, size_t n);

/* Writers (temporary file + rename: a failed write leaves nothing behind). */
int tqm_save_f32(const char *cmd, const char *path, const float *params);
int tqm_save_s8(const char *cmd, const char *path, const tq_net_s8 *m,
                const tq_net_s8_scales *s);
/* C headers for firmware: `static const tq_net_s8 tq_model_s8` (+ scales as hex floats), or
 * `static const float tq_model_f32[TQ_NET_N_PARAMS]`. */
int tqm_write_c_s8(const char *cmd, const char *path, const tq_net_s8 *m,
                   const tq_net_s8_scales *s, const char *source);
int tqm_write_c_f32(const char *cmd, const char *path, const float *params, const char *source);
/* Observation stacks for firmware as int8 (q = gray - 128): the distinct frames once and a
 * (n, 4) table of frame indices, `static const int8_t tq_obs_frames[F][7056]`,
 * `static const uint16_t tq_obs_index[N][4]`, `#define TQ_OBS_N N`. */
int tqm_write_c_stacks(const char *cmd, const char *path, const float *x, size_t n);

/* Prints one inference line in tinyq infer's format. */
void tqm_print_f32(const float *q);
void tqm_print_s8(const int32_t *q, const tq_net_s8_scales *s, int raw);

#endif /* TINYQ_TOOL_MODEL_H */
