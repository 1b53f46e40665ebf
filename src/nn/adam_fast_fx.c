/* tinyq — the fast host path of the fx Adam update (fx_fast.h; x86-64 only, exec.h's fast
 * kernels). The reference loop (adam_fx.c) spends its time in the exact integer square root
 * (digit by digit, then a 64-bit division) and the exact division with stochastic rounding
 * (a 32-step long division for the fraction). This loop computes the same integers faster:
 *   square root  s = (uint64)sqrt((double)x), then corrected in integers until
 *                s^2 <= x < (s + 1)^2: the exact floor whatever the estimate (x < 2^63, so
 *                (s + 1)^2 < 2^64), rounded as tq_fx_isqrt64_round does;
 *   quotient     V = |num| 2^sh / den is needed as Q = floor(V), F = floor(frac(V) 2^32)
 *                (the reference draws u = tq_rng_u32 when V is not an integer and adds 1 if
 *                u < F; nearest adds 1 if frac(V) >= 1/2, i.e. F >= 2^31) and whether V is an
 *                integer. W = floor(N / D), N = |num| 2^(sh+32) and D = den (for sh + 32 < 0,
 *                N = |num| and D = den 2^-(sh+32)), is Q 2^32 + F; it is estimated in double
 *                and corrected in 128-bit integers until W D <= N < (W + 1) D: exact, and V
 *                is an integer iff F = 0 and N - W D = 0.
 * The FPU supplies only estimates; every result is settled by an exact integer comparison.
 * Where that is not cheap (W >= 2^50, or D would not fit 64 bits) an element takes the
 * reference's own tq_fx_div_round, and a tensor whose shifts are outside -63..62 the whole
 * reference loop. Draws: one tq_rng_u32 exactly where the reference draws one, elements in
 * order, so the RNG ends in the same state. */
#include "fx_fast.h"

#ifdef TQ_HAVE_X86_KERNELS
#include "tinyq/fixed.h"

__extension__ typedef unsigned __int128 u128;

#define I64_MAX_U UINT64_C(0x7fffffffffffffff)

static int shift_ok(int s)
{
    return s >= -63 && s <= 62;
}

/* tq_fx_shift_round(x, s, NEAREST, NULL) for |x| < 2^63 and -63 <= s <= 62, inlined: the
 * same magnitude rule (half up on |x|, left shifts saturating at 2^63 - 1) */
static inline int64_t shift_near(int64_t x, int s)
{
    const uint64_t u = x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
    uint64_t q;
    if (s > 0)
        q = (u + (UINT64_C(1) << (s - 1))) >> s;
    else
        q = u > (I64_MAX_U >> -s) ? I64_MAX_U : u << -s;
    return x < 0 ? -(int64_t)q : (int64_t)q;
}

/* the update's divisor as adam_fx.c forms it */
static inline uint64_t den_of(int32_t rn, int64_t eps_u)
{
    const uint64_t den = (uint64_t)rn + (uint64_t)eps_u;
    return den ? den : 1;
}

static inline int32_t sat32(int64_t x)
{
    return (int32_t)(x > TQ_FX32_MAX ? TQ_FX32_MAX : x < TQ_FX32_MIN ? TQ_FX32_MIN : x);
}

/* tq_fx_isqrt64_round(x) for x < 2^63. The estimate errs by less than 10^-6 before the
 * truncation, so it is floor(sqrt(x)) +- 1: one branch-free step each way settles it (a
 * data-dependent branch would be mispredicted half the time); the loops after it, never
 * taken, keep the result exact whatever the estimate. */
static inline uint64_t isqrt_round(uint64_t x)
{
    uint64_t s = (uint64_t)(int64_t)__builtin_sqrt((double)(int64_t)x);
    s -= s * s > x;
    s += (s + 1) * (s + 1) <= x;
    while (s * s > x)
        s--;
    while ((s + 1) * (s + 1) <= x)
        s++;
    return x - s * s > s ? s + 1 : s;
}

/* The quotient part of tq_fx_div_round(num, den, sh, ., .) for 0 < |num| < 2^62 and
 * 1 <= den < 2^62, e = sh + 32 in -22..64, scale = 2^e: W = Q 2^32 + F into *w and whether V
 * is inexact into *inexact; 0 (nothing written) where this path does not apply */
