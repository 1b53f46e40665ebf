/* tinyq — the fast GEMM driver (tq_gemm_ex_f32): blocking, packing of A, the split into
 * tasks of the host's parallel-for, and the call of the kernels of the instruction set the
 * execution context names (gemm_avx512_f32.c, gemm_avx2_f32.c).
 *
 * Structure: B is read in place (the kernels broadcast one element of A and load rows of B),
 * so only A is packed, once per (MC rows, KC depths) block, into panels of the kernel's
 * height; the tasks then split the columns of C. With B transposed (and A not), every
 * element is a dot product of two contiguous rows and nothing is packed. Each element of C
 * is summed in one order whatever the split (gemm_fast.h), hence bit-identical results for
 * any thread count and for both instruction sets. */
#include "tinyq/exec.h"
#include "tinyq/gemm.h"

#include "gemm_fast.h"

#define FAST_KC TQ_GEMM_FAST_KC /* depth block: a 128 x 48 B tile (24 KiB) stays in L1 */
#define FAST_MC 128 /* rows of A packed at a time */
/* a block smaller than this many multiply-adds runs as one task (thread hand-off costs
 * about as much as this much work) */
#define PAR_MIN_WORK (1L << 17)

static int imin(int a, int b) { return a < b ? a : b; }
static int round_up(int x, int r) { return (x + r - 1) / r * r; }

/* A read in place by the tile kernels (no packing) */
static int a_direct(unsigned flags)
{
    return (flags & TQ_GEMM_A_DIRECT) && !(flags & (TQ_GEMM_TRANS_A | TQ_GEMM_A_PACKED));
}

static int dot_path(unsigned flags)
{
    return (flags & TQ_GEMM_TRANS_B) && !(flags & (TQ_GEMM_TRANS_A | TQ_GEMM_A_PACKED |
                                                   TQ_GEMM_B_PACKED));
}

/* B transposed with A transposed or packed: no kernel of its own (the network has no such
 * product); the reference blocked GEMM runs it */
static int fallback_path(unsigned flags)
{
    return (flags & TQ_GEMM_TRANS_B) && !(flags & TQ_GEMM_B_PACKED) && !dot_path(flags);
}

size_t tq_gemm_fast_scratch_size_f32(int m, int k, unsigned flags)
{
    if (k <= 0 || dot_path(flags) || fallback_path(flags) || (flags & TQ_GEMM_A_PACKED) ||
        a_direct(flags))
        return 0;
    return (size_t)round_up(imin(m, FAST_MC), TQ_FAST_MR_MAX) * (size_t)imin(k, FAST_KC);
}

#ifdef TQ_HAVE_X86_KERNELS
/* rows i0..i0+mc-1, depths p0..p0+kc-1 of op(A) (A stored (m, lda), or (k, lda) when ta)
 * into panels of mr rows, zero-padded: ap[panel][p][mr] */
static void pack_a_fast(float *ap, const float *a, int lda, int ta, int i0, int mc, int p0,
                        int kc, int mr)
{
    for (int ir = 0; ir < mc; ir += mr) {
        const int rows = imin(mr, mc - ir);
        float *dst = ap + (size_t)ir * kc;
        if (ta) {
            const float *src = a + (size_t)p0 * lda + i0 + ir;
            for (int p = 0; p < kc; p++, src += lda, dst += mr) {
                int i = 0;
                for (; i < rows; i++)
                    dst[i] = src[i];
                for (; i < mr; i++)
                    dst[i] = 0.0f;
            }
            continue;
        }
        for (int i = 0; i < mr; i++) {
            const float *src = a + (size_t)(i0 + ir + i) * lda + p0;
            for (int p = 0; p < kc; p++)
                dst[(size_t)p * mr + i] = i < rows ? src[p] : 0.0f;
        }
    }
}

