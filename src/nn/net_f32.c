/* tinyq — the paper's network (§IV-A) in float32 as a static plan on the layer kernels.
 *
 * Training workspace layout (floats, B = TQ_MAX_BATCH):
 *   stamp (8) | h1 (B, 16, 20, 20) | h2 (B, 32, 9, 9) | h3 (B, 256) | g (B, 6400) | scratch
 * The stamp records which (params, x, n) the saved activations belong to, so a backward after
 * a forward of other parameters (a target network sharing the workspace) or a second backward
 * is refused (TQ_ERR_STATE) instead of computing wrong gradients.
 * h1..h3 are the post-ReLU activations (ReLU's derivative needs only its output). The
 * backward reuses each h as the masked gradient of its layer once that layer's own backward
 * has read it, and one buffer g for the unmasked gradients dh3, dh2, dh1 in turn.
 *
 * Batch-1 workspace: h1 (6400) | h2 (2592) | h3 (256) | col (256, CHUNK = TQ_GEMM_NR = 12)
 * in the packed-B layout | the layer's packed weights (packed A). The fast kernels use col
 * and the weights' room as one: W^T then Y^T of the gathered convolution (conv_relu_gather). */
#include "tinyq/net.h"

#include "tinyq/act.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"
#include "tinyq/gemm.h"
#include "tinyq/init.h"

#include <string.h>

#include "conv_gather.h" /* tq_conv_gather_offsets */
#include "gemm_fast.h" /* TQ_HAVE_X86_KERNELS: the gathered batch-1 convolution */
#include "net_layout.h" /* OFF_* offsets of the parameter block */

#define FC1_IN TQ_NET_H2_SIZE
#define FC1_OUT TQ_NET_H3_SIZE
#define FC2_OUT TQ_NET_N_ACTIONS
#define CHUNK TQ_GEMM_NR /* output positions per im2col chunk in the batch-1 forward: one panel */

static const tq_conv_shape conv1 = {4, 84, 84, 16, 8, 4, 0};
static const tq_conv_shape conv2 = {16, 20, 20, 32, 4, 2, 0};

static size_t zmax(size_t a, size_t b) { return a > b ? a : b; }

static size_t ws_scratch_floats(void)
{
    size_t s = tq_conv_scratch_size_f32(&conv1);
    s = zmax(s, tq_conv_scratch_size_f32(&conv2));
    s = zmax(s, tq_dense_scratch_size_f32(TQ_MAX_BATCH, FC1_IN, FC1_OUT));
    return zmax(s, tq_dense_scratch_size_f32(TQ_MAX_BATCH, FC1_OUT, FC2_OUT));
}

#define ACT_FLOATS ((size_t)TQ_NET_H1_SIZE + TQ_NET_H2_SIZE + TQ_NET_H3_SIZE)

/* The forward's record of what the saved activations belong to; kept in the first
 * STAMP_FLOATS floats of the training workspace (memcpy, the workspace has float alignment). */
typedef struct ws_stamp {
    uint32_t magic; /* STAMP_VALID after a forward, 0 once a backward used the activations */
    int32_t n;
    const float *params, *x;
} ws_stamp;
#define STAMP_FLOATS 8
#define STAMP_VALID 0x7451ac7fu
typedef char ws_stamp_fits[(sizeof(ws_stamp) <= STAMP_FLOATS * sizeof(float)) ? 1 : -1];

size_t tq_net_train_ws_size_f32(void)
{
    return STAMP_FLOATS + ACT_FLOATS * TQ_MAX_BATCH + (size_t)TQ_NET_H1_SIZE * TQ_MAX_BATCH +
           ws_scratch_floats();
}

static size_t infer_scratch_floats(void)
{
    size_t col = (size_t)zmax((size_t)tq_conv_col_rows(&conv1), (size_t)tq_conv_col_rows(&conv2));
    /* the packed weights of a layer (the GEMMs with packed A and B need no scratch) */
    size_t g = tq_gemm_packed_a_size_f32(16, tq_conv_col_rows(&conv1));
    g = zmax(g, tq_gemm_packed_a_size_f32(32, tq_conv_col_rows(&conv2)));
    g = zmax(g, tq_gemm_scratch_size_f32(1, FC1_OUT, FC1_IN, TQ_GEMM_TRANS_B));
    g = zmax(g, tq_gemm_scratch_size_f32(1, FC2_OUT, FC1_OUT, TQ_GEMM_TRANS_B));
    return col * CHUNK + g;
}

size_t tq_net_infer_ws_size_f32(void)
{
    return ACT_FLOATS + infer_scratch_floats();
}