static inline int quotient(uint64_t *w_out, int *inexact, int64_t num, uint64_t den, int e,
                           double scale)
{
    const uint64_t u = num < 0 ? (uint64_t)0 - (uint64_t)num : (uint64_t)num;
    u128 n;
    uint64_t d;
    if (e >= 0) {
        n = (u128)u << e, d = den; /* < 2^126 */
    } else {
        if (den >> (64 + e))
            return 0;
        n = u, d = den << -e;
    }
    const double wd = (double)(int64_t)u * scale / (double)(int64_t)den;
    if (!(wd < 0x1p50))
        return 0;
    /* relative error below 2^-51, so within 1 of floor(n / d): one branch-free step each
     * way, then loops that are never taken (exact whatever the estimate) */
    uint64_t w = (uint64_t)(int64_t)wd;
    u128 p = (u128)w * d;
    const uint64_t dn = p > n;
    w -= dn, p -= dn * (u128)d;
    const uint64_t up = n - p >= d;
    w += up, p += up * (u128)d;
    while (p > n)
        w--, p -= d;
    while (n - p >= d)
        w++, p += d;
    *w_out = w; /* < 2^51: Q < 2^19, never the reference's saturation at 2^62 */
    *inexact = (uint32_t)w != 0 || n != p;
    return 1;
}

#define CHUNK 256 /* elements per pass pair */
enum { SKIP, FAST, FAST_INEXACT, REF };

int tq_adam_elems_fast_fx(const tq_adam_fx_k *k, int16_t *P, int32_t *M, int32_t *R,
                          const int16_t *G, size_t cnt, tq_rng *rng)
{
    const int e = k->sh + 32;
    if (!shift_ok(k->s_m) || !shift_ok(k->s_g) || !shift_ok(k->s_r) || !shift_ok(k->s_g2) ||
        !shift_ok(k->sm) || !shift_ok(k->sr) || e < -22 || e > 64)
        return 0;
    /* 2^e exactly */
    const double scale = e >= 0 ? (double)(UINT64_C(1) << (e > 63 ? 63 : e)) * (e > 63 ? 2 : 1)
                                : 1.0 / (double)(UINT64_C(1) << -e);
    const int64_t b1 = k->b1, w1 = k->w1;
    const uint64_t b2 = k->b2, w2 = k->w2;
    uint64_t wq[CHUNK];
    unsigned char kind[CHUNK];
    for (size_t i0 = 0; i0 < cnt; i0 += CHUNK) {
        const size_t nc = cnt - i0 < CHUNK ? cnt - i0 : CHUNK;
        /* pass 1, no draws, in three short loops (so that many iterations and their long
         * square root and division latencies overlap): the moments, the roots, the
         * quotients. The reference loop's expressions; magnitudes: b1 |M| < 2^61,
         * w1 |g| < 2^45, R^2 < 2^62, w2 g^2 < 2^60, the working sums < 2^62 (adam_fx.c),
         * den < 2^41 */
        for (size_t j = 0; j < nc; j++) {
            const size_t i = i0 + j;
            const int64_t g = G[i];
            const int64_t mw = shift_near(b1 * M[i], k->s_m) + shift_near(w1 * g, k->s_g);
            const uint64_t ri = (uint64_t)R[i];
            wq[j] = (uint64_t)(shift_near((int64_t)tq_fx_mul_q30(ri * ri, b2), k->s_r) +
                               shift_near((int64_t)(w2 * (uint64_t)(g * g)), k->s_g2));
            M[i] = sat32(shift_near(mw, k->sm));
        }
        for (size_t j = 0; j < nc; j++)
            R[i0 + j] = sat32(shift_near((int64_t)isqrt_round(wq[j]), k->sr));
        for (size_t j = 0; j < nc; j++) {
            const int32_t mi = M[i0 + j];
            int inexact = 0;
            kind[j] = mi == 0 ? SKIP
                      : quotient(&wq[j], &inexact, k->K * mi, den_of(R[i0 + j], k->eps_u), e,
                                 scale)
                          ? (inexact ? FAST_INEXACT : FAST)
                          : REF;
        }
        /* pass 2, in element order: the rounding (the reference's draws), clamp, update */
        for (size_t j = 0; j < nc; j++) {
            const size_t i = i0 + j;
            if (kind[j] == SKIP)
                continue;
            int64_t d;
            if (kind[j] == REF) {
                d = tq_fx_div_round(k->K * M[i], den_of(R[i], k->eps_u), k->sh, k->mode, rng);
            } else {
                const uint32_t f = (uint32_t)wq[j];
                uint64_t q = wq[j] >> 32;
                if (kind[j] == FAST_INEXACT) {
                    if (k->mode == TQ_FX_ROUND_NEAREST)
                        q += f >> 31;
                    else if (tq_rng_u32(rng) < f)
                        q++;
                }
                d = M[i] < 0 ? -(int64_t)q : (int64_t)q;
            }
            d = d > k->dmax ? k->dmax : d < -k->dmax ? -k->dmax : d;
            const int64_t pn = (int64_t)P[i] - d;
            P[i] = (int16_t)(pn > TQ_FX16_MAX ? TQ_FX16_MAX : pn < TQ_FX16_MIN ? TQ_FX16_MIN : pn);
        }
    }
    return 1;
}
#endif
