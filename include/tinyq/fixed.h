/* tinyq — fixed-point (fx) formats and integer primitives: saturation, rounding, shifts,
 * requantization, integer square root and division.
 *
 * ---- Formats --------------------------------------------------------------------------------
 * Every fx tensor is an array of integers q plus ONE power-of-two exponent e for the whole
 * tensor (per-tensor "block floating point"): real value = q * 2^e. The exponent is an int in
 * TQ_FX_EXP_MIN..TQ_FX_EXP_MAX.
 *
 *   fx16  int16_t, q in -32767..32767 (symmetric: -32768 is never produced, so negation and
 *         |q| never overflow and a product of two fx16 is below 2^30 in magnitude).
 *         Storage of parameters, activations, gradients, Q-values, TD targets, rewards.
 *   fx32  int32_t, q in -(2^31-1)..2^31-1. Adam's moments (m and r = sqrt(v), nn_fx.h),
 *         losses.
 *   wide  int64_t with the exponent of its inputs' product (e_a + e_b): the exact result of a
 *         GEMM, convolution or dense layer before it is requantized to fx16. Sums of up to
 *         2^32 products of two fx16 values cannot overflow it (2^32 * 2^30 < 2^63).
 *
 * Scalar constants of the fx configurations (discount, learning rate, ...) are unsigned
 * fixed-point numbers with a fixed binary point, named by suffix: _q30 = value * 2^30,
 * _q32 = value * 2^32, _q16 = value * 2^16, _q60 = value * 2^60.
 *
 * ---- Rounding ----------------------------------------------------------------------------------
 * Every narrowing (a right shift, a division, a requantization) rounds one of two ways:
 *   TQ_FX_ROUND_NEAREST     to the nearest integer, ties away from zero (symmetric in sign);
 *                           error at most 1/2 unit of the result.
 *   TQ_FX_ROUND_STOCHASTIC  down or up at random, up with probability equal to the dropped
 *                           fraction (quantized to 2^-32), so the result is unbiased: its
 *                           expectation is the exact value to within 2^-32 units. Draws one
 *                           tq_rng_u32 from the caller's RNG per rounded value whose dropped
 *                           fraction is nonzero; the same seed gives the same bits everywhere.
 * Rounding acts on the magnitude (sign-magnitude), so both modes are symmetric under negation.
 * Left shifts (negative right-shift counts) are exact unless they overflow; they saturate.
 *
 * ---- Requantization (the scale-update rule for activations and gradients) ---------------------
 * A wide or fx32 tensor becomes fx16 with the exponent chosen from the tensor itself: the
 * smallest e_dst such that ceil(max|x| * 2^(e_src - e_dst)) <= 32767, i.e. the largest value
 * uses the full 15 bits and no rounding mode can saturate (tq_fx_requant16_auto). Recomputed
 * at every call; an activation's exponent therefore depends on the whole batch.
 *
 * No function here has undefined behaviour for any argument value: no signed overflow, no
 * shift by the width or more. Right shifts of negative values are avoided (sign-magnitude). */
#ifndef TINYQ_FIXED_H
#define TINYQ_FIXED_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/rng.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_FX16_MAX 32767
#define TQ_FX16_MIN (-32767)
#define TQ_FX32_MAX 2147483647
#define TQ_FX32_MIN (-2147483647)
/* Valid tensor exponents (a float32 normal spans about 2^-126..2^127). */
#define TQ_FX_EXP_MIN (-126)
#define TQ_FX_EXP_MAX 127

typedef enum tq_fx_round {
    TQ_FX_ROUND_NEAREST = 0,   /* ties away from zero; rng unused (may be NULL) */
    TQ_FX_ROUND_STOCHASTIC = 1 /* unbiased; rng required */
} tq_fx_round;

/* ---- saturation and saturating arithmetic ------------------------------------------------- */

/* x clamped to TQ_FX16_MIN..TQ_FX16_MAX / TQ_FX32_MIN..TQ_FX32_MAX. */
int16_t tq_fx_sat16(int64_t x);
int32_t tq_fx_sat32(int64_t x);
/* Saturating a + b in fx16 (same exponent). */
int16_t tq_fx_add_sat16(int16_t a, int16_t b);
/* Saturating a + b of int64 values (clamped to +-(2^63-1)). */
int64_t tq_fx_add_sat64(int64_t a, int64_t b);
/* fx16 product a * b * 2^-shift, rounded by mode, saturated to fx16: for a at exponent e_a
 * and b at e_b the result is at exponent e_a + e_b + shift. shift in -64..127. */
int16_t tq_fx_mul_sat16(int16_t a, int16_t b, int shift, tq_fx_round mode, tq_rng *rng);

/* ---- shifts and rounding ----------------------------------------------------------------------- */

/* x * 2^-s rounded by mode (s > 0) or x * 2^-s exactly, saturated to +-(2^63-1) (s <= 0).
 * Any int s. */
int64_t tq_fx_shift_round(int64_t x, int s, tq_fx_round mode, tq_rng *rng);
/* x * 2^(e_from - e_to): a value moved from exponent e_from to e_to (tq_fx_shift_round). */
int64_t tq_fx_align(int64_t x, int e_from, int e_to, tq_fx_round mode, tq_rng *rng);
/* Number of significant bits of x (0 for 0, 64 for 2^63 and above). */
int tq_fx_bitlen64(uint64_t x);
/* max_i |x[i]| (as unsigned, so |INT64_MIN| is representable). */
uint64_t tq_fx_maxabs64(const int64_t *x, /* (n) */
                        size_t n);