void tq_net_mem_map_get(tq_net_mem_map *map)
{
    TQ_ASSERT(map);
    const size_t f = sizeof(float);
    map->max_batch = TQ_MAX_BATCH;
    map->params = (size_t)TQ_NET_N_PARAMS * f;
    map->grads = (size_t)TQ_NET_N_PARAMS * f;
    map->adam = 2 * (size_t)TQ_NET_N_PARAMS * f;
    map->activations = ACT_FLOATS * TQ_MAX_BATCH * f;
    map->scratch = (STAMP_FLOATS + (size_t)TQ_NET_H1_SIZE * TQ_MAX_BATCH + ws_scratch_floats()) * f;
    map->infer_activations = ACT_FLOATS * f;
    map->infer_scratch = infer_scratch_floats() * f;
}

void tq_net_init_f32(float *params, tq_rng *rng)
{
    TQ_ASSERT(params && rng);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        float *p = params + t[i].offset;
        if (t[i].ndim == 1) {
            for (size_t j = 0; j < t[i].count; j++)
                p[j] = 0.0f;
            continue;
        }
        /* torch fan computation: dim 1 and dim 0 times the receptive field */
        int receptive = t[i].ndim == 4 ? t[i].shape[2] * t[i].shape[3] : 1;
        tq_xavier_uniform_f32(p, t[i].count, t[i].shape[1] * receptive,
                              t[i].shape[0] * receptive, rng);
    }
}

typedef struct ws_parts {
    float *h1, *h2, *h3, *g, *scratch;
} ws_parts;

static ws_parts split_ws(float *ws)
{
    ws_parts w;
    w.h1 = ws + STAMP_FLOATS;
    w.h2 = w.h1 + (size_t)TQ_NET_H1_SIZE * TQ_MAX_BATCH;
    w.h3 = w.h2 + (size_t)TQ_NET_H2_SIZE * TQ_MAX_BATCH;
    w.g = w.h3 + (size_t)TQ_NET_H3_SIZE * TQ_MAX_BATCH;
    w.scratch = w.g + (size_t)TQ_NET_H1_SIZE * TQ_MAX_BATCH;
    return w;
}

tq_status tq_net_forward_f32(float *q, float *ws, const float *params, const float *x, int n)
{
    return tq_net_forward_ex_f32(q, ws, params, x, n, NULL);
}

tq_status tq_net_forward_ex_f32(float *q, float *ws, const float *params, const float *x, int n,
                                const tq_exec *ex)
{
    if (!q || !ws || !params || !x || n < 1 || n > TQ_MAX_BATCH)
        return TQ_ERR_ARG;
    ws_parts w = split_ws(ws);
    tq_conv_forward_ex_f32(w.h1, w.scratch, x, params + OFF_C1W, params + OFF_C1B, n, &conv1,
                           ex);
    tq_relu_forward_f32(w.h1, w.h1, (size_t)n * TQ_NET_H1_SIZE);
    tq_conv_forward_ex_f32(w.h2, w.scratch, w.h1, params + OFF_C2W, params + OFF_C2B, n, &conv2,
                           ex);
    tq_relu_forward_f32(w.h2, w.h2, (size_t)n * TQ_NET_H2_SIZE);
    tq_dense_forward_ex_f32(w.h3, w.scratch, w.h2, params + OFF_F1W, params + OFF_F1B, n, FC1_IN,
                            FC1_OUT, ex);
    tq_relu_forward_f32(w.h3, w.h3, (size_t)n * TQ_NET_H3_SIZE);
    tq_dense_forward_ex_f32(q, w.scratch, w.h3, params + OFF_F2W, params + OFF_F2B, n, FC1_OUT,
                            FC2_OUT, ex);
    ws_stamp st = {STAMP_VALID, n, params, x};
    memcpy(ws, &st, sizeof st);
    return TQ_OK;
}

/* the two forwards of tq_net_forward2_ex_f32, one a task */
typedef struct fwd2_job {
    float *q[2], *ws[2];
    const float *params[2], *x[2];
    int n;
    tq_exec one;
    tq_status st[2];
} fwd2_job;

static void fwd2_task(void *arg, int t)
{
    fwd2_job *j = arg;
    j->st[t] = tq_net_forward_ex_f32(j->q[t], j->ws[t], j->params[t], j->x[t], j->n, &j->one);
}