typedef struct tile_job {
    int isa;
    float *c;
    int ldc;
    const float *ap, *b;
    long apanel;
    int ars, m, n, k, ldb, kc, pc, accumulate, packed_b, ntasks, unit, mr, by_rows;
    const int *off; /* tap offsets of B (tq_gemm_taps_ex_f32), else NULL */
    int nseg;       /* segments of kc depths: taps, else 1 */
} tile_job;

static void run_tiles(const tile_job *jb, int r0, int r1, int c0, int c1);

/* A read in place (ars > 0), all of k: one panel of rows at a time through every depth block
 * (its rows stream from memory once, B stays in cache), each block added to C in order as in
 * the packed path */
static void run_direct(const tile_job *jb, int r0, int r1, int c0, int c1)
{
    tile_job sub = *jb;
    for (int ir = r0; ir < r1; ir += jb->mr)
        for (int pc = 0; pc < jb->k; pc += FAST_KC) {
            sub.kc = imin(FAST_KC, jb->k - pc), sub.pc = pc;
            sub.ap = jb->ap + pc, sub.accumulate = jb->accumulate || pc > 0;
            sub.ars = -jb->ars; /* run_tiles below: one block */
            run_tiles(&sub, ir, imin(r1, ir + jb->mr), c0, c1);
        }
}

/* columns c0..c1-1 of rows r0..r1-1 (r0 a multiple of the panel height) */
static void run_tiles(const tile_job *jb, int r0, int r1, int c0, int c1)
{
    if (jb->ars > 0) {
        run_direct(jb, r0, r1, c0, c1);
        return;
    }
    tile_job sub = *jb;
    sub.ars = jb->ars < 0 ? -jb->ars : 0;
    const tile_job *j = &sub;
    sub.c += (size_t)r0 * jb->ldc, sub.ap += (size_t)(r0 / jb->mr) * jb->apanel, sub.m = r1 - r0;
    if (j->packed_b) { /* gemm.h's packed-B panels of TQ_GEMM_NR columns, read in place */
        for (int q = c0 / TQ_GEMM_NR; q * TQ_GEMM_NR < c1; q++) {
            const float *bq = j->b + ((size_t)q * j->k + (size_t)j->pc) * TQ_GEMM_NR;
            const int w = imin(TQ_GEMM_NR, j->n - q * TQ_GEMM_NR);
            float *cq = j->c + q * TQ_GEMM_NR;
            if (j->isa == TQ_ISA_AVX512)
                tq_gemm_tiles_avx512(cq, j->ldc, j->ap, j->apanel, j->ars, j->m, bq, TQ_GEMM_NR, 0,
                                     w, j->kc, NULL, 1, j->accumulate);
            else
                tq_gemm_tiles_avx2(cq, j->ldc, j->ap, j->apanel, j->ars, j->m, bq, TQ_GEMM_NR, 0, w,
                                   j->kc, NULL, 1, j->accumulate);
        }
        return;
    }
    const float *bp = j->b + (size_t)j->pc * j->ldb;
    if (j->isa == TQ_ISA_AVX512)
        tq_gemm_tiles_avx512(j->c, j->ldc, j->ap, j->apanel, j->ars, j->m, bp, j->ldb, c0, c1,
                             j->kc, j->off, j->nseg, j->accumulate);
    else
        tq_gemm_tiles_avx2(j->c, j->ldc, j->ap, j->apanel, j->ars, j->m, bp, j->ldb, c0, c1, j->kc,
                           j->off, j->nseg, j->accumulate);
}

/* task t of ntasks: columns in whole units (tiles or packed panels), split evenly */
static void split(int t, int ntasks, int n, int unit, int *c0, int *c1)
{
    const int units = (n + unit - 1) / unit;
    *c0 = imin(n, (int)((long)units * t / ntasks) * unit);
    *c1 = imin(n, (int)((long)units * (t + 1) / ntasks) * unit);
}

/* task t: a share of the columns, or of the row panels when the columns are too few (a
 * product with a narrow C, e.g. a dense layer's transposed output) */
