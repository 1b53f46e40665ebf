/* tinyq — fx ReLU forward and backward (nn_fx.h). Integer only. */
#include "tinyq/nn_fx.h"

#include "tinyq/config.h"

void tq_relu_forward_fx(int16_t *y, const int16_t *x, size_t count)
{
    TQ_ASSERT(count == 0 || (y && x));
    for (size_t i = 0; i < count; i++)
        y[i] = x[i] > 0 ? x[i] : 0;
}

void tq_relu_wide_fx(int64_t *x, size_t count)
{
    TQ_ASSERT(count == 0 || x);
    for (size_t i = 0; i < count; i++)
        x[i] = x[i] > 0 ? x[i] : 0;
}

void tq_relu_backward_fx(int16_t *dx, const int16_t *dy, const int16_t *y, size_t count)
{
    TQ_ASSERT(count == 0 || (dx && dy && y));
    for (size_t i = 0; i < count; i++)
        dx[i] = y[i] > 0 ? dy[i] : 0;
}
