/* tinyq — float32 ReLU forward and backward. Written as selects so GCC vectorises them. */
#include "tinyq/act.h"

#include "tinyq/config.h"

void tq_relu_forward_f32(float *y, const float *x, size_t count)
{
    TQ_ASSERT(count == 0 || (y && x));
    for (size_t i = 0; i < count; i++)
        y[i] = x[i] > 0.0f ? x[i] : 0.0f;
}

void tq_relu_backward_f32(float *dx, const float *dy, const float *y, size_t count)
{
    TQ_ASSERT(count == 0 || (dx && dy && y));
    for (size_t i = 0; i < count; i++)
        dx[i] = y[i] > 0.0f ? dy[i] : 0.0f;
}