static void tile_task(void *arg, int t)
{
    const tile_job *j = arg;
    int r0 = 0, r1 = j->m, c0 = 0, c1 = j->n;
    if (j->by_rows)
        split(t, j->ntasks, j->m, j->mr, &r0, &r1);
    else
        split(t, j->ntasks, j->n, j->unit, &c0, &c1);
    if (r0 < r1 && c0 < c1)
        run_tiles(j, r0, r1, c0, c1);
}

typedef struct dot_job {
    int isa;
    float *c;
    int ldc;
    const float *a, *b;
    int m, n, k, lda, ldb, accumulate, ntasks, by_rows;
} dot_job;

static void dot_task(void *arg, int t)
{
    const dot_job *j = arg;
    int i0 = 0, i1 = j->m, j0 = 0, j1 = j->n;
    if (j->by_rows)
        split(t, j->ntasks, j->m, 4, &i0, &i1);
    else
        split(t, j->ntasks, j->n, 4, &j0, &j1);
    if (i0 >= i1 || j0 >= j1)
        return;
    if (j->isa == TQ_ISA_AVX512)
        tq_gemm_dots_avx512(j->c, j->ldc, j->a, j->lda, j->b, j->ldb, i0, i1, j0, j1, j->k,
                            j->accumulate);
    else
        tq_gemm_dots_avx2(j->c, j->ldc, j->a, j->lda, j->b, j->ldb, i0, i1, j0, j1, j->k,
                          j->accumulate);
}

/* tasks for a block of `work` multiply-adds over `units` independent pieces */
static int task_count(const tq_exec *ex, long work, int units)
{
    if (ex->threads <= 1 || !ex->parallel_for || work < PAR_MIN_WORK)
        return 1;
    return imin(ex->threads, units);
}

static void run(const tq_exec *ex, tq_task_fn fn, void *job, int ntasks)
{
    if (ntasks > 1)
        ex->parallel_for(ex->pool, fn, job, ntasks);
    else
        fn(job, 0);
}
#endif

/* the instruction set whose kernels ex asks for (GENERIC: the reference kernels) */
static int fast_isa(const tq_exec *ex)
{
    int isa = ex && ex->kernels == TQ_KERNELS_FAST ? ex->isa : TQ_ISA_GENERIC;
#ifdef TQ_HAVE_X86_KERNELS
    if (isa != TQ_ISA_AVX512 && isa != TQ_ISA_AVX2)
        isa = TQ_ISA_GENERIC;
#else
    isa = TQ_ISA_GENERIC;
#endif
    return isa;
}

void tq_gemm_pack_a_ex_f32(float *ap, const float *a, int m, int k, int lda, unsigned flags,
                           const tq_exec *ex)
{
    const int isa = fast_isa(ex);
    if (isa == TQ_ISA_GENERIC) {
        tq_gemm_pack_a_f32(ap, a, m, k, lda, flags);
        return;
    }
#ifdef TQ_HAVE_X86_KERNELS
    TQ_ASSERT(ap && a && m >= 1 && k >= 1);
    pack_a_fast(ap, a, lda, (flags & TQ_GEMM_TRANS_A) != 0, 0, m, 0, k,
                isa == TQ_ISA_AVX512 ? TQ_AVX512_MR : TQ_AVX2_MR);
#endif
}

