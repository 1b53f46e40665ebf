/* tinyq — float32 convolution forward and backward on GEMM: im2col in general, per-tap
 * GEMMs after space-to-depth for strided unpadded layers. */
#include "tinyq/conv.h"

#include <string.h>

#include "tinyq/config.h"
#include "tinyq/gemm.h"

#include "conv_gather.h"
#include "gemm_fast.h"
#include "vec4.h"

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

static int chunk_cols(const tq_conv_shape *g)
{
    int np = tq_conv_h_out(g) * tq_conv_w_out(g);
    return np < TQ_CONV_CHUNK ? np : TQ_CONV_CHUNK;
}

/* floats of the column block: packed forward operand, packed transpose, or plain dX_col */
static size_t col_floats(const tq_conv_shape *g)
{
    int rows = tq_conv_col_rows(g), nc = chunk_cols(g);
    size_t s = tq_gemm_packed_b_size_f32(nc, rows);
    s = zmax(s, tq_gemm_packed_b_size_f32(rows, nc));
    return zmax(s, (size_t)rows * nc);
}

/* Space-to-depth: a convolution with stride S, no padding, K and H, W multiples of S equals a
 * stride-1 convolution with kernel K/S on the (C*S*S, H/S, W/S) image
 *   xd[(c*S + si)*S + sj][h][w] = x[c][h*S + si][w*S + sj]
 * with the weights permuted the same way, and that one needs no im2col (conv_sample_taps).
 * Both network layers qualify (8/4 and 4/2). */
static int use_s2d(const tq_conv_shape *g)
{
    const int S = g->stride;
    return S > 1 && g->pad == 0 && g->k % S == 0 && g->h_in % S == 0 && g->w_in % S == 0;
}

static tq_conv_shape s2d_shape(const tq_conv_shape *g)
{
    const int S = g->stride;
    tq_conv_shape d = {g->c_in * S * S, g->h_in / S, g->w_in / S, g->c_out, g->k / S, 1, 0};
    return d;
}

#if defined(__GNUC__)
typedef tq_v4f s2d_v4f;
typedef tq_v4i s2d_v4i;
#endif


static void s2d_input(float *restrict xd, const float *restrict x, const tq_conv_shape *g)
{
    const int S = g->stride, H = g->h_in, W = g->w_in, Hd = H / S, Wd = W / S;
    /* one input row at a time (it stays in L1 while its S output rows are gathered) */
    for (int c = 0; c < g->c_in; c++)
        for (int h = 0; h < H; h++) {
            const float *src = x + ((size_t)c * H + h) * W;
            const int si = h % S, hd = h / S;
            float *dst = xd + ((size_t)((c * S + si) * S) * Hd + hd) * Wd;
            const size_t plane = (size_t)Hd * Wd; /* dst + sj * plane: the row of phase sj */
            int w0 = 0;
#if defined(__GNUC__)
            if (S == 4) /* 4 x 4 blocks transposed in registers: vector loads and stores */
                for (; w0 + 4 <= Wd; w0 += 4)
                    tq_transpose4(dst + w0, plane, src + 4 * w0, 4);
            else if (S == 2) /* pairs deinterleaved: even and odd pixels */
                for (; w0 + 4 <= Wd; w0 += 4) {
                    s2d_v4f r0, r1;
                    memcpy(&r0, src + 2 * w0, sizeof r0);
                    memcpy(&r1, src + 2 * w0 + 4, sizeof r1);
                    const s2d_v4i ev = {0, 2, 4, 6}, od = {1, 3, 5, 7};
                    s2d_v4f o0 = __builtin_shuffle(r0, r1, ev), o1 = __builtin_shuffle(r0, r1, od);
                    memcpy(dst + w0, &o0, sizeof o0);
                    memcpy(dst + plane + w0, &o1, sizeof o1);
                }
#endif
            for (int sj = 0; sj < S; sj++)
                for (int w = w0; w < Wd; w++)
                    dst[sj * plane + w] = src[w * S + sj];
        }
}

/* Weights of the space-to-depth convolution: w[o][c][ki*S + si][kj*S + sj] goes to
 * wd[tap * tap_step + o * o_step + (c*S + si)*S + sj], tap = ki*Kd + kj */
static void s2d_weights_to(float *restrict wd, const float *restrict w, const tq_conv_shape *g,
                           size_t tap_step, size_t o_step)
{
    const int S = g->stride, K = g->k, Kd = K / S;
    /* ki = kid*S + si, kj = kjd*S + sj: nested loops instead of a division per weight */
    for (int o = 0; o < g->c_out; o++)
        for (int c = 0; c < g->c_in; c++)
            for (int kid = 0; kid < Kd; kid++)
                for (int si = 0; si < S; si++)
                    for (int kjd = 0; kjd < Kd; kjd++)
                        for (int sj = 0; sj < S; sj++) {
                            int tap = kid * Kd + kjd, cd = (c * S + si) * S + sj;
                            int ki = kid * S + si, kj = kjd * S + sj;
                            wd[(size_t)tap * tap_step + (size_t)o * o_step + (size_t)cd] =
                                w[(((size_t)o * g->c_in + c) * K + ki) * K + kj];
                        }
}

