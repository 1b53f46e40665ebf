/* tinyq — observation preprocessing (paper eq. 13-15, DESIGN.md "Preprocessing"):
 *   (13) gray = round_half_up(0.299 R + 0.587 G + 0.114 B), computed exactly in integers as
 *        (299 R + 587 G + 114 B + 500) / 1000, stored as uint8;
 *   (14) crop rows 0..83 and columns 6..89 of the 96x96 observation (row 0 = top): 84x84;
 *   (15) a stack of the last 4 frames, oldest first; at reset the first frame fills all 4.
 * The network input is gray / 255 as float32 (tq_frames_to_f32), in (4, 84, 84) order. */
#ifndef TINYQ_PREPROCESS_H
#define TINYQ_PREPROCESS_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_PP_ROW0 0   /* first row kept */
#define TQ_PP_COL0 6   /* first column kept */
#define TQ_PP_H 84     /* rows kept */
#define TQ_PP_W 84     /* columns kept */
#define TQ_PP_FRAME (TQ_PP_H * TQ_PP_W) /* 7056 bytes per preprocessed frame */
#define TQ_PP_STACK 4  /* frames per network input */
/* metadata string naming this preprocessing (model files, shared-contracts.md) */
#define TQ_PP_DESCRIPTION \
    "gray=round_half_up(0.299R+0.587G+0.114B);rows=0..83;cols=6..89;scale=1/255"

/* Eq. 13 for one pixel: (299 r + 587 g + 114 b + 500) / 1000 in integers, 0..255. */
uint8_t tq_gray_u8(uint8_t r, uint8_t g, uint8_t b);

/* Eq. 13 + 14: an (h, w, 3) RGB observation, row 0 at the top, to one 84x84 gray frame.
 * TQ_ERR_ARG unless c == 3, h >= 84 and w >= 90 (the crop must fit). */
tq_status tq_preprocess_frame(uint8_t *frame,     /* (84, 84) out */
                              const uint8_t *rgb, /* (h, w, c) */
                              size_t h, size_t w, size_t c);

/* The stack of eq. 15 as the agent keeps it: the last four frames, oldest first. */
typedef struct tq_frame_stack {
    uint8_t frames[TQ_PP_STACK][TQ_PP_FRAME]; /* [0] oldest .. [3] newest */
} tq_frame_stack;

/* Episode start: frame repeated in all four places. */
void tq_stack_reset(tq_frame_stack *s, const uint8_t *frame /* (84, 84) */);
/* Drops the oldest frame and appends frame as the newest. */
void tq_stack_push(tq_frame_stack *s, const uint8_t *frame /* (84, 84) */);

/* Network input from four frames given oldest first: x[k] = frames[k] / 255 (float). */
void tq_frames_to_f32(float *x,                  /* (4, 84, 84) out */
                      const uint8_t *const *frames); /* (4) pointers to (84, 84) frames */
/* The same floats as tq_frames_to_f32, but a plane whose frame pointer is one of
 * prev_frames is copied from prev_x, the input converted from them (no division: a replay
 * transition's s' shares three frames with its s). x and prev_x must not overlap. */
void tq_frames_to_f32_reuse(float *x,                  /* (4, 84, 84) out */
                            const uint8_t *const *frames,      /* (4) */
                            const float *prev_x,               /* (4, 84, 84) */
                            const uint8_t *const *prev_frames); /* (4): prev_x's frames */
/* Network input of a stack. */
void tq_stack_to_f32(float *x,                  /* (4, 84, 84) out */
                     const tq_frame_stack *s);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_PREPROCESS_H */
