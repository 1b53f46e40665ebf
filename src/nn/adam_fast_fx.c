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
#include <string.h>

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

/* ---- pass 1 on 4 elements at a time (AVX2, int64 lanes) ----------------------------------------
 * The same integers as the scalar loops below: products by _mm256_mul_epi32 / _mm256_mul_epu32
 * (exact 32 x 32 -> 64: every factor here fits 32 bits, see the magnitudes below), the
 * shifts and saturations lane by lane. The square root and quotient estimates are doubles
 * formed from the integers (x = hi 2^32 + lo, each half exact, one rounding), so:
 *   root   |sqrt_est - sqrt(x)| < 2^-20 for x < 2^62, so round(sqrt_est) is floor(sqrt(x)) or
 *          one more; one step each way, then a check of s^2 <= x < (s + 1)^2 on all lanes
 *          (a lane that fails, which the bound excludes, would go to the scalar code);
 *   quotient  wd = u 2^e / den errs by at most 2^-51 relatively, so for wd < 2^50 by at most
 *          1/4: round(wd) is W or W + 1, the remainder r = N - w D is in [-D, D) and, with
 *          D < 2^63, exact in int64 arithmetic modulo 2^64 (N mod 2^64 - (w D mod 2^64)):
 *          one step each way gives W and r exactly. Lanes with wd >= 2^50 or den 2^-e >= 2^63
 *          go to the reference's tq_fx_div_round (kind REF). */
#include <immintrin.h>
#define TGT __attribute__((target("avx2")))
typedef __m256i v4;

static TGT inline v4 v_set(int64_t x)
{
    return _mm256_set1_epi64x(x);
}

/* |x| and the lanes' sign masks, |x| < 2^63 */
static TGT inline v4 v_abs(v4 x, v4 *neg)
{
    *neg = _mm256_cmpgt_epi64(_mm256_setzero_si256(), x);
    return _mm256_sub_epi64(_mm256_xor_si256(x, *neg), *neg);
}

static TGT inline v4 v_signed(v4 u, v4 neg)
{
    return _mm256_sub_epi64(_mm256_xor_si256(u, neg), neg);
}

/* shift_near on 4 lanes */
static TGT inline v4 v_shift_near(v4 x, int s)
{
    v4 neg;
    const v4 u = v_abs(x, &neg);
    v4 q;
    if (s > 0) {
        q = _mm256_srl_epi64(_mm256_add_epi64(u, v_set((int64_t)1 << (s - 1))),
                             _mm_cvtsi32_si128(s));
    } else {
        const v4 over = _mm256_cmpgt_epi64(u, v_set((int64_t)(I64_MAX_U >> -s)));
        q = _mm256_blendv_epi8(_mm256_sll_epi64(u, _mm_cvtsi32_si128(-s)), v_set(INT64_MAX),
                               over);
    }
    return v_signed(q, neg);
}

static TGT inline v4 v_sat32(v4 x)
{
    const v4 hi = v_set(TQ_FX32_MAX), lo = v_set(TQ_FX32_MIN);
    x = _mm256_blendv_epi8(x, hi, _mm256_cmpgt_epi64(x, hi));
    return _mm256_blendv_epi8(x, lo, _mm256_cmpgt_epi64(lo, x));
}

/* 4 int32 to int64 lanes and back (the values fit int32) */
static TGT inline v4 v_load32(const int32_t *p)
{
    return _mm256_cvtepi32_epi64(_mm_loadu_si128((const __m128i *)(const void *)p));
}

static TGT inline void v_store32(int32_t *p, v4 x)
{
    const v4 idx = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    _mm_storeu_si128((__m128i *)(void *)p,
                     _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(x, idx)));
}

/* lanes as doubles: exact below 2^52; x < 2^63 rounded once above */
static TGT inline __m256d v_to_double(v4 x)
{
    const v4 magic = v_set(0x4330000000000000); /* 2^52 */
    const __m256d two52 = _mm256_set1_pd(0x1p52);
    const __m256d hi = _mm256_sub_pd(
        _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64(x, 32), magic)), two52);
    const __m256d lo = _mm256_sub_pd(
        _mm256_castsi256_pd(_mm256_or_si256(_mm256_and_si256(x, v_set(0xffffffff)), magic)),
        two52);
    return _mm256_add_pd(_mm256_mul_pd(hi, _mm256_set1_pd(0x1p32)), lo);
}

