/* tinyq — observation preprocessing (eq. 13-15). */
#include "tinyq/preprocess.h"

#include <string.h>

#include "tinyq/config.h"

uint8_t tq_gray_u8(uint8_t r, uint8_t g, uint8_t b)
{
    /* at most 255000 + 500: fits 32 bits; exact round-half-up of the real-valued formula */
    uint32_t v = 299u * r + 587u * g + 114u * b + 500u;
    return (uint8_t)(v / 1000u);
}

tq_status tq_preprocess_frame(uint8_t *frame, const uint8_t *rgb, size_t h, size_t w, size_t c)
{
    if (frame == NULL || rgb == NULL || c != 3 || h < TQ_PP_ROW0 + TQ_PP_H ||
        w < TQ_PP_COL0 + TQ_PP_W)
        return TQ_ERR_ARG;
    for (size_t y = 0; y < TQ_PP_H; y++) {
        const uint8_t *src = rgb + ((y + TQ_PP_ROW0) * w + TQ_PP_COL0) * 3;
        uint8_t *dst = frame + y * TQ_PP_W;
        for (size_t x = 0; x < TQ_PP_W; x++, src += 3)
            dst[x] = tq_gray_u8(src[0], src[1], src[2]);
    }
    return TQ_OK;
}

void tq_stack_reset(tq_frame_stack *s, const uint8_t *frame)
{
    TQ_ASSERT(s != NULL && frame != NULL);
    for (int k = 0; k < TQ_PP_STACK; k++)
        memcpy(s->frames[k], frame, TQ_PP_FRAME);
}

void tq_stack_push(tq_frame_stack *s, const uint8_t *frame)
{
    TQ_ASSERT(s != NULL && frame != NULL);
    memmove(s->frames[0], s->frames[1], (size_t)(TQ_PP_STACK - 1) * TQ_PP_FRAME);
    memcpy(s->frames[TQ_PP_STACK - 1], frame, TQ_PP_FRAME);
}

static void frame_to_f32(float *restrict o, const uint8_t *restrict f)
{
    for (size_t i = 0; i < TQ_PP_FRAME; i++)
        o[i] = (float)f[i] / 255.0f;
}

void tq_frames_to_f32(float *x, const uint8_t *const *frames)
{
    TQ_ASSERT(x != NULL && frames != NULL);
    for (int k = 0; k < TQ_PP_STACK; k++)
        frame_to_f32(x + (size_t)k * TQ_PP_FRAME, frames[k]);
}

void tq_frames_to_f32_reuse(float *x, const uint8_t *const *frames, const float *prev_x,
                            const uint8_t *const *prev_frames)
{
    TQ_ASSERT(x != NULL && frames != NULL && prev_x != NULL && prev_frames != NULL);
    for (int k = 0; k < TQ_PP_STACK; k++) {
        float *o = x + (size_t)k * TQ_PP_FRAME;
        int j = 0;
        while (j < TQ_PP_STACK && prev_frames[j] != frames[k])
            j++;
        if (j < TQ_PP_STACK)
            memcpy(o, prev_x + (size_t)j * TQ_PP_FRAME, TQ_PP_FRAME * sizeof *o);
        else
            frame_to_f32(o, frames[k]);
    }
}

void tq_stack_to_f32(float *x, const tq_frame_stack *s)
{
    TQ_ASSERT(s != NULL);
    const uint8_t *f[TQ_PP_STACK];
    for (int k = 0; k < TQ_PP_STACK; k++)
        f[k] = s->frames[k];
    tq_frames_to_f32(x, f);
}