/* one (C_out, C_in*S*S) matrix per tap of the K/S x K/S kernel: wk[tap][o][cd] */
static void s2d_weights(float *restrict wk, const float *restrict w, const tq_conv_shape *g)
{
    const size_t cd = (size_t)g->c_in * g->stride * g->stride;
    s2d_weights_to(wk, w, g, (size_t)g->c_out * cd, cd);
}

/* the same weights as one (C_out, taps*Cd) matrix, tap-major: wr[o][tap*Cd + cd] (the fast
 * kernels' tq_gemm_taps_ex_f32 sums all taps in one chain) */
static void s2d_weight_rows(float *restrict wr, const float *restrict w, const tq_conv_shape *g)
{
    s2d_weights_to(wr, w, g, (size_t)g->c_in * g->stride * g->stride,
                   (size_t)tq_conv_col_rows(g));
}

#define TAPS_MAX 64 /* taps of a space-to-depth kernel (K/S)^2 on the fast path */

/* output columns of the "wide" grid: W_in columns per output row, the last row cut at W_out */
static int wide_cols(const tq_conv_shape *g)
{
    return (tq_conv_h_out(g) - 1) * g->w_in + tq_conv_w_out(g);
}

static size_t s2d_gemm_floats(const tq_conv_shape *gd)
{
    return tq_gemm_scratch_size_f32(gd->c_out, wide_cols(gd), gd->c_in,
                                    TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT);
}

/* Floats of the per-tap weight matrices of the space-to-depth convolution gd in the GEMM's
 * packed-A layout: W_tap (C_out, Cd) for the forward, W_tap^T (Cd, C_out) when transposed. */
static size_t tap_packed_floats(const tq_conv_shape *gd, int transposed)
{
    return transposed ? tq_gemm_packed_a_size_f32(gd->c_in, gd->c_out)
                      : tq_gemm_packed_a_size_f32(gd->c_out, gd->c_in);
}

static size_t taps_packed_floats(const tq_conv_shape *gd, int transposed)
{
    return (size_t)gd->k * gd->k * tap_packed_floats(gd, transposed);
}

/* wk (taps, C_out, Cd) from s2d_weights -> each tap packed once (forward: W_tap, backward
 * dX: W_tap^T), so that the per-sample GEMMs share it */
static void pack_taps(float *wkp, const float *wk, const tq_conv_shape *gd, int transposed,
                      const tq_exec *ex)
{
    const int taps = gd->k * gd->k, co = gd->c_out, cd = gd->c_in;
    const size_t step = tap_packed_floats(gd, transposed);
    for (int t = 0; t < taps; t++) {
        const float *wt = wk + (size_t)t * co * cd;
        if (transposed)
            tq_gemm_pack_a_ex_f32(wkp + t * step, wt, cd, co, cd, TQ_GEMM_TRANS_A, ex);
        else
            tq_gemm_pack_a_ex_f32(wkp + t * step, wt, co, cd, cd, 0, ex);
    }
}

/* The fast kernels' path for the space-to-depth shapes with C_out a multiple of 16 (both
 * network layers): the patches read where they lie (tq_gemm_gather_ex_f32), no rearranged
 * copy of the input. Output positions are the rows: Y^T (P, C_out) = X_col^T (P, CKK) W^T,
 * X_col^T[q][p] = x[ri[q] + pi[p]]; its weight gradient swaps the roles:
 * dW^T (CKK, C_out) = sum over samples of X_col (CKK, P) dY^T, the same offsets. */
#define GATHER_MAX 4096 /* entries of each offset table */

/* The tables live on the stack of the gathered calls only (below, not inlined into the
 * convolution calls), and only where the fast kernels are compiled: the microcontroller
 * builds' frames stay as they were. */
#ifdef TQ_HAVE_X86_KERNELS
#define GATHER_CALL __attribute__((noinline))
#endif

static int use_gather(const tq_conv_shape *g, const tq_exec *ex)
{
#ifdef TQ_HAVE_X86_KERNELS
    return tq_gemm_fast_ex(ex) && use_s2d(g) && g->c_out % 16 == 0 &&
           tq_conv_h_out(g) * tq_conv_w_out(g) <= GATHER_MAX &&
           tq_conv_col_rows(g) <= GATHER_MAX;
#else
    (void)g, (void)ex;
    return 0;
#endif
}

#ifdef TQ_HAVE_X86_KERNELS
void tq_conv_gather_offsets(int *ri, int *pi, const tq_conv_shape *g)
{
    const int S = g->stride, W = g->w_in, K = g->k, ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    for (int oh = 0; oh < ho; oh++)
        for (int ow = 0; ow < wo; ow++)
            ri[oh * wo + ow] = S * oh * W + S * ow;
    for (int c = 0; c < g->c_in; c++)
        for (int ki = 0; ki < K; ki++)
            for (int kj = 0; kj < K; kj++)
                pi[(c * K + ki) * K + kj] = (c * g->h_in + ki) * W + kj;
}
#endif

