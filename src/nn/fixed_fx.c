/* tinyq — fixed-point primitives (fixed.h): saturation, rounding, requantization, integer
 * square root and division. Integer only. All rounding is done on magnitudes held in
 * uint64_t, so no signed overflow and no shift of a negative value can occur. */
#include "tinyq/fixed.h"

#include "tinyq/config.h"

#define I64_MAX_U UINT64_C(0x7fffffffffffffff)
#define DIV_SAT (INT64_C(1) << 62)

int16_t tq_fx_sat16(int64_t x)
{
    return (int16_t)(x > TQ_FX16_MAX ? TQ_FX16_MAX : x < TQ_FX16_MIN ? TQ_FX16_MIN : x);
}

int32_t tq_fx_sat32(int64_t x)
{
    return (int32_t)(x > TQ_FX32_MAX ? TQ_FX32_MAX : x < TQ_FX32_MIN ? TQ_FX32_MIN : x);
}

int16_t tq_fx_add_sat16(int16_t a, int16_t b)
{
    return tq_fx_sat16((int64_t)a + b);
}

int64_t tq_fx_add_sat64(int64_t a, int64_t b)
{
    if (b > 0 && a > INT64_MAX - b)
        return INT64_MAX;
    if (b < 0 && a < -INT64_MAX - b)
        return -INT64_MAX;
    return a + b;
}

int tq_fx_bitlen64(uint64_t x)
{
#if defined(__GNUC__)
    return x ? 64 - __builtin_clzll(x) : 0; /* an instruction, or libgcc's integer __clzdi2 */
#else
    int n = 0;
    while (x) {
        x >>= 1;
        n++;
    }
    return n;
#endif
}

static uint64_t mag(int64_t x)
{
    return x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
}

static int64_t signed_from(uint64_t m, int neg)
{
    if (m > I64_MAX_U)
        m = I64_MAX_U;
    return neg ? -(int64_t)m : (int64_t)m;
}

/* ux * 2^-s rounded by mode, s >= 1 */
static uint64_t round_mag(uint64_t ux, int s, tq_fx_round mode, tq_rng *rng)
{
    uint64_t q = s >= 64 ? 0 : ux >> s;
    uint64_t frac = s >= 64 ? ux : ux & ((UINT64_C(1) << s) - 1);
    if (frac == 0)
        return q;
    if (mode == TQ_FX_ROUND_NEAREST) {
        if (s <= 64 && frac >= (UINT64_C(1) << (s - 1)))
            q++;
        return q;
    }
    TQ_ASSERT(rng);
    uint32_t f32;
    if (s <= 32)
        f32 = (uint32_t)(frac << (32 - s));
    else if (s - 32 < 64)
        f32 = (uint32_t)(frac >> (s - 32));
    else
        f32 = 0;
    if (tq_rng_u32(rng) < f32)
        q++;
    return q;
}

int64_t tq_fx_shift_round(int64_t x, int s, tq_fx_round mode, tq_rng *rng)
{
    const int neg = x < 0;
    const uint64_t ux = mag(x);
    uint64_t r;
    if (ux == 0)
        return 0;
    if (s <= 0) {
        if (s < -63 || ux > (I64_MAX_U >> -s))
            r = I64_MAX_U;
        else
            r = ux << -s;
    } else {
        r = round_mag(ux, s, mode, rng);
    }
    return signed_from(r, neg);
}

int64_t tq_fx_align(int64_t x, int e_from, int e_to, tq_fx_round mode, tq_rng *rng)
{
    long long s = (long long)e_to - e_from;
    s = s > 200 ? 200 : s < -200 ? -200 : s;
    return tq_fx_shift_round(x, (int)s, mode, rng);
}

int16_t tq_fx_mul_sat16(int16_t a, int16_t b, int shift, tq_fx_round mode, tq_rng *rng)
{
    return tq_fx_sat16(tq_fx_shift_round((int64_t)a * b, shift, mode, rng));
}

uint64_t tq_fx_maxabs64(const int64_t *x, size_t n)
{
    TQ_ASSERT(n == 0 || x);
    uint64_t m = 0;
    for (size_t i = 0; i < n; i++) {
        uint64_t a = mag(x[i]);
        m = a > m ? a : m;
    }
    return m;
}

int32_t tq_fx_maxabs16(const int16_t *x, size_t n)
{
    TQ_ASSERT(n == 0 || x);
    int32_t m = 0;
    for (size_t i = 0; i < n; i++) {
        int32_t a = x[i] < 0 ? -(int32_t)x[i] : x[i];
        m = a > m ? a : m;
    }
    return m;
}