tq_status tq_net_forward2_ex_f32(float *q_a, float *ws_a, const float *params_a,
                                 const float *x_a, float *q_b, float *ws_b,
                                 const float *params_b, const float *x_b, int n,
                                 const tq_exec *ex)
{
    if (ws_a == ws_b)
        return TQ_ERR_ARG;
    if (tq_exec_tasks(ex) != 2) {
        tq_status st = tq_net_forward_ex_f32(q_a, ws_a, params_a, x_a, n, ex);
        return st != TQ_OK ? st : tq_net_forward_ex_f32(q_b, ws_b, params_b, x_b, n, ex);
    }
    fwd2_job j = {{q_a, q_b}, {ws_a, ws_b}, {params_a, params_b}, {x_a, x_b}, n,
                  tq_exec_serial(ex), {TQ_OK, TQ_OK}};
    ex->parallel_for(ex->pool, fwd2_task, &j, 2);
    return j.st[0] != TQ_OK ? j.st[0] : j.st[1];
}

tq_status tq_net_backward_f32(float *grads, float *ws, const float *params, const float *x,
                              const float *dq, int n)
{
    return tq_net_backward_ex_f32(grads, ws, params, x, dq, n, NULL);
}

tq_status tq_net_backward_ex_f32(float *grads, float *ws, const float *params, const float *x,
                                 const float *dq, int n, const tq_exec *ex)
{
    if (!grads || !ws || !params || !x || !dq || n < 1 || n > TQ_MAX_BATCH)
        return TQ_ERR_ARG;
    ws_stamp st;
    memcpy(&st, ws, sizeof st);
    if (st.magic != STAMP_VALID || st.n != n || st.params != params || st.x != x)
        return TQ_ERR_STATE;
    st.magic = 0; /* the backward overwrites the activations it reads */
    memcpy(ws, &st, sizeof st);
    ws_parts w = split_ws(ws);
    /* fc2: dh3 into g, then the ReLU mask turns h3 into dz3 */
    tq_dense_backward_ex_f32(w.g, grads + OFF_F2W, grads + OFF_F2B, w.scratch, dq, w.h3,
                             params + OFF_F2W, n, FC1_OUT, FC2_OUT, ex);
    tq_relu_backward_f32(w.h3, w.g, w.h3, (size_t)n * TQ_NET_H3_SIZE);
    /* fc1 (its input h2 is still intact): dh2 into g, h2 becomes dz2 */
    tq_dense_backward_ex_f32(w.g, grads + OFF_F1W, grads + OFF_F1B, w.scratch, w.h3, w.h2,
                             params + OFF_F1W, n, FC1_IN, FC1_OUT, ex);
    tq_relu_backward_f32(w.h2, w.g, w.h2, (size_t)n * TQ_NET_H2_SIZE);
    /* conv2: dh1 into g, h1 becomes dz1 */
    tq_conv_backward_ex_f32(w.g, grads + OFF_C2W, grads + OFF_C2B, w.scratch, w.h2, w.h1,
                            params + OFF_C2W, n, &conv2, ex);
    tq_relu_backward_f32(w.h1, w.g, w.h1, (size_t)n * TQ_NET_H1_SIZE);
    /* conv1: the input needs no gradient */
    tq_conv_backward_ex_f32(NULL, grads + OFF_C1W, grads + OFF_C1B, w.scratch, w.h1, x,
                            params + OFF_C1W, n, &conv1, ex);
    return TQ_OK;
}

#ifdef TQ_HAVE_X86_KERNELS
/* the network's largest im2col rows (C_in K K) and output positions, for the offset tables */
#define GATHER_MAX_ROWS 256
#define GATHER_MAX_POS 400

/* 1 if the fast kernels' gathered batch-1 convolution takes g: no padding, C_out a multiple
 * of the gathered tile's 16 columns, the tables and W^T | Y^T fit (both layers do) */
static int infer_gather(const tq_conv_shape *g, const tq_exec *ex)
{
    const size_t rows = (size_t)tq_conv_col_rows(g);
    const size_t np = (size_t)tq_conv_h_out(g) * (size_t)tq_conv_w_out(g);
    return tq_gemm_fast_ex(ex) && g->pad == 0 && g->c_out % 16 == 0 &&
           rows <= GATHER_MAX_ROWS && np <= GATHER_MAX_POS &&
           (rows + np) * (size_t)g->c_out <= infer_scratch_floats();
}

/* The fast kernels' conv + bias + ReLU of one sample with the patches read where they lie
 * (tq_gemm_gather_ex_f32), no im2col copy: Y^T (positions, C_out) = b + patches x W^T, in
 * the depth blocks of TQ_GEMM_FAST_KC that tq_gemm_ex_f32 sums (the chunked path below), the
 * depths in im2col's order (c, ki, kj): every element the same chain as that path, so the
 * same bits. Then Y = ReLU(Y^T)^T. s: W^T (rows, C_out) | Y^T. The offset tables live on
 * this call's stack only (not inlined: the firmware build never takes this path). */