/* dst (cols, rows) = src (rows, cols)^T (+ bias[col] when bias), 4 x 4 blocks in registers */
static void transpose_bias(float *restrict dst, const float *restrict src, int rows, int cols,
                           const float *bias)
{
    int r0 = 0, c4 = 0;
#if defined(__GNUC__)
    c4 = cols / 4 * 4;
    for (; r0 + 4 <= rows; r0 += 4)
        for (int c0 = 0; c0 < c4; c0 += 4)
            tq_transpose4(dst + (size_t)c0 * rows + r0, (size_t)rows,
                          src + (size_t)r0 * cols + c0, (size_t)cols);
#endif
    for (int r = 0; r < rows; r++) /* what the blocks left: the last rows, the last columns */
        for (int c = r < r0 ? c4 : 0; c < cols; c++)
            dst[(size_t)c * rows + r] = src[(size_t)r * cols + c];
    if (bias)
        for (int c = 0; c < cols; c++)
            for (int r = 0; r < rows; r++)
                dst[(size_t)c * rows + r] += bias[c];
}

/* floats of one task's slot in the space-to-depth forward: xd | yw | GEMM scratch */
static size_t fwd_slot_floats(const tq_conv_shape *g)
{
    const tq_conv_shape gd = s2d_shape(g);
    return (size_t)g->c_in * g->h_in * g->w_in + (size_t)g->c_out * wide_cols(&gd) +
           s2d_gemm_floats(&gd);
}

/* dY_wide with the zeros in front and behind that the fast kernels' dX chain reads (gd the
 * space-to-depth shape): its row stride */
static int dpad_stride(const tq_conv_shape *gd)
{
    return (gd->k - 1) * gd->w_in + (gd->k - 1) + gd->h_in * gd->w_in;
}

/* the room of xt in a backward slot: the transposed input sample, or the padded dY_wide */
static size_t xt_floats(const tq_conv_shape *g)
{
    const tq_conv_shape gd = s2d_shape(g);
    return zmax((size_t)g->c_in * g->h_in * g->w_in, (size_t)g->c_out * dpad_stride(&gd));
}