void tq_gemm_ex_f32(float *c, float *scratch, const float *a, const float *b, int m, int n, int k,
                    int lda, int ldb, int ldc, unsigned flags, const tq_exec *ex)
{
    const int isa = fast_isa(ex);
    if (isa == TQ_ISA_GENERIC || k == 0 || fallback_path(flags)) {
        tq_gemm_f32(c, scratch, a, b, m, n, k, lda, ldb, ldc, flags);
        return;
    }
#ifdef TQ_HAVE_X86_KERNELS
    TQ_ASSERT(c && a && b && m >= 1 && n >= 1 && k >= 1 && ldc >= n);
    TQ_ASSERT(ex->threads >= 1 && ex->threads <= TQ_MAX_THREADS);
    const int accumulate = (flags & TQ_GEMM_ACCUMULATE) != 0;
    if (dot_path(flags)) {
        dot_job j = {isa, c, ldc, a, b, m, n, k, lda, ldb, accumulate, 1, n < 8};
        j.ntasks = task_count(ex, (long)m * n * k, ((j.by_rows ? m : n) + 3) / 4);
        run(ex, dot_task, &j, j.ntasks);
        return;
    }
    const int a_packed = (flags & TQ_GEMM_A_PACKED) != 0, direct = a_direct(flags);
    TQ_ASSERT(scratch || a_packed || direct);
    const int mr = isa == TQ_ISA_AVX512 ? TQ_AVX512_MR : TQ_AVX2_MR;
    const int packed_b = (flags & TQ_GEMM_B_PACKED) != 0;
    const int unit = packed_b ? TQ_GEMM_NR : isa == TQ_ISA_AVX512 ? TQ_AVX512_NR : TQ_AVX2_NR;
    if (direct) { /* A in place, k in depth blocks inside (run_direct) */
        /* AVX2 walks 12 rows at a time: 3 tiles of 4 rows, or 2 of the 6-row 16-column tile */
        const int dmr = isa == TQ_ISA_AVX512 ? TQ_AVX512_MR : TQ_AVX2_DIRECT_MR;
        const int col_units = (n + unit - 1) / unit, row_units = (m + dmr - 1) / dmr;
        tile_job j = {isa, c, ldc, a, b, (long)dmr * lda, lda, m, n, k, ldb, 0, 0, accumulate,
                      packed_b, 1, unit, dmr, 0, NULL, 1};
        j.ntasks = task_count(ex, (long)m * n * k, col_units);
        if (j.ntasks < ex->threads && row_units > col_units) { /* narrow C: split rows */
            j.by_rows = 1;
            j.ntasks = task_count(ex, (long)m * n * k, row_units);
        }
        run(ex, tile_task, &j, j.ntasks);
        return;
    }
    for (int ic = 0; ic < m; ic += FAST_MC) {
        const int mc = imin(FAST_MC, m - ic);
        for (int pc = 0; pc < k; pc += FAST_KC) {
            const int kc = imin(FAST_KC, k - pc);
            /* A packed by tq_gemm_pack_a_ex_f32 (whole matrix, k deep) or packed here */
            const float *ap = scratch;
            long apanel = (long)kc * mr;
            if (a_packed)
                ap = a + ((size_t)(ic / mr) * k + (size_t)pc) * mr, apanel = (long)k * mr;
            else
                pack_a_fast(scratch, a, lda, (flags & TQ_GEMM_TRANS_A) != 0, ic, mc, pc, kc, mr);
            const int col_units = (n + unit - 1) / unit, row_units = (mc + mr - 1) / mr;
            tile_job j = {isa, c + (size_t)ic * ldc, ldc, ap, b, apanel, 0, mc, n, k, ldb, kc,
                          pc, accumulate || pc > 0, packed_b, 1, unit, mr, 0, NULL, 1};
            j.ntasks = task_count(ex, (long)mc * n * kc, col_units);
            if (j.ntasks < ex->threads && row_units > col_units) { /* narrow C: split rows */
                j.by_rows = 1;
                j.ntasks = task_count(ex, (long)mc * n * kc, row_units);
            }
            run(ex, tile_task, &j, j.ntasks);
        }
    }
#endif
}

int tq_gemm_fast_ex(const tq_exec *ex)
{
    return fast_isa(ex) != TQ_ISA_GENERIC;
}

