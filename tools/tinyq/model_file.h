/* tinyq program — model files: the network as safetensors (DESIGN.md names) with the
 * __metadata__ of shared-contracts.md: format "pt", tinyq_version, numeric "f32" or "fx",
 * action_repeat, frame_stack "4" and the preprocessing.
 *
 * fx files (numeric "fx"): the eight parameter tensors under their float32 names and shapes
 * with dtype I16 (q, -32767..32767, little-endian), and for each an I32 tensor of shape [1]
 * "<name>_exp" holding its exponent e (-126..127): value = q * 2^e (net_fx.h; tinyq train
 * keeps max |q| of a tensor in [2^12, 2^14)). Metadata "fx_format" repeats this rule. */
#ifndef TINYQ_MODEL_FILE_H
#define TINYQ_MODEL_FILE_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/net_fx.h"

#define MODEL_FX_FORMAT \
    "value=q*2^exp; q=I16 -32767..32767 per tensor; exp=I32 [1] tensor <name>_exp, -126..127"

/* Writes path atomically (temp + rename). 1 on success, 0 with "PATH: reason" in err. */
int model_save(const char *path, const float *params, int action_repeat, char *err,
               size_t errcap);

/* Reads a network file (TQ_NET_N_PARAMS floats into params; untouched on failure) and its
 * action_repeat (1 when the file has no such metadata, e.g. made by PyTorch). 1 on success;
 * 0 with "PATH: reason" in err (unreadable, not the network's tensors/shapes, non-finite,
 * action_repeat not an integer in 1..64). */
int model_load(const char *path, float *params, int *action_repeat, char *err, size_t errcap);

/* An fx network file (format above). 1 on success, 0 with "PATH: reason" in err. */
int model_save_fx(const char *path, const int16_t *q, /* (TQ_NET_N_PARAMS) */
                  const tq_net_fx_scales *s, int action_repeat, char *err, size_t errcap);

/* model_load for either format: params always receives the float32 values (exact for an fx
 * file); for an fx file *numeric = 1 and, when fx is not NULL, fx and scales its integers
 * (*numeric = 0 for a float32 file; numeric may be NULL). An fx file is refused, naming the
 * tensor, for an exponent outside -126..127, an element -32768, or metadata numeric not
 * "fx"; wrong dtypes and shapes as any model file. */
int model_load_ex(const char *path, float *params, /* (TQ_NET_N_PARAMS) */
                  int16_t *fx,                      /* (TQ_NET_N_PARAMS) or NULL */
                  tq_net_fx_scales *scales, int *numeric, int *action_repeat, char *err,
                  size_t errcap);

#endif /* TINYQ_MODEL_FILE_H */