int64_t tq_fx_maxabs32(const int32_t *x, size_t n)
{
    TQ_ASSERT(n == 0 || x);
    int64_t m = 0;
    for (size_t i = 0; i < n; i++) {
        int64_t a = x[i] < 0 ? -(int64_t)x[i] : x[i];
        m = a > m ? a : m;
    }
    return m;
}

/* ceil(m * 2^-s) for s >= 0 */
static uint64_t ceil_shift(uint64_t m, int s)
{
    if (s >= 64)
        return m != 0;
    return (m >> s) + ((m & ((UINT64_C(1) << s) - 1)) != 0);
}

int tq_fx_fit_shift(uint64_t maxabs, uint64_t limit)
{
    TQ_ASSERT(limit >= 1);
    if (maxabs == 0)
        return INT32_MIN;
    if (maxabs <= limit) {
        int l = 0;
        while (l < 63 && maxabs <= (limit >> (l + 1)))
            l++;
        return -l;
    }
    int s = tq_fx_bitlen64(maxabs) - tq_fx_bitlen64(limit) - 1;
    if (s < 0)
        s = 0;
    while (ceil_shift(maxabs, s) > limit)
        s++;
    return s;
}

void tq_fx_requant16(int16_t *dst, const int64_t *src, size_t n, int shift, tq_fx_round mode,
                     tq_rng *rng)
{
    TQ_ASSERT(n == 0 || (dst && src));
    if (mode == TQ_FX_ROUND_NEAREST && shift > 0 && shift < 63) {
        /* the common case, inlined: (|x| + half) >> shift is round_mag's nearest */
        const uint64_t half = UINT64_C(1) << (shift - 1);
        for (size_t i = 0; i < n; i++) {
            const int64_t x = src[i];
            const uint64_t q = (mag(x) + half) >> shift;
            const int64_t v = q > TQ_FX16_MAX ? TQ_FX16_MAX : (int64_t)q;
            dst[i] = (int16_t)(x < 0 ? -v : v);
        }
        return;
    }
    for (size_t i = 0; i < n; i++)
        dst[i] = tq_fx_sat16(tq_fx_shift_round(src[i], shift, mode, rng));
}

static int clamp_exp(long long e)
{
    return e < TQ_FX_EXP_MIN ? TQ_FX_EXP_MIN : e > TQ_FX_EXP_MAX ? TQ_FX_EXP_MAX : (int)e;
}

/* the shift that requantizes a tensor of this max to `limit` at exponent e_src; *e_dst gets
 * the resulting exponent (clamped to the valid range, the shift adjusted with it) */
static int auto_shift(uint64_t m, uint64_t limit, int e_src, int *e_dst)
{
    if (m == 0) {
        *e_dst = clamp_exp(e_src);
        return *e_dst - e_src;
    }
    long long e = (long long)e_src + tq_fx_fit_shift(m, limit);
    *e_dst = clamp_exp(e);
    return *e_dst - e_src;
}

int tq_fx_requant16_auto(int16_t *dst, const int64_t *src, size_t n, int e_src,
                         tq_fx_round mode, tq_rng *rng)
{
    int e;
    int s = auto_shift(tq_fx_maxabs64(src, n), TQ_FX16_MAX, e_src, &e);
    tq_fx_requant16(dst, src, n, s, mode, rng);
    return e;
}

int tq_fx_requant32_auto(int32_t *dst, const int64_t *src, size_t n, int e_src,
                         tq_fx_round mode, tq_rng *rng)
{
    TQ_ASSERT(n == 0 || (dst && src));
    int e;
    int s = auto_shift(tq_fx_maxabs64(src, n), TQ_FX32_MAX, e_src, &e);
    for (size_t i = 0; i < n; i++)
        dst[i] = tq_fx_sat32(tq_fx_shift_round(src[i], s, mode, rng));
    return e;
}

void tq_fx_rescale16(int16_t *x, size_t n, int shift, tq_fx_round mode, tq_rng *rng)
{
    TQ_ASSERT(n == 0 || x);
    if (shift == 0)
        return;
    for (size_t i = 0; i < n; i++)
        x[i] = tq_fx_sat16(tq_fx_shift_round(x[i], shift, mode, rng));
}