void tq_gemm_taps_ex_f32(float *c, const float *ap, const float *b, const int *off, int taps,
                         int m, int n, int k, int ldb, int ldc, unsigned flags, const tq_exec *ex)
{
    const int isa = fast_isa(ex);
    TQ_ASSERT(isa != TQ_ISA_GENERIC);
#ifdef TQ_HAVE_X86_KERNELS
    TQ_ASSERT(c && ap && b && off && taps >= 1 && m >= 1 && n >= 1 && k >= 1 && ldc >= n);
    const int mr = isa == TQ_ISA_AVX512 ? TQ_AVX512_MR : TQ_AVX2_MR;
    const int unit = isa == TQ_ISA_AVX512 ? TQ_AVX512_NR : TQ_AVX2_NR;
    const int col_units = (n + unit - 1) / unit, row_units = (m + mr - 1) / mr;
    /* one block of taps * k depths: the packed panels are (taps * k, mr) */
    tile_job j = {isa, c, ldc, ap, b, (long)taps * k * mr, 0, m, n, taps * k, ldb, k, 0,
                  (flags & TQ_GEMM_ACCUMULATE) != 0, 0, 1, unit, mr, 0, off, taps};
    j.ntasks = task_count(ex, (long)m * n * k * taps, col_units);
    if (j.ntasks < ex->threads && row_units > col_units) {
        j.by_rows = 1;
        j.ntasks = task_count(ex, (long)m * n * k * taps, row_units);
    }
    run(ex, tile_task, &j, j.ntasks);
#else
    (void)c, (void)ap, (void)b, (void)off, (void)taps, (void)m, (void)n, (void)k, (void)ldb;
    (void)ldc, (void)flags, (void)isa;
#endif
}

#ifdef TQ_HAVE_X86_KERNELS
typedef struct gather_job {
    int isa;
    float *c;
    const float *a, *b;
    const int *ri, *pi;
    int m, n, k, ldb, ldc, accumulate, ntasks;
    const float *next;
    size_t next_floats;
} gather_job;

/* task t: a share of the rows, in whole tiles of either ISA (24 rows: four AVX2 tiles of 6,
 * three AVX-512 tiles of 8 or four of 6) */
static void gather_task(void *arg, int t)
{
    const gather_job *j = arg;
    int i0, i1;
    split(t, j->ntasks, j->m, 24, &i0, &i1);
    /* the task's share of the next region, in proportion to its rows */
    const size_t f0 = j->next_floats * (size_t)i0 / (size_t)j->m;
    const size_t f1 = j->next_floats * (size_t)i1 / (size_t)j->m;
    const float *next = j->next ? j->next + f0 : NULL;
    if (i0 >= i1)
        return;
    if (j->isa == TQ_ISA_AVX512)
        tq_gemm_gather_avx512(j->c, j->ldc, j->a, j->ri, i0, i1, j->pi, j->k, j->b, j->ldb, j->n,
                              j->accumulate, next, (long)(f1 - f0));
    else
        tq_gemm_gather_avx2(j->c, j->ldc, j->a, j->ri, i0, i1, j->pi, j->k, j->b, j->ldb, j->n,
                            j->accumulate, next, (long)(f1 - f0));
}
#endif

void tq_gemm_gather_ex_f32(float *c, const float *a, const int *ri, const int *pi,
                           const float *b, int m, int n, int k, int ldb, int ldc, unsigned flags,
                           const float *next, size_t next_floats, const tq_exec *ex)
{
    const int isa = fast_isa(ex);
    TQ_ASSERT(isa != TQ_ISA_GENERIC);
#ifdef TQ_HAVE_X86_KERNELS
    TQ_ASSERT(c && a && ri && pi && b && m >= 1 && n >= 16 && n % 16 == 0 && k >= 1 &&
              ldb >= n && ldc >= n);
    gather_job j = {isa, c, a, b, ri, pi, m, n, k, ldb, ldc, (flags & TQ_GEMM_ACCUMULATE) != 0,
                    1, next, next ? next_floats : 0};
    j.ntasks = task_count(ex, (long)m * n * k, (m + 23) / 24);
    run(ex, gather_task, &j, j.ntasks);
#else
    (void)c, (void)a, (void)ri, (void)pi, (void)b, (void)m, (void)n, (void)k, (void)ldb;
    (void)ldc, (void)flags, (void)next, (void)next_floats, (void)isa;
#endif
}
