/* tinyq tests — shared helpers for the network kernels: random fills, error measures and a
 * central finite-difference gradient check. */
#ifndef TINYQ_TESTS_NN_CHECK_H
#define TINYQ_TESTS_NN_CHECK_H

#include <stddef.h>

#include "tinyq/rng.h"

/* x[i] uniform in [lo, hi) from r */
void tqt_fill_uniform(float *x, size_t n, tq_rng *r, float lo, float hi);

/* max_i |got[i] - want[i]| / max(|want[i]|, floor) */
double tqt_max_rel_err(const float *got, const float *want, size_t n, double floor);

/* max_i |got[i] - want[i]| / max_i |want[i]|  (error relative to the tensor's scale) */
double tqt_max_err_vs_scale(const float *got, const float *want, size_t n);

/* Scalar function of the current parameter values, evaluated in double by the caller. */
typedef double (*tqt_loss_fn)(void *ctx);

/* Central differences (L(p+h) - L(p-h)) / 2h for up to max_checks elements of param (picked
 * at random from r when there are more, all otherwise); param is restored. Returns
 * max |fd - analytic| / max(max|analytic|, 1e-6) over the checked elements. */
double tqt_fd_check(float *param, size_t n, const float *analytic, tqt_loss_fn loss, void *ctx,
                    float h, size_t max_checks, tq_rng *r);

#endif /* TINYQ_TESTS_NN_CHECK_H */