/* floor(sqrt(x)) for x < 2^32, digit by digit (at most 16 steps), branch-free steps */
static uint32_t isqrt32(uint32_t x)
{
    if (x == 0)
        return 0;
    uint32_t op = x, res = 0, one = UINT32_C(1) << ((tq_fx_bitlen64(x) - 1) & ~1);
    for (; one; one >>= 2) {
        const uint32_t t = res + one;
        const uint32_t take = (uint32_t)0 - (uint32_t)(op >= t); /* all ones or zero */
        op -= t & take;
        res = (res >> 1) + (one & take);
    }
    return res;
}

uint32_t tq_fx_isqrt64(uint64_t x)
{
    const int b = tq_fx_bitlen64(x);
    if (b <= 32)
        return isqrt32((uint32_t)x);
    /* the square root of the top 31-32 bits (16 significant bits), rounded up and scaled:
     * an estimate at most 2^-15 above sqrt(x); one Newton step from above leaves it at most
     * sqrt(x) e^2 / 2 <= 2 above floor(sqrt(x)) and never below; then the exact correction */
    const int k = (b - 31) & ~1; /* even, so sqrt scales by 2^(k/2) */
    uint64_t s = ((uint64_t)isqrt32((uint32_t)(x >> k)) + 1) << (k / 2);
    s = (s + x / s) >> 1;
    if (s > UINT32_MAX)
        s = UINT32_MAX;
    while (s * s > x)
        s--;
    while (s < UINT32_MAX && (s + 1) * (s + 1) <= x)
        s++;
    return (uint32_t)s;
}

uint64_t tq_fx_isqrt64_round(uint64_t x)
{
    uint64_t s = tq_fx_isqrt64(x);
    /* (s + 1/2)^2 = s^2 + s + 1/4 < x  <=>  x - s^2 > s (integers) */
    return x - s * s > s ? s + 1 : s;
}

/* floor(rem / den * 2^nbits) for rem < den, nbits <= 32, by long division */
static uint32_t frac_bits(uint64_t rem, uint64_t den, int nbits)
{
    uint32_t f = 0;
    for (int i = 0; i < nbits; i++) {
        /* rem = 2 rem, without overflow: compare with den - rem */
        f <<= 1;
        if (rem >= den - rem) {
            rem = rem - (den - rem);
            f |= 1;
        } else {
            rem += rem;
        }
    }
    return f;
}

int64_t tq_fx_div_round(int64_t num, uint64_t den, int sh, tq_fx_round mode, tq_rng *rng)
{
    TQ_ASSERT(den >= 1);
    TQ_ASSERT(mode == TQ_FX_ROUND_NEAREST || rng);
    const int neg = num < 0;
    uint64_t un = mag(num);
    if (un == 0)
        return 0;
    if (un > I64_MAX_U)
        un = I64_MAX_U;
    const int L = 63 - tq_fx_bitlen64(un); /* >= 0: un < 2^63 */
    un <<= L;
    uint64_t q = un / den, rem = un % den;
    long long t = (long long)sh - L; /* value = (q + rem/den) * 2^t */
    if (t >= 0) {
        /* more quotient bits by long division; q >= 2^(62 - bitlen(den)) grows past the
         * saturation limit within bitlen(den) + 1 steps */
        for (; t > 0; t--) {
            if (q > (uint64_t)DIV_SAT)
                return neg ? -DIV_SAT : DIV_SAT;
            q <<= 1;
            if (rem >= den - rem) {
                rem = rem - (den - rem);
                q |= 1;
            } else {
                rem += rem;
            }
        }
        if (rem != 0) {
            if (mode == TQ_FX_ROUND_NEAREST) {
                if (rem >= den - rem) /* rem / den >= 1/2 */
                    q++;
            } else if (tq_rng_u32(rng) < frac_bits(rem, den, 32)) {
                q++;
            }
        }
    } else {
        const long long k = -t;
        uint64_t r = k >= 64 ? 0 : q >> k;
        uint64_t fb = k >= 64 ? q : q & ((UINT64_C(1) << k) - 1);
        if (fb != 0 || rem != 0) {
            if (mode == TQ_FX_ROUND_NEAREST) {
                if (k <= 64 && fb >= (UINT64_C(1) << (k - 1)))
                    r++;
            } else {
                uint32_t f32;
                if (k <= 32)
                    f32 = (uint32_t)(fb << (32 - k)) | frac_bits(rem, den, (int)(32 - k));
                else if (k - 32 < 64)
                    f32 = (uint32_t)(fb >> (k - 32));
                else
                    f32 = 0;
                if (tq_rng_u32(rng) < f32)
                    r++;
            }
        }
        q = r;
    }
    if (q > (uint64_t)DIV_SAT)
        q = (uint64_t)DIV_SAT;
    return neg ? -(int64_t)q : (int64_t)q;
}