/* round(y) for 0 <= y < 2^51 */
static TGT inline v4 v_round(__m256d y)
{
    const __m256d r = _mm256_add_pd(y, _mm256_set1_pd(0x1p52));
    return _mm256_sub_epi64(_mm256_castpd_si256(r), v_set(0x4330000000000000));
}

/* x y mod 2^64 */
static TGT inline v4 v_mullo(v4 x, v4 y)
{
    const v4 cross = _mm256_add_epi64(_mm256_mul_epu32(_mm256_srli_epi64(x, 32), y),
                                      _mm256_mul_epu32(x, _mm256_srli_epi64(y, 32)));
    return _mm256_add_epi64(_mm256_mul_epu32(x, y), _mm256_slli_epi64(cross, 32));
}

static TGT inline int v_mask(v4 m)
{
    return _mm256_movemask_pd(_mm256_castsi256_pd(m));
}

/* pass 2b for elements i .. i+3: d = +-(Q + (u < F)) (REF: the reference's quotient, SKIP:
 * no update), clamped to +-dmax, P = sat16(P - d) */
static TGT void v_update(const tq_adam_fx_k *k, int16_t *P, const int32_t *M, const uint64_t *wq,
                         const uint32_t *draw, const int64_t *dref, const unsigned char *kind)
{
    uint32_t kinds;
    memcpy(&kinds, kind, 4);
    const v4 kv = _mm256_cvtepu8_epi64(_mm_cvtsi32_si128((int)kinds));
    const v4 w = _mm256_loadu_si256((const __m256i *)(const void *)wq);
    const v4 u = _mm256_cvtepu32_epi64(_mm_loadu_si128((const __m128i *)(const void *)draw));
    const v4 f = _mm256_and_si256(w, v_set(0xffffffff));
    v4 q = _mm256_sub_epi64(_mm256_srli_epi64(w, 32), _mm256_cmpgt_epi64(f, u)); /* + (u < F) */
    const v4 neg = _mm256_cmpgt_epi64(_mm256_setzero_si256(), v_load32(M));
    v4 d = v_signed(q, neg);
    d = _mm256_blendv_epi8(d, _mm256_loadu_si256((const __m256i *)(const void *)dref),
                           _mm256_cmpeq_epi64(kv, v_set(REF)));
    const v4 dmax = v_set(k->dmax), dmin = v_set(-k->dmax);
    d = _mm256_blendv_epi8(d, dmax, _mm256_cmpgt_epi64(d, dmax));
    d = _mm256_blendv_epi8(d, dmin, _mm256_cmpgt_epi64(dmin, d));
    const v4 p = _mm256_cvtepi16_epi64(_mm_loadl_epi64((const __m128i *)(const void *)P));
    v4 pn = _mm256_sub_epi64(p, d);
    const v4 hi = v_set(TQ_FX16_MAX), lo = v_set(TQ_FX16_MIN);
    pn = _mm256_blendv_epi8(pn, hi, _mm256_cmpgt_epi64(pn, hi));
    pn = _mm256_blendv_epi8(pn, lo, _mm256_cmpgt_epi64(lo, pn));
    pn = _mm256_blendv_epi8(pn, p, _mm256_cmpeq_epi64(kv, v_set(SKIP))); /* untouched */
    const v4 idx = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    const __m128i p32 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(pn, idx));
    _mm_storel_epi64((__m128i *)(void *)P, _mm_packs_epi32(p32, p32)); /* in int16 range */
}

/* the moments of elements i .. i+3: M updated, v (the root's argument) into vw */
static TGT void v_moments(const tq_adam_fx_k *k, int32_t *M, const int32_t *R,
                          const int16_t *G, uint64_t *vw)
{
    const v4 g = _mm256_cvtepi16_epi64(_mm_loadl_epi64((const __m128i *)(const void *)G));
    const v4 m = v_load32(M), r = v_load32(R);
    const v4 mw = _mm256_add_epi64(v_shift_near(_mm256_mul_epi32(v_set(k->b1), m), k->s_m),
                                   v_shift_near(_mm256_mul_epi32(v_set(k->w1), g), k->s_g));
    const v4 rr = _mm256_mul_epu32(r, r), b2 = v_set((int64_t)k->b2);
    const v4 q30 = _mm256_add_epi64(
        _mm256_mul_epu32(_mm256_srli_epi64(rr, 30), b2),
        _mm256_srli_epi64(_mm256_mul_epu32(_mm256_and_si256(rr, v_set(0x3fffffff)), b2), 30));
    const v4 gg = _mm256_mul_epu32(v_set((int64_t)k->w2), _mm256_mul_epi32(g, g));
    const v4 v = _mm256_add_epi64(v_shift_near(q30, k->s_r), v_shift_near(gg, k->s_g2));
    _mm256_storeu_si256((__m256i *)(void *)vw, v);
    v_store32(M, v_sat32(v_shift_near(mw, k->sm)));
}