int32_t tq_fx_maxabs16(const int16_t *x, /* (n) */
                       size_t n);
int64_t tq_fx_maxabs32(const int32_t *x, /* (n) */
                       size_t n);

/* ---- requantization ------------------------------------------------------------------------------ */

/* Smallest shift s with ceil(maxabs * 2^-s) <= limit (limit >= 1); 0 shifts right, <0 left.
 * For maxabs == 0 returns INT32_MIN (any exponent fits: the caller picks one). */
int tq_fx_fit_shift(uint64_t maxabs, uint64_t limit);
/* dst[i] = sat16(round(src[i] * 2^-shift)). */
void tq_fx_requant16(int16_t *dst,       /* (n) */
                     const int64_t *src, /* (n) */
                     size_t n, int shift, tq_fx_round mode, tq_rng *rng);
/* src (wide, exponent e_src) to fx16 with the exponent chosen by the rule above; returns it.
 * An all-zero src keeps e_src (clamped to the valid range); an exponent below TQ_FX_EXP_MIN
 * is raised to it (values lose low bits), one above TQ_FX_EXP_MAX lowered (values saturate).
 * dst may not overlap src. */
int tq_fx_requant16_auto(int16_t *dst,       /* (n) */
                         const int64_t *src, /* (n) */
                         size_t n, int e_src, tq_fx_round mode, tq_rng *rng);
/* The same into fx32 (limit 2^31-1 instead of 32767). */
int tq_fx_requant32_auto(int32_t *dst,       /* (n) */
                         const int64_t *src, /* (n) */
                         size_t n, int e_src, tq_fx_round mode, tq_rng *rng);
/* In-place change of exponent of an fx16 tensor (e -> e + shift, values * 2^-shift), rounded
 * by mode and saturated. */
void tq_fx_rescale16(int16_t *x, /* (n) */
                     size_t n, int shift, tq_fx_round mode, tq_rng *rng);

/* ---- integer square root and division ------------------------------------------------------------ */

/* floor(sqrt(x)), exact for every x. Method: the digit-by-digit binary method (a shift, a
 * compare and a subtraction per result bit) on the top 31-32 bits of x gives 16 bits, one
 * Newton step s = (s + x / s) / 2 from above doubles them, and a final check against s^2 and
 * (s+1)^2 makes the result exact (the Newton step leaves it at most 2 above). */
uint32_t tq_fx_isqrt64(uint64_t x);
/* sqrt(x) rounded to nearest (error at most 1/2): floor, plus one if x - s^2 > s. */
uint64_t tq_fx_isqrt64_round(uint64_t x);
/* round(num * 2^sh / den) by mode, saturated to +-(2^62). den >= 1, any num and sh.
 * Method: num's magnitude is normalized to 63 bits (exact left shift), one 64-by-64-bit
 * unsigned division gives quotient and remainder, then the quotient is shifted into place:
 * the bits shifted out plus "remainder nonzero" decide the rounding exactly. The quotient
 * keeps at least 63 - bitlen(den) significant bits before rounding, so for den < 2^40 (every
 * use in tinyq) the result is the exactly rounded quotient: error <= 1/2 unit (nearest) or
 * unbiased to 2^-32 (stochastic, the fraction truncated to 32 bits). For larger den the
 * result is within 2^(bitlen(den) - 63) relative of exact. */
int64_t tq_fx_div_round(int64_t num, uint64_t den, int sh, tq_fx_round mode, tq_rng *rng);

/* ---- float conversion (src/nn/fixed_convert.c: host side and firmware with an FPU only;
 * the integer-only core never calls these) ------------------------------------------------- */

/* fx16 from float with the smallest exponent at which max|src| * 2^-e rounds to at most
 * 2^bits - 1 (bits in 1..15: 15 for activations, 14 for parameters: one bit of headroom),
 * rounded to nearest. An all-zero src gets exponent -bits (any works).
 * TQ_ERR_RANGE (dst untouched) for a non-finite value or one whose exponent is out of range. */
tq_status tq_fx16_from_f32(int16_t *dst,     /* (n) */
                           int *e,           /* scalar out: exponent */
                           const float *src, /* (n) */
                           size_t n, int bits);
/* fx16 from float at a given exponent (round to nearest, saturate). TQ_ERR_RANGE for a
 * non-finite value or e out of range. */
tq_status tq_fx16_from_f32_at(int16_t *dst,     /* (n) */
                              const float *src, /* (n) */
                              size_t n, int e);
/* float from fx16 / fx32 / wide (exact for fx16 and fx32 when the result is normal). */
void tq_fx16_to_f32(float *dst,         /* (n) */
                    const int16_t *src, /* (n) */
                    size_t n, int e);
void tq_fx32_to_f32(float *dst,         /* (n) */
                    const int32_t *src, /* (n) */
                    size_t n, int e);
void tq_fx64_to_f32(float *dst,         /* (n) */
                    const int64_t *src, /* (n) */
                    size_t n, int e);
/* A fixed-binary-point constant: round(x * 2^frac) clamped to 0..max (for _q30, _q32 etc.
 * config fields). x must be finite and >= 0 (else 0). */
uint64_t tq_fx_const_from_f32(float x, int frac, uint64_t max);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_FIXED_H */
