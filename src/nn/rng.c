/* tinyq — PCG32 for the agent; numpy-compatible SeedSequence + PCG64 for the simulator. */
#include "tinyq/rng.h"

#include "tinyq/config.h"

/* ---- PCG32 (XSH-RR), O'Neill's reference constants ---------------------------------------- */

#define PCG32_MULT 6364136223846793005ULL

uint32_t tq_rng_u32(tq_rng *rng)
{
    uint64_t old = rng->state;
    rng->state = old * PCG32_MULT + rng->inc;
    uint32_t xorshifted = (uint32_t)(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = (uint32_t)(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
}

void tq_rng_seed(tq_rng *rng, uint64_t seed, uint64_t stream)
{
    rng->state = 0;
    rng->inc = (stream << 1u) | 1u;
    (void)tq_rng_u32(rng);
    rng->state += seed;
    (void)tq_rng_u32(rng);
}

uint32_t tq_rng_below(tq_rng *rng, uint32_t n)
{
    TQ_ASSERT(n > 0);
    uint64_t m = (uint64_t)tq_rng_u32(rng) * n;
    uint32_t low = (uint32_t)m;
    if (low < n) {
        uint32_t threshold = (uint32_t)(0u - n) % n;
        while (low < threshold) {
            m = (uint64_t)tq_rng_u32(rng) * n;
            low = (uint32_t)m;
        }
    }
    return (uint32_t)(m >> 32);
}

float tq_rng_f32(tq_rng *rng)
{
    return (float)(tq_rng_u32(rng) >> 8) * (1.0f / 16777216.0f);
}

/* ---- SeedSequence (numpy/random/bit_generator.pyx) ---------------------------------------- */

#define SS_INIT_A 0x43b0d7e5u
#define SS_MULT_A 0x931e8875u
#define SS_INIT_B 0x8b51f9ddu
#define SS_MULT_B 0x58f38dedu
#define SS_MIX_MULT_L 0xca01f9ddu
#define SS_MIX_MULT_R 0x4973f715u
#define SS_POOL 4

static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const)
{
    value ^= *hash_const;
    *hash_const *= SS_MULT_A;
    value *= *hash_const;
    value ^= value >> 16;
    return value;
}

static uint32_t ss_mix(uint32_t x, uint32_t y)
{
    uint32_t r = SS_MIX_MULT_L * x - SS_MIX_MULT_R * y;
    return r ^ (r >> 16);
}

void tq_seedseq_generate_u32(uint32_t *out, size_t n_words, uint64_t seed)
{
    /* numpy splits an integer into 32-bit words, least significant first; 0 is one word. */
    uint32_t entropy[2];
    size_t n_entropy = 1;
    entropy[0] = (uint32_t)seed;
    entropy[1] = (uint32_t)(seed >> 32);
    if (entropy[1] != 0)
        n_entropy = 2;

    uint32_t pool[SS_POOL];
    uint32_t hc = SS_INIT_A;
    for (size_t i = 0; i < SS_POOL; i++)
        pool[i] = ss_hashmix(i < n_entropy ? entropy[i] : 0u, &hc);
    for (size_t src = 0; src < SS_POOL; src++)
        for (size_t dst = 0; dst < SS_POOL; dst++)
            if (src != dst)
                pool[dst] = ss_mix(pool[dst], ss_hashmix(pool[src], &hc));
    /* at most 2 entropy words: nothing beyond the pool to mix in */

    uint32_t hb = SS_INIT_B;
    for (size_t i = 0; i < n_words; i++) {
        uint32_t d = pool[i % SS_POOL] ^ hb;
        hb *= SS_MULT_B;
        d *= hb;
        d ^= d >> 16;
        out[i] = d;
    }
}

/* ---- PCG64 (XSL-RR 128/64), numpy/random/src/pcg64 ----------------------------------------- */

#define PCG64_MULT_HI 0x2360ED051FC65DA4ULL
#define PCG64_MULT_LO 0x4385DF649FCCF645ULL

/* full 64x64 -> 128 product, portable (no __int128 on Cortex-M) */
static void mul64x64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    uint64_t a0 = a & 0xffffffffu, a1 = a >> 32;
    uint64_t b0 = b & 0xffffffffu, b1 = b >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    *lo = (mid << 32) | (p00 & 0xffffffffu);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}