/* R of elements i .. i+3 from vw (< 2^62); 0 if a lane is outside that or its root check
 * fails (nothing stored) */
static TGT int v_roots(const tq_adam_fx_k *k, int32_t *R, const uint64_t *vw)
{
    const v4 x = _mm256_loadu_si256((const __m256i *)(const void *)vw);
    if (v_mask(_mm256_cmpgt_epi64(x, v_set((INT64_C(1) << 62) - 1))))
        return 0; /* outside the bound above (adam_fx.c keeps v below 2^62) */
    v4 s = v_round(_mm256_sqrt_pd(v_to_double(x)));
    s = _mm256_add_epi64(s, _mm256_cmpgt_epi64(_mm256_mul_epu32(s, s), x));
    const v4 one = v_set(1);
    v4 s1 = _mm256_add_epi64(s, one);
    s = _mm256_sub_epi64(s, _mm256_andnot_si256(_mm256_cmpgt_epi64(_mm256_mul_epu32(s1, s1), x),
                                                _mm256_set1_epi64x(-1)));
    s1 = _mm256_add_epi64(s, one);
    const v4 ss = _mm256_mul_epu32(s, s);
    if (v_mask(_mm256_cmpgt_epi64(ss, x)) ||
        v_mask(_mm256_andnot_si256(_mm256_cmpgt_epi64(_mm256_mul_epu32(s1, s1), x),
                                   _mm256_set1_epi64x(-1))))
        return 0;
    s = _mm256_sub_epi64(s, _mm256_cmpgt_epi64(_mm256_sub_epi64(x, ss), s)); /* to nearest */
    v_store32(R, v_sat32(v_shift_near(s, k->sr)));
    return 1;
}

