/* tinyq tests — shared helpers for the network kernels (see nn_check.h). */
#include "nn_check.h"

#include <math.h>

void tqt_fill_uniform(float *x, size_t n, tq_rng *r, float lo, float hi)
{
    for (size_t i = 0; i < n; i++)
        x[i] = lo + (hi - lo) * tq_rng_f32(r);
}

double tqt_max_rel_err(const float *got, const float *want, size_t n, double floor)
{
    double worst = 0.0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)got[i] - (double)want[i]);
        double s = fabs((double)want[i]);
        double e = d / (s > floor ? s : floor);
        if (!(e <= worst)) /* also catches NaN */
            worst = isnan(e) ? INFINITY : e;
    }
    return worst;
}

double tqt_max_err_vs_scale(const float *got, const float *want, size_t n)
{
    double scale = 0.0, worst = 0.0;
    for (size_t i = 0; i < n; i++) {
        double s = fabs((double)want[i]);
        if (s > scale)
            scale = s;
        double d = fabs((double)got[i] - (double)want[i]);
        if (!(d <= worst))
            worst = isnan(d) ? INFINITY : d;
    }
    return worst / (scale > 1e-30 ? scale : 1e-30);
}

double tqt_fd_check(float *param, size_t n, const float *analytic, tqt_loss_fn loss, void *ctx,
                    float h, size_t max_checks, tq_rng *r)
{
    double scale = 1e-6, worst = 0.0;
    for (size_t i = 0; i < n; i++)
        if (fabs((double)analytic[i]) > scale)
            scale = fabs((double)analytic[i]);
    size_t checks = n < max_checks ? n : max_checks;
    for (size_t c = 0; c < checks; c++) {
        size_t i = n <= max_checks ? c : (size_t)tq_rng_below(r, (uint32_t)n);
        float keep = param[i];
        param[i] = keep + h;
        double lp = loss(ctx);
        param[i] = keep - h;
        double lm = loss(ctx);
        param[i] = keep;
        /* the step actually taken in float, not the nominal h */
        double step = (double)(keep + h) - (double)(keep - h);
        double fd = (lp - lm) / step;
        double e = fabs(fd - (double)analytic[i]) / scale;
        if (!(e <= worst))
            worst = isnan(e) ? INFINITY : e;
    }
    return worst;
}
