/* tinyq — conversion between float32 and the fx formats (fixed.h). The one fx file that uses
 * floating point: host side (golden comparisons, model import/export), never called by the
 * integer-only *_fx.c code. */
#include "tinyq/fixed.h"

#include <math.h>

#include "tinyq/config.h"
#include "tinyq/net_fx.h"

static int finite_all(const float *x, size_t n, float *maxabs)
{
    float m = 0.0f;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            return 0;
        float a = fabsf(x[i]);
        m = a > m ? a : m;
    }
    *maxabs = m;
    return 1;
}

static int16_t to16(float x, int e)
{
    /* x * 2^-e exactly in double (float has 24 bits, the scaling is exact), then rounded
     * half away from zero as the integer code does */
    double v = ldexp((double)x, -e);
    double r = v < 0 ? -floor(-v + 0.5) : floor(v + 0.5);
    return (int16_t)(r > TQ_FX16_MAX ? TQ_FX16_MAX : r < TQ_FX16_MIN ? TQ_FX16_MIN : r);
}

tq_status tq_fx16_from_f32(int16_t *dst, int *e, const float *src, size_t n, int bits)
{
    TQ_ASSERT(dst && e && (n == 0 || src) && bits >= 1 && bits <= 15);
    float m;
    if (!finite_all(src, n, &m))
        return TQ_ERR_RANGE;
    const double limit = (double)((1 << bits) - 1);
    int ee;
    if (m == 0.0f) {
        ee = -bits;
    } else {
        /* smallest e with round(m * 2^-e) <= limit: start from frexp and step */
        int fe;
        (void)frexp((double)m, &fe); /* m = f 2^fe, f in [0.5, 1) */
        ee = fe - bits - 1;
        while (floor(ldexp((double)m, -ee) + 0.5) > limit)
            ee++;
        while (ee > TQ_FX_EXP_MIN && floor(ldexp((double)m, -(ee - 1)) + 0.5) <= limit)
            ee--;
    }
    if (ee < TQ_FX_EXP_MIN || ee > TQ_FX_EXP_MAX)
        return TQ_ERR_RANGE;
    for (size_t i = 0; i < n; i++)
        dst[i] = to16(src[i], ee);
    *e = ee;
    return TQ_OK;
}

tq_status tq_fx16_from_f32_at(int16_t *dst, const float *src, size_t n, int e)
{
    TQ_ASSERT(dst && (n == 0 || src));
    float m;
    if (e < TQ_FX_EXP_MIN || e > TQ_FX_EXP_MAX || !finite_all(src, n, &m))
        return TQ_ERR_RANGE;
    for (size_t i = 0; i < n; i++)
        dst[i] = to16(src[i], e);
    return TQ_OK;
}

void tq_fx16_to_f32(float *dst, const int16_t *src, size_t n, int e)
{
    TQ_ASSERT(n == 0 || (dst && src));
    for (size_t i = 0; i < n; i++)
        dst[i] = (float)ldexp((double)src[i], e);
}

void tq_fx32_to_f32(float *dst, const int32_t *src, size_t n, int e)
{
    TQ_ASSERT(n == 0 || (dst && src));
    for (size_t i = 0; i < n; i++)
        dst[i] = (float)ldexp((double)src[i], e);
}

void tq_fx64_to_f32(float *dst, const int64_t *src, size_t n, int e)
{
    TQ_ASSERT(n == 0 || (dst && src));
    for (size_t i = 0; i < n; i++)
        dst[i] = (float)ldexp((double)src[i], e);
}

uint64_t tq_fx_const_from_f32(float x, int frac, uint64_t max)
{
    if (!(x >= 0.0f) || !isfinite(x))
        return 0;
    double v = floor(ldexp((double)x, frac) + 0.5);
    if (v >= (double)max)
        return max;
    return (uint64_t)v;
}

tq_status tq_net_fx_from_f32(int16_t *params, tq_net_fx_scales *scales, const float *params_f32)
{
    TQ_ASSERT(params && scales && params_f32);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        tq_status st = tq_fx16_from_f32(params + t[i].offset, &scales->e[i],
                                        params_f32 + t[i].offset, t[i].count, 14);
        if (st != TQ_OK)
            return st;
    }
    return TQ_OK;
}

void tq_net_fx_to_f32(float *params_f32, const int16_t *params, const tq_net_fx_scales *scales)
{
    TQ_ASSERT(params_f32 && params && scales);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++)
        tq_fx16_to_f32(params_f32 + t[i].offset, params + t[i].offset, t[i].count,
                       scales->e[i]);
}