/* quotients of elements i .. i+3 into wq and their kinds */
static TGT void v_quotients(const tq_adam_fx_k *k, const int32_t *M, const int32_t *R, int e,
                            double scale, uint64_t *wq, unsigned char *kind)
{
    const v4 zero = _mm256_setzero_si256(), all = _mm256_set1_epi64x(-1);
    v4 neg;
    const v4 mi = v_load32(M), am = v_abs(mi, &neg);
    const v4 u = _mm256_mul_epu32(v_set(k->K), am); /* K <= 2^31, |m| < 2^31: u < 2^62 */
    v4 den = _mm256_add_epi64(v_load32(R), v_set(k->eps_u));
    den = _mm256_blendv_epi8(den, v_set(1), _mm256_cmpeq_epi64(den, zero));
    v4 n, d, ref = zero;
    if (e >= 0) {
        n = _mm256_sll_epi64(u, _mm_cvtsi32_si128(e)), d = den; /* N mod 2^64 */
    } else {
        ref = _mm256_cmpgt_epi64(_mm256_srl_epi64(den, _mm_cvtsi32_si128(63 + e)), zero);
        n = u, d = _mm256_sll_epi64(den, _mm_cvtsi32_si128(-e));
    }
    const __m256d wd = _mm256_div_pd(_mm256_mul_pd(v_to_double(u), _mm256_set1_pd(scale)),
                                     v_to_double(den));
    ref = _mm256_or_si256(ref, _mm256_castpd_si256(_mm256_cmp_pd(wd, _mm256_set1_pd(0x1p50),
                                                                 _CMP_NLT_UQ)));
    v4 w = v_round(_mm256_min_pd(wd, _mm256_set1_pd(0x1p50)));
    v4 r = _mm256_sub_epi64(n, v_mullo(w, d));
    const v4 dn = _mm256_cmpgt_epi64(zero, r); /* w = W + 1 */
    w = _mm256_add_epi64(w, dn), r = _mm256_add_epi64(r, _mm256_and_si256(dn, d));
    const v4 up = _mm256_andnot_si256(_mm256_cmpgt_epi64(d, r), all); /* r >= D: w < W */
    w = _mm256_sub_epi64(w, up), r = _mm256_sub_epi64(r, _mm256_and_si256(up, d));
    const v4 exact = _mm256_and_si256(_mm256_cmpeq_epi64(r, zero),
                                      _mm256_cmpeq_epi64(_mm256_and_si256(w, v_set(0xffffffff)),
                                                         zero));
    _mm256_storeu_si256((__m256i *)(void *)wq, w);
    const int skip = v_mask(_mm256_cmpeq_epi64(mi, zero)), rf = v_mask(ref), ex = v_mask(exact);
    for (int l = 0; l < 4; l++)
        kind[l] = skip >> l & 1 ? SKIP : rf >> l & 1 ? REF : ex >> l & 1 ? FAST : FAST_INEXACT;
}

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
    int64_t dref[CHUNK];
    uint32_t draw[CHUNK];
    unsigned char kind[CHUNK];
    for (size_t i0 = 0; i0 < cnt; i0 += CHUNK) {
        const size_t nc = cnt - i0 < CHUNK ? cnt - i0 : CHUNK;
        /* pass 1, no draws, in three short loops (so that many iterations and their long
         * square root and division latencies overlap): the moments, the roots, the
         * quotients. The reference loop's expressions; magnitudes: b1 |M| < 2^61,
         * w1 |g| < 2^45, R^2 < 2^62, w2 g^2 < 2^60, the working sums < 2^62 (adam_fx.c),
         * den < 2^41 */
        const size_t nv = nc & ~(size_t)3; /* vectors of 4, then the scalar loops */
        for (size_t j = 0; j < nv; j += 4)
            v_moments(k, M + i0 + j, R + i0 + j, G + i0 + j, wq + j);
        for (size_t j = 0; j < nv; j += 4)
            if (!v_roots(k, R + i0 + j, wq + j))
                for (size_t l = j; l < j + 4; l++)
                    R[i0 + l] = sat32(shift_near((int64_t)isqrt_round(wq[l]), k->sr));
        for (size_t j = 0; j < nv; j += 4)
            v_quotients(k, M + i0 + j, R + i0 + j, e, scale, wq + j, kind + j);
        for (size_t j = nv; j < nc; j++) {
            const size_t i = i0 + j;
            const int64_t g = G[i];
            const int64_t mw = shift_near(b1 * M[i], k->s_m) + shift_near(w1 * g, k->s_g);
            const uint64_t ri = (uint64_t)R[i];
            wq[j] = (uint64_t)(shift_near((int64_t)tq_fx_mul_q30(ri * ri, b2), k->s_r) +
                               shift_near((int64_t)(w2 * (uint64_t)(g * g)), k->s_g2));
            M[i] = sat32(shift_near(mw, k->sm));
        }
        for (size_t j = nv; j < nc; j++)
            R[i0 + j] = sat32(shift_near((int64_t)isqrt_round(wq[j]), k->sr));
        for (size_t j = nv; j < nc; j++) {
            const int32_t mi = M[i0 + j];
            int inexact = 0;
            kind[j] = mi == 0 ? SKIP
                      : quotient(&wq[j], &inexact, k->K * mi, den_of(R[i0 + j], k->eps_u), e,
                                 scale)
                          ? (inexact ? FAST_INEXACT : FAST)
                          : REF;
        }
        /* pass 2a, in element order: the draws (u < F adds 1: a draw where the reference
         * draws, nearest as u = 2^31 - 1, i.e. F >= 2^31; exact: F = 0, never), and the rare
         * REF elements' whole reference division, which draws inside */
        const int stoch = k->mode != TQ_FX_ROUND_NEAREST;
        for (size_t j = 0; j < nc; j++) { /* (every entry written: no undefined lanes) */
            draw[j] = 0, dref[j] = 0;
            if (kind[j] == FAST_INEXACT)
                draw[j] = stoch ? tq_rng_u32(rng) : 0x7fffffffu;
            else if (kind[j] == REF)
                dref[j] = tq_fx_div_round(k->K * M[i0 + j], den_of(R[i0 + j], k->eps_u), k->sh,
                                          k->mode, rng);
        }
        /* pass 2b: the rounded quotient, clamp, update (no draws: 4 at a time) */
        for (size_t j = 0; j < nv; j += 4)
            v_update(k, P + i0 + j, M + i0 + j, wq + j, draw + j, dref + j, kind + j);
        for (size_t j = nv; j < nc; j++) {
            const size_t i = i0 + j;
            if (kind[j] == SKIP)
                continue;
            int64_t d = dref[j];
            if (kind[j] != REF) {
                const uint32_t f = (uint32_t)wq[j];
                const uint64_t q = (wq[j] >> 32) + (kind[j] == FAST_INEXACT && draw[j] < f);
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