static __attribute__((noinline)) void conv_relu_gather(float *y, float *s, const float *x,
                                                       const float *wt, const float *b,
                                                       const tq_conv_shape *g,
                                                       const tq_exec *ex)
{
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
    const int co = g->c_out;
    int ri[GATHER_MAX_POS], pi[GATHER_MAX_ROWS];
    tq_conv_gather_offsets(ri, pi, g);
    float *wtt = s, *yt = s + (size_t)rows * co;
    for (int o = 0; o < co; o++)
        for (int r = 0; r < rows; r++)
            wtt[(size_t)r * co + o] = wt[(size_t)o * rows + r];
    for (int p = 0; p < np; p++)
        memcpy(yt + (size_t)p * co, b, (size_t)co * sizeof *b);
    for (int pc = 0; pc < rows; pc += TQ_GEMM_FAST_KC) {
        const int kc = rows - pc < TQ_GEMM_FAST_KC ? rows - pc : TQ_GEMM_FAST_KC;
        tq_gemm_gather_ex_f32(yt, x, ri, pi + pc, wtt + (size_t)pc * co, np, co, kc, co, co,
                              TQ_GEMM_ACCUMULATE, NULL, 0, ex);
    }
    for (int o = 0; o < co; o++)
        for (int p = 0; p < np; p++) {
            const float v = yt[(size_t)p * co + o];
            y[(size_t)o * np + p] = v > 0.0f ? v : 0.0f;
        }
}
#endif

/* conv + bias + ReLU of one sample, CHUNK output positions at a time; the weights are packed
 * once (into gs) for all chunks. The fast kernels gather the patches in place where the shape
 * allows (conv_relu_gather, the network's two layers): the same products summed in the same
 * order, so the same bits. */
static void conv_relu_chunked(float *y, float *col, float *gs, const float *x, const float *wt,
                              const float *b, const tq_conv_shape *g, const tq_exec *ex)
{
    const int rows = tq_conv_col_rows(g), np = tq_conv_h_out(g) * tq_conv_w_out(g);
#ifdef TQ_HAVE_X86_KERNELS
    if (infer_gather(g, ex)) {
        conv_relu_gather(y, col, x, wt, b, g, ex);
        return;
    }
#endif
    tq_gemm_pack_a_ex_f32(gs, wt, g->c_out, rows, rows, 0, ex);
    for (int p0 = 0; p0 < np; p0 += CHUNK) {
        int nc = np - p0 < CHUNK ? np - p0 : CHUNK;
        tq_im2col_packed_f32(col, x, p0, nc, g);
        for (int o = 0; o < g->c_out; o++)
            for (int j = 0; j < nc; j++)
                y[(size_t)o * np + p0 + j] = b[o];
        tq_gemm_ex_f32(y + p0, NULL, gs, col, g->c_out, nc, rows, 0, 0, np,
                       TQ_GEMM_ACCUMULATE | TQ_GEMM_A_PACKED | TQ_GEMM_B_PACKED, ex);
    }
    tq_relu_forward_f32(y, y, (size_t)g->c_out * np);
}

tq_status tq_net_infer_f32(float *q, float *infer_ws, const float *params, const float *x)
{
    return tq_net_infer_ex_f32(q, infer_ws, params, x, NULL);
}

tq_status tq_net_infer_ex_f32(float *q, float *infer_ws, const float *params, const float *x,
                              const tq_exec *ex)
{
    if (!q || !infer_ws || !params || !x)
        return TQ_ERR_ARG;
    float *h1 = infer_ws, *h2 = h1 + TQ_NET_H1_SIZE, *h3 = h2 + TQ_NET_H2_SIZE;
    float *col = h3 + TQ_NET_H3_SIZE;
    float *gs = col + (size_t)CHUNK * (size_t)zmax((size_t)tq_conv_col_rows(&conv1),
                                                   (size_t)tq_conv_col_rows(&conv2));
    conv_relu_chunked(h1, col, gs, x, params + OFF_C1W, params + OFF_C1B, &conv1, ex);
    conv_relu_chunked(h2, col, gs, h1, params + OFF_C2W, params + OFF_C2B, &conv2, ex);
    /* batch 1 dense layers run as dot products: no scratch */
    tq_dense_forward_ex_f32(h3, NULL, h2, params + OFF_F1W, params + OFF_F1B, 1, FC1_IN, FC1_OUT,
                            ex);
    tq_relu_forward_f32(h3, h3, TQ_NET_H3_SIZE);
    tq_dense_forward_ex_f32(q, NULL, h3, params + OFF_F2W, params + OFF_F2B, 1, FC1_OUT, FC2_OUT,
                            ex);
    return TQ_OK;
}
