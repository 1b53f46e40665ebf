/* tinyq program — model files: the network as safetensors (DESIGN.md names) with the
 * __metadata__ of shared-contracts.md: format "pt", tinyq_version, numeric "f32",
 * action_repeat, frame_stack "4" and the preprocessing. */
#ifndef TINYQ_MODEL_FILE_H
#define TINYQ_MODEL_FILE_H

#include <stddef.h>

/* Writes path atomically (temp + rename). 1 on success, 0 with "PATH: reason" in err. */
int model_save(const char *path, const float *params, int action_repeat, char *err,
               size_t errcap);

/* Reads a network file (TQ_NET_N_PARAMS floats into params; untouched on failure) and its
 * action_repeat (1 when the file has no such metadata, e.g. made by PyTorch). 1 on success;
 * 0 with "PATH: reason" in err (unreadable, not the network's tensors/shapes, non-finite,
 * action_repeat not an integer in 1..64). */
int model_load(const char *path, float *params, int *action_repeat, char *err, size_t errcap);

#endif /* TINYQ_MODEL_FILE_H */