/* and in its backward: dyp | dyw | xt | dxd | GEMM scratch */
static size_t bwd_slot_floats(const tq_conv_shape *g)
{
    const tq_conv_shape gd = s2d_shape(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t wide = (size_t)g->c_out * wide_cols(&gd);
    size_t gb = tq_gemm_scratch_size_f32(gd.c_out, gd.k * gd.c_in, wide_cols(&gd),
                                         TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT);
    gb = zmax(gb, tq_gemm_scratch_size_f32(gd.c_in, wide_cols(&gd), gd.c_out,
                                           TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT));
    return tq_gemm_packed_a_size_f32(g->c_out, wide_cols(&gd)) + wide + xt_floats(g) + in_size +
           gb;
}

/* Sample-parallel layers (exec.h): the fast kernels with threads > 1 split the batch into
 * tasks; inside a task the GEMMs run serial. Tasks of the forward write disjoint samples.
 * The backward sums the weight gradient over TQ_MAX_THREADS fixed groups of samples (group
 * q: samples n*q/G .. n*(q+1)/G - 1), each into its own partial, then adds the partials in
 * group order: the same bits for every thread count. */
static int conv_tasks(const tq_exec *ex)
{
    /* one scratch slot per task: never more tasks than TQ_MAX_THREADS (tq_exec_init checks) */
    TQ_ASSERT(!ex || (ex->threads >= 1 && ex->threads <= TQ_MAX_THREADS));
    return tq_exec_tasks(ex);
}

static void run_tasks(const tq_exec *ex, tq_task_fn fn, void *job, int ntasks)
{
    if (ntasks > 1)
        ex->parallel_for(ex->pool, fn, job, ntasks);
    else
        fn(job, 0);
}

size_t tq_conv_scratch_size_f32(const tq_conv_shape *g)
{
    TQ_ASSERT(tq_conv_shape_valid(g));
    int rows = tq_conv_col_rows(g), nc = chunk_cols(g);
    size_t gs = tq_gemm_scratch_size_f32(g->c_out, nc, rows, TQ_GEMM_B_PACKED);
    gs = zmax(gs, tq_gemm_scratch_size_f32(g->c_out, rows, nc, TQ_GEMM_B_PACKED));
    gs = zmax(gs, tq_gemm_scratch_size_f32(rows, nc, g->c_out, TQ_GEMM_TRANS_A));
    size_t s = col_floats(g) + gs;
    if (use_s2d(g)) {
        /* forward: the tap weights, then per task slot (exec.h threads, up to
         * TQ_MAX_THREADS) one rearranged input sample, the wide output, GEMM scratch;
         * backward: the weight gradient, the tap weights, then per slot a partial weight
         * gradient, the wide dY, the input sample transposed and its gradient, GEMM scratch */
        tq_conv_shape gd = s2d_shape(g);
        s = zmax(s, (size_t)g->c_out * rows + taps_packed_floats(&gd, 0) +
                        TQ_MAX_THREADS * fwd_slot_floats(g));
        s = zmax(s, 2 * (size_t)g->c_out * rows + taps_packed_floats(&gd, 1) +
                        TQ_MAX_THREADS * ((size_t)g->c_out * rows + bwd_slot_floats(g)));
        /* the gathered forward (W^T, then per slot Y^T) fits in the first; its backward
         * uses the second's layout (dY^T where the packed wide dY was) */
        const size_t np = (size_t)tq_conv_h_out(g) * tq_conv_w_out(g);
        s = zmax(s, (size_t)g->c_out * rows + TQ_MAX_THREADS * np * g->c_out);
    }
    return s;
}

/* one sample, stride as given: y (C_out, P) += W_row * X_col, chunk by chunk */
static void conv_sample(float *ys, float *col, float *gs, const float *xs, const float *w,
                        const tq_conv_shape *g, const tq_exec *ex)
{
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const int chunk = chunk_cols(g);
    for (int p0 = 0; p0 < np; p0 += chunk) {
        int nc = np - p0 < chunk ? np - p0 : chunk;
        tq_im2col_packed_f32(col, xs, p0, nc, g);
        tq_gemm_ex_f32(ys + p0, gs, w, col, g->c_out, nc, rows, rows, 0, np,
                    TQ_GEMM_ACCUMULATE | TQ_GEMM_B_PACKED, ex);
    }
}

/* One sample of a stride-1, unpadded convolution without im2col: y = sum over taps (ki, kj)
 * of W_tap (C_out, C_in) * X shifted by (ki, kj). On the wide grid (W_in columns per output
 * row) a shifted X is a plain (C_in, cols) matrix with row stride H*W that the GEMM reads in
 * place; the columns past W_out of each row are computed and dropped. ys = that + b. */
static void conv_sample_taps(float *ys, float *yw, float *gs, const float *xs, const float *wkp,
                             const float *b, const tq_conv_shape *g, const tq_exec *ex)
{
    const int H = g->h_in, W = g->w_in, K = g->k, C = g->c_in, nw = wide_cols(g);
    const int ho = tq_conv_h_out(g), wo = tq_conv_w_out(g);
    const size_t step = tap_packed_floats(g, 0);
    if (tq_gemm_fast_ex(ex)) { /* wkp: all taps as one packed (C_out, K*K*C) matrix */
        int off[TAPS_MAX];
        TQ_ASSERT(K * K <= TAPS_MAX);
        for (int t = 0; t < K * K; t++)
            off[t] = (t / K) * W + t % K;
        tq_gemm_taps_ex_f32(yw, wkp, xs, off, K * K, g->c_out, nw, C, H * W, nw, 0, ex);
    } else
    for (int ki = 0; ki < K; ki++)
        for (int kj = 0; kj < K; kj++) {
            int tap = ki * K + kj;
            tq_gemm_ex_f32(yw, gs, wkp + tap * step, xs + (size_t)ki * W + kj, g->c_out, nw, C, 0,
                        H * W, nw,
                        TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT |
                            (tap > 0 ? TQ_GEMM_ACCUMULATE : 0u), ex);
        }
    for (int o = 0; o < g->c_out; o++)
        for (int oh = 0; oh < ho; oh++)
            for (int ow = 0; ow < wo; ow++)
                ys[((size_t)o * ho + oh) * wo + ow] = yw[(size_t)o * nw + oh * W + ow] + b[o];
}

typedef struct fwd_job {
    float *y, *slots;
    const float *x, *wkp, *b;
    int n, ntasks;
    const tq_conv_shape *g, *gd;
    tq_exec inner;
} fwd_job;

/* samples n*t/T .. n*(t+1)/T - 1 of the space-to-depth forward, in slot t */
static void fwd_task(void *arg, int t)
{
    const fwd_job *j = arg;
    const tq_conv_shape *g = j->g;
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * tq_conv_h_out(g) * tq_conv_w_out(g);
    float *xd = j->slots + (size_t)t * fwd_slot_floats(g), *yw = xd + in_size;
    float *gs = yw + (size_t)g->c_out * wide_cols(j->gd);
    for (int s = j->n * t / j->ntasks; s < j->n * (t + 1) / j->ntasks; s++) {
        s2d_input(xd, j->x + (size_t)s * in_size, g);
        conv_sample_taps(j->y + (size_t)s * out_size, yw, gs, xd, j->wkp, j->b, j->gd, &j->inner);
    }
}

#ifdef TQ_HAVE_X86_KERNELS
typedef struct gfwd_job {
    float *y, *slots;
    const float *x, *wt, *b;
    const int *ri, *pi;
    int n, ntasks;
    const tq_conv_shape *g;
    tq_exec inner;
} gfwd_job;

/* samples n*t/T .. n*(t+1)/T - 1 of the gathered forward: Y^T into slot t, then Y + b */
static void gfwd_task(void *arg, int t)
{
    const gfwd_job *j = arg;
    const tq_conv_shape *g = j->g;
    const int np = tq_conv_h_out(g) * tq_conv_w_out(g), rows = tq_conv_col_rows(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    float *yt = j->slots + (size_t)t * np * g->c_out;
    for (int s = j->n * t / j->ntasks; s < j->n * (t + 1) / j->ntasks; s++) {
        const int last = s + 1 >= j->n * (t + 1) / j->ntasks; /* next: the task's next sample */
        tq_gemm_gather_ex_f32(yt, j->x + (size_t)s * in_size, j->ri, j->pi, j->wt, np, g->c_out,
                              rows, g->c_out, g->c_out, 0,
                              last ? NULL : j->x + (size_t)(s + 1) * in_size, in_size, &j->inner);
        transpose_bias(j->y + (size_t)s * g->c_out * np, yt, np, g->c_out, j->b);
    }
}

/* the gathered forward: W^T (CKK, C_out), then one slot of Y^T per task */
static GATHER_CALL void conv_forward_gather(float *y, float *scratch, const float *x,
                                            const float *w, const float *b, int n,
                                            const tq_conv_shape *g, const tq_exec *ex)
{
    const int rows = tq_conv_col_rows(g);
    int ri[GATHER_MAX], pi[GATHER_MAX];
    tq_conv_gather_offsets(ri, pi, g);
    float *wt = scratch;
    transpose_bias(wt, w, g->c_out, rows, NULL);
    gfwd_job j = {y, wt + (size_t)g->c_out * rows, x, wt, b, ri, pi, n, conv_tasks(ex), g,
                  tq_exec_serial(ex)};
    run_tasks(ex, gfwd_task, &j, j.ntasks);
}
#endif

void tq_conv_forward_f32(float *y, float *scratch, const float *x, const float *w,
                         const float *b, int n, const tq_conv_shape *g)
{
    tq_conv_forward_ex_f32(y, scratch, x, w, b, n, g, NULL);
}

void tq_conv_forward_ex_f32(float *y, float *scratch, const float *x, const float *w,
                            const float *b, int n, const tq_conv_shape *g, const tq_exec *ex)
{
    TQ_ASSERT(y && scratch && x && w && b && n >= 1 && tq_conv_shape_valid(g));
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
#ifdef TQ_HAVE_X86_KERNELS
    if (use_gather(g, ex)) {
        conv_forward_gather(y, scratch, x, w, b, n, g, ex);
        return;
    }
#endif
    if (use_s2d(g)) {
        const tq_conv_shape gd = s2d_shape(g);
        float *wk = scratch, *wkp = wk + (size_t)g->c_out * rows;
        if (tq_gemm_fast_ex(ex)) { /* one matrix of all taps, tap-major columns */
            s2d_weight_rows(wk, w, g);
            tq_gemm_pack_a_ex_f32(wkp, wk, g->c_out, rows, rows, 0, ex);
        } else {
            s2d_weights(wk, w, g);
            pack_taps(wkp, wk, &gd, 0, ex);
        }
        fwd_job j = {y, wkp + taps_packed_floats(&gd, 0), x, wkp, b, n, conv_tasks(ex), g, &gd,
                     tq_exec_serial(ex)};
        run_tasks(ex, fwd_task, &j, j.ntasks);
        return;
    }
    float *col = scratch, *gs = scratch + col_floats(g);
    for (int s = 0; s < n; s++) {
        float *ys = y + (size_t)s * out_size;
        /* bias first, then accumulate W_row * X_col onto it */
        for (int o = 0; o < g->c_out; o++)
            for (int p = 0; p < np; p++)
                ys[(size_t)o * np + p] = b[o];
        conv_sample(ys, col, gs, x + (size_t)s * in_size, w, g, ex);
    }
}

/* xt[(h*Wd + w)*Cd + (c*S + si)*S + sj] = x[c][h*S + si][w*S + sj]: the space-to-depth
 * image transposed, so that a tap's shifted X^T is a plain row-major (cols, Cd) matrix */
static void s2d_input_t(float *restrict xt, const float *restrict x, const tq_conv_shape *g)
{
    const int S = g->stride, H = g->h_in, W = g->w_in, Wd = W / S;
    const int Cd = g->c_in * S * S;
    /* runs of S pixels (sj = 0..S-1) are contiguous on both sides; one input row at a time,
     * its runs copied with a constant-size memcpy for S = 2, 4 (a plain loop became a
     * library memmove call per run) */
    for (int c = 0; c < g->c_in; c++)
        for (int h = 0; h < H; h++) {
            const int hd = h / S, si = h % S;
            const float *src = x + ((size_t)c * H + h) * W;
            float *dst = xt + (size_t)hd * Wd * Cd + (size_t)(c * S + si) * S;
            if (S == 4)
                for (int wd = 0; wd < Wd; wd++)
                    memcpy(dst + (size_t)wd * Cd, src + 4 * wd, 4 * sizeof *src);
            else if (S == 2)
                for (int wd = 0; wd < Wd; wd++)
                    memcpy(dst + (size_t)wd * Cd, src + 2 * wd, 2 * sizeof *src);
            else
                for (int wd = 0; wd < Wd; wd++)
                    for (int sj = 0; sj < S; sj++)
                        dst[(size_t)wd * Cd + sj] = src[wd * S + sj];
        }
}

/* x[c][h*S + si][w*S + sj] = xd[(c*S + si)*S + sj][h][w] (inverse of s2d_input), one output
 * row at a time: its S phases interleaved (in registers for S = 2, 4) */
static void d2s_input(float *restrict x, const float *restrict xd, const tq_conv_shape *g)
{
    const int S = g->stride, H = g->h_in, W = g->w_in, Hd = H / S, Wd = W / S;
    const size_t plane = (size_t)Hd * Wd;
    for (int c = 0; c < g->c_in; c++)
        for (int h = 0; h < H; h++) {
            float *dst = x + ((size_t)c * H + h) * W;
            const int si = h % S, hd = h / S;
            const float *src = xd + ((size_t)((c * S + si) * S) * Hd + hd) * Wd;
            int w0 = 0;
#if defined(__GNUC__)
            if (S == 2) /* two phases interleaved: 4 outputs of each */
                for (; w0 + 4 <= Wd; w0 += 4) {
                    s2d_v4f e, o;
                    memcpy(&e, src + w0, sizeof e);
                    memcpy(&o, src + plane + w0, sizeof o);
                    const s2d_v4i lo = {0, 4, 1, 5}, hi = {2, 6, 3, 7};
                    s2d_v4f r0 = __builtin_shuffle(e, o, lo), r1 = __builtin_shuffle(e, o, hi);
                    memcpy(dst + 2 * w0, &r0, sizeof r0);
                    memcpy(dst + 2 * w0 + 4, &r1, sizeof r1);
                }
            else if (S == 4) /* 4 x 4 blocks transposed (the inverse of s2d_input's) */
                for (; w0 + 4 <= Wd; w0 += 4)
                    tq_transpose4(dst + 4 * w0, 4, src + w0, plane);
#endif
            for (int w = w0; w < Wd; w++)
                for (int sj = 0; sj < S; sj++)
                    dst[w * S + sj] = src[sj * plane + w];
        }
}

typedef struct bwd_job {
    float *slots, *dx;
    const float *dy, *x, *wkt;
    int n, ntasks;
    const tq_conv_shape *g, *gd;
    tq_exec inner;
    int taps_chain; /* wkt holds one packed (Cd, taps*C_out) matrix for tq_gemm_taps_ex_f32 */
    const int *ri, *pi; /* the gathered weight gradient's offsets (use_gather), else NULL */
} bwd_job;

/* slot t of the backward: a partial weight gradient (C_out, taps*Cd), then the temporaries */
static float *bwd_slot(const bwd_job *j, int t)
{
    return j->slots + (size_t)t * ((size_t)j->g->c_out * tq_conv_col_rows(j->g) +
                                   bwd_slot_floats(j->g));
}

/* Samples s0 .. s1-1: their weight gradient into dwk (overwritten), their dx. tmp: dyp |
 * dyw | xt | dxd | GEMM scratch. */
static void bwd_samples(float *dwk, float *tmp, const bwd_job *j, int s0, int s1)
{
    const tq_conv_shape *g = j->g, *gd = j->gd;
    const int rows = tq_conv_col_rows(g), Cd = gd->c_in, Kd = gd->k, Hd = gd->h_in;
    const int Wd = gd->w_in, ho = tq_conv_h_out(g), wo = tq_conv_w_out(g), nw = wide_cols(gd);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in, np = (size_t)ho * wo;
    float *dyp = tmp, *dyw = dyp + tq_gemm_packed_a_size_f32(g->c_out, nw);
    float *xt = dyw + (size_t)g->c_out * nw, *dxd = xt + xt_floats(g), *gs = dxd + in_size;
    const size_t tstep = tap_packed_floats(gd, 1);
    const tq_exec *ex = &j->inner;
    for (int s = s0; s < s1; s++) {
        const float *dys = j->dy + (size_t)s * g->c_out * np;
#ifdef TQ_HAVE_X86_KERNELS
        if (j->ri) { /* dW^T (CKK, C_out) (+)= X_col dY^T, dY^T where dyp would be */
            transpose_bias(dyp, dys, g->c_out, (int)np, NULL);
            tq_gemm_gather_ex_f32(dwk, j->x + (size_t)s * in_size, j->pi, j->ri, dyp, rows,
                                  g->c_out, (int)np, g->c_out, g->c_out,
                                  s > s0 ? TQ_GEMM_ACCUMULATE : 0u,
                                  s + 1 < s1 ? j->x + (size_t)(s + 1) * in_size : NULL,
                                  in_size, ex);
            if (!j->dx)
                continue;
        }
#endif
        for (int o = 0; o < g->c_out; o++)
            for (int oh = 0; oh < ho; oh++) {
                float *d = dyw + (size_t)o * nw + (size_t)oh * Wd;
                const float *src = dys + ((size_t)o * ho + oh) * wo;
                for (int ow = 0; ow < wo; ow++)
                    d[ow] = src[ow];
                for (int ow = wo; ow < Wd && oh * Wd + ow < nw; ow++)
                    d[ow] = 0.0f;
            }
        if (!j->ri) {
            s2d_input_t(xt, j->x + (size_t)s * in_size, g);
            /* dY_wide packed once for the Kd GEMMs that share it */
            tq_gemm_pack_a_ex_f32(dyp, dyw, g->c_out, nw, nw, 0, ex);
            for (int ki = 0; ki < Kd; ki++)
                tq_gemm_ex_f32(dwk + (size_t)ki * Kd * Cd, gs, dyp, xt + (size_t)ki * Wd * Cd,
                               g->c_out, Kd * Cd, nw, 0, Cd, rows,
                               TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT |
                                   (s > s0 ? TQ_GEMM_ACCUMULATE : 0u), ex);
        }
        if (!j->dx)
            continue;
        const int pad = (Kd - 1) * Wd + (Kd - 1), ldp = dpad_stride(gd);
        if (j->taps_chain) {
            /* dX_d (Cd, Hd*Wd) = sum over taps of W_tap^T dY shifted back by the tap, one
             * chain (tq_gemm_taps_ex_f32): dY_wide with pad zeros in front and zeros up to
             * Hd*Wd behind (in xt's room, xt_floats(), free once dW is done), read at pad -
             * shift. (wkt is one packed matrix here: the per-tap products below need the
             * reference's per-tap packing.) */
            float *dpad = xt;
            int off[TAPS_MAX];
            TQ_ASSERT(Kd * Kd <= TAPS_MAX);
            for (int o = 0; o < g->c_out; o++) {
                float *d = dpad + (size_t)o * ldp;
                for (int q = 0; q < pad; q++)
                    d[q] = 0.0f;
                memcpy(d + pad, dyw + (size_t)o * nw, (size_t)nw * sizeof *d);
                for (int q = pad + nw; q < ldp; q++)
                    d[q] = 0.0f;
            }
            for (int t = 0; t < Kd * Kd; t++)
                off[t] = pad - ((t / Kd) * Wd + t % Kd);
            tq_gemm_taps_ex_f32(dxd, j->wkt, dpad, off, Kd * Kd, Cd, Hd * Wd, g->c_out, ldp,
                                Hd * Wd, 0, ex);
            d2s_input(j->dx + (size_t)s * in_size, dxd, g);
            continue;
        }
        for (size_t i = 0; i < in_size; i++)
            dxd[i] = 0.0f;
        for (int tap = 0; tap < Kd * Kd; tap++)
            tq_gemm_ex_f32(dxd + (tap / Kd) * Wd + tap % Kd, gs, j->wkt + tap * tstep, dyw, Cd,
                           nw, g->c_out, 0, nw, Hd * Wd,
                           TQ_GEMM_A_PACKED | TQ_GEMM_B_DIRECT | TQ_GEMM_ACCUMULATE, ex);
        d2s_input(j->dx + (size_t)s * in_size, dxd, g);
    }
}

#define BWD_GROUPS TQ_MAX_THREADS

/* task t of T: groups G*t/T .. G*(t+1)/T - 1, each into its own partial, temporaries of slot t */
static void bwd_task(void *arg, int t)
{
    const bwd_job *j = arg;
    float *tmp = bwd_slot(j, t) + (size_t)j->g->c_out * tq_conv_col_rows(j->g);
    for (int q = BWD_GROUPS * t / j->ntasks; q < BWD_GROUPS * (t + 1) / j->ntasks; q++) {
        const int s0 = j->n * q / BWD_GROUPS, s1 = j->n * (q + 1) / BWD_GROUPS;
        if (s0 < s1)
            bwd_samples(bwd_slot(j, q), tmp, j, s0, s1);
    }
}

#ifdef TQ_HAVE_X86_KERNELS
/* the backward's tasks with the gathered weight gradient's offset tables */
static GATHER_CALL void run_bwd_gather(bwd_job *j, const tq_exec *ex)
{
    int ri[GATHER_MAX], pi[GATHER_MAX];
    tq_conv_gather_offsets(ri, pi, j->g);
    j->ri = ri, j->pi = pi;
    run_tasks(ex, bwd_task, j, j->ntasks);
    j->ri = j->pi = NULL;
}
#endif

/* Backward of conv_sample_taps for all samples. dW_taps (C_out, taps*Cd) += dY_wide * XT where
 * row p of XT holds the transposed image xt (Hd*Wd, Cd) at p + each tap's shift: for one
 * kernel row ki, the taps kj = 0..Kd-1 are the consecutive xt rows p + ki*Wd + kj, i.e. the
 * Kd*Cd floats from xt row p + ki*Wd on, so one GEMM per kernel row reads them in place
 * (row stride Cd, rows overlapping), no copy. Per tap dX_d += W_tap^T * dY_wide placed at
 * the tap's shift. The columns past W_out of dY_wide are zero so they add nothing. */
static void conv_backward_taps(float *dx, float *dw, float *scratch, const float *dy,
                               const float *x, const float *w, int n, const tq_conv_shape *g,
                               const tq_exec *ex)
{
    const tq_conv_shape gd = s2d_shape(g);
    const int rows = tq_conv_col_rows(g), Cd = gd.c_in, Kd = gd.k;
    const size_t dw_floats = (size_t)g->c_out * rows;
    float *dwk = scratch, *wk = dwk + dw_floats, *wkt = wk + dw_floats;
    /* the fast kernels' dX: one tap chain with A = all W_tap^T side by side (Cd, taps*C_out),
     * i.e. wk (taps*C_out, Cd) transposed */
    const int taps_chain = tq_gemm_fast_ex(ex);
    if (dx) {
        s2d_weights(wk, w, g);
        if (taps_chain)
            tq_gemm_pack_a_ex_f32(wkt, wk, Cd, Kd * Kd * g->c_out, Cd, TQ_GEMM_TRANS_A, ex);
        else
            pack_taps(wkt, wk, &gd, 1, ex);
    }
    const int gather = use_gather(g, ex);
    bwd_job j = {wkt + taps_packed_floats(&gd, 1), dx, dy, x, wkt, n, conv_tasks(ex), g, &gd,
                 tq_exec_serial(ex), taps_chain, NULL, NULL};
    if (!ex || ex->kernels != TQ_KERNELS_FAST) {
        /* the reference: one sum over the samples in order */
        bwd_samples(dwk, bwd_slot(&j, 0) + dw_floats, &j, 0, n);
    } else {
#ifdef TQ_HAVE_X86_KERNELS
        if (gather)
            run_bwd_gather(&j, ex);
        else
#endif
            run_tasks(ex, bwd_task, &j, j.ntasks);
        int first = 1;
        for (int q = 0; q < BWD_GROUPS; q++) {
            if (n * q / BWD_GROUPS == n * (q + 1) / BWD_GROUPS)
                continue; /* no samples */
            const float *part = bwd_slot(&j, q);
            for (size_t i = 0; i < dw_floats; i++)
                dwk[i] = first ? part[i] : dwk[i] + part[i];
            first = 0;
        }
    }
    if (gather) { /* dW^T (CKK, C_out) back to (C_out, CKK) */
        transpose_bias(dw, dwk, rows, g->c_out, NULL);
        return;
    }
    /* (C_out, taps*Cd) gradient back to the (C_out, C_in, K, K) layout */
    const int S = g->stride, K = g->k;
    for (int o = 0; o < g->c_out; o++)
        for (int c = 0; c < g->c_in; c++)
            for (int kid = 0; kid < Kd; kid++)
                for (int si = 0; si < S; si++)
                    for (int kjd = 0; kjd < Kd; kjd++)
                        for (int sj = 0; sj < S; sj++) {
                            int tap = kid * Kd + kjd, cd = (c * S + si) * S + sj;
                            int ki = kid * S + si, kj = kjd * S + sj;
                            dw[(((size_t)o * g->c_in + c) * K + ki) * K + kj] =
                                dwk[(size_t)o * rows + (size_t)tap * Cd + cd];
                        }
}

/* sum of x[0..n-1] in 8 independent lanes (vectorisable without reassociation) */
static float sum_f32(const float *x, int n)
{
    float lane[8] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    int p = 0;
    for (; p + 8 <= n; p += 8)
        for (int l = 0; l < 8; l++)
            lane[l] += x[p + l];
    for (int l = 0; p < n; p++, l++)
        lane[l] += x[p];
    for (int w = 4; w >= 1; w /= 2)
        for (int l = 0; l < w; l++)
            lane[l] += lane[l + w];
    return lane[0];
}

void tq_conv_backward_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                          const float *x, const float *w, int n, const tq_conv_shape *g)
{
    tq_conv_backward_ex_f32(dx, dw, db, scratch, dy, x, w, n, g, NULL);
}

void tq_conv_backward_ex_f32(float *dx, float *dw, float *db, float *scratch, const float *dy,
                             const float *x, const float *w, int n, const tq_conv_shape *g,
                             const tq_exec *ex)
{
    TQ_ASSERT(dw && db && scratch && dy && x && w && n >= 1 && tq_conv_shape_valid(g));
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const int chunk = chunk_cols(g);
    const size_t in_size = (size_t)g->c_in * g->h_in * g->w_in;
    const size_t out_size = (size_t)g->c_out * np;
    float *col = scratch, *gs = scratch + col_floats(g);
    for (int o = 0; o < g->c_out; o++)
        db[o] = 0.0f;
    for (int s = 0; s < n; s++)
        for (int o = 0; o < g->c_out; o++)
            db[o] += sum_f32(dy + (size_t)s * out_size + (size_t)o * np, np);
    if (use_s2d(g)) {
        conv_backward_taps(dx, dw, scratch, dy, x, w, n, g, ex);
        return;
    }
    for (int s = 0; s < n; s++) {
        const float *dys = dy + (size_t)s * out_size;
        const float *xs = x + (size_t)s * in_size;
        float *dxs = dx ? dx + (size_t)s * in_size : NULL;
        if (dxs)
            for (size_t i = 0; i < in_size; i++)
                dxs[i] = 0.0f;
        for (int p0 = 0; p0 < np; p0 += chunk) {
            int nc = np - p0 < chunk ? np - p0 : chunk;
            /* dW (C_out, CKK) (+)= dY (C_out, nc) * X_col^T, X_col^T packed straight from x.
             * The first chunk of the first sample overwrites. */
            tq_im2col_packed_t_f32(col, xs, p0, nc, g);
            tq_gemm_ex_f32(dw, gs, dys + p0, col, g->c_out, rows, nc, np, 0, rows,
                        TQ_GEMM_B_PACKED | (s > 0 || p0 > 0 ? TQ_GEMM_ACCUMULATE : 0u), ex);
            if (dxs) {
                /* dX_col (CKK, nc) = W_row^T * dY, reusing the column buffer, then col2im */
                tq_gemm_ex_f32(col, gs, w, dys + p0, rows, nc, g->c_out, rows, np, nc,
                            TQ_GEMM_TRANS_A, ex);
                tq_col2im_f32(dxs, col, p0, nc, g);
            }
        }
    }
}