/* state = state * MULT + inc  (mod 2^128) */
static void pcg64_step(tq_pcg64 *g)
{
    uint64_t hi, lo;
    mul64x64(g->state_lo, PCG64_MULT_LO, &hi, &lo);
    hi += g->state_hi * PCG64_MULT_LO + g->state_lo * PCG64_MULT_HI;
    uint64_t nlo = lo + g->inc_lo;
    hi += g->inc_hi + (nlo < lo ? 1u : 0u);
    g->state_lo = nlo;
    g->state_hi = hi;
}

void tq_pcg64_seed(tq_pcg64 *g, uint64_t seed)
{
    uint32_t w[8];
    tq_seedseq_generate_u32(w, 8, seed);
    /* generate_state(4, uint64): pairs of words, little-endian */
    uint64_t s0 = (uint64_t)w[0] | ((uint64_t)w[1] << 32);
    uint64_t s1 = (uint64_t)w[2] | ((uint64_t)w[3] << 32);
    uint64_t s2 = (uint64_t)w[4] | ((uint64_t)w[5] << 32);
    uint64_t s3 = (uint64_t)w[6] | ((uint64_t)w[7] << 32);
    /* pcg64_srandom_r(initstate = s0:s1, initseq = s2:s3) */
    g->inc_hi = (s2 << 1) | (s3 >> 63);
    g->inc_lo = (s3 << 1) | 1u;
    g->state_hi = 0;
    g->state_lo = 0;
    pcg64_step(g);
    uint64_t lo = g->state_lo + s1;
    g->state_hi += s0 + (lo < s1 ? 1u : 0u);
    g->state_lo = lo;
    pcg64_step(g);
    g->has_buffered = 0;
    g->buffered = 0;
}

uint64_t tq_pcg64_next64(tq_pcg64 *g)
{
    pcg64_step(g);
    uint64_t x = g->state_hi ^ g->state_lo;
    unsigned rot = (unsigned)(g->state_hi >> 58);
    return (x >> rot) | (x << ((64u - rot) & 63u));
}

uint32_t tq_pcg64_next32(tq_pcg64 *g)
{
    if (g->has_buffered) {
        g->has_buffered = 0;
        return g->buffered;
    }
    uint64_t v = tq_pcg64_next64(g);
    g->has_buffered = 1;
    g->buffered = (uint32_t)(v >> 32);
    return (uint32_t)v;
}

double tq_pcg64_double(tq_pcg64 *g)
{
    return (double)(tq_pcg64_next64(g) >> 11) * (1.0 / 9007199254740992.0);
}

double tq_pcg64_uniform(tq_pcg64 *g, double low, double high)
{
    return low + (high - low) * tq_pcg64_double(g);
}

uint32_t tq_pcg64_integers(tq_pcg64 *g, uint32_t n)
{
    TQ_ASSERT(n >= 1);
    uint32_t rng = n - 1; /* numpy works with the inclusive range */
    if (rng == 0)
        return 0;
    uint32_t excl = rng + 1;
    uint64_t m = (uint64_t)tq_pcg64_next32(g) * excl;
    uint32_t leftover = (uint32_t)m;
    if (leftover < excl) {
        uint32_t threshold = (UINT32_MAX - rng) % excl;
        while (leftover < threshold) {
            m = (uint64_t)tq_pcg64_next32(g) * excl;
            leftover = (uint32_t)m;
        }
    }
    return (uint32_t)(m >> 32);
}
