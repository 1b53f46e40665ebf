/* tinyq — float <-> int8 conversion and calibration (the float side of the int8 network). */
#include "tinyq/quant.h"

#include <math.h>
#include <string.h>

#include "tinyq/act.h"
#include "tinyq/config.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"

static const tq_conv_shape conv1 = {4, 84, 84, 16, 8, 4, 0};
static const tq_conv_shape conv2 = {16, 20, 20, 32, 4, 2, 0};

/* parameter block offsets (net.h's table order) */
enum {
    C1W = 0,
    C1B = C1W + 16 * 256,
    C2W = C1B + 16,
    C2B = C2W + 32 * 256,
    F1W = C2B + 32,
    F1B = F1W + 256 * 2592,
    F2W = F1B + 256,
    F2B = F2W + 5 * 256,
    PEND = F2B + 5
};
_Static_assert(PEND == TQ_NET_N_PARAMS, "parameter layout");

tq_quant_config tq_quant_default_config(void)
{
    tq_quant_config c;
    c.percentile = 0.9999;
    return c;
}

void tq_quant_calib_init(tq_quant_calib *c)
{
    TQ_ASSERT(c != NULL);
    memset(c, 0, sizeof *c);
}

static size_t conv_scratch(void)
{
    size_t a = tq_conv_scratch_size_f32(&conv1), b = tq_conv_scratch_size_f32(&conv2);
    return a > b ? a : b;
}

size_t tq_quant_calib_ws_size_f32(void)
{
    return (size_t)TQ_NET_H1_SIZE + TQ_NET_H2_SIZE + TQ_NET_H3_SIZE + conv_scratch();
}

/* ---- GPTQ ------------------------------------------------------------------------------ */

enum { HS1 = 0, HS2 = HS1 + 256 * 256, HS3 = HS2 + 256 * 256, HSEND = HS3 + 2592 * 2592 };

size_t tq_quant_hessian_size_f64(void)
{
    return (size_t)HSEND;
}

size_t tq_quant_gptq_ws_size_f64(void)
{
    return (size_t)2592 * 2592 + (size_t)256 * 2592 + 2592;
}

void tq_quant_calib_use_hessian(tq_quant_calib *c, double *h)
{
    TQ_ASSERT(c != NULL && h != NULL);
    memset(h, 0, sizeof(double) * (size_t)HSEND);
    c->hess = h;
}

/* h (n, n) lower triangle += v v^T over v's nonzero entries (idx, val: scratch of n) */
static void rank1(double *h, const float *v, int n, int *idx, double *val)
{
    int m = 0;
    for (int i = 0; i < n; i++)
        if (v[i] != 0.0f)
            idx[m] = i, val[m++] = (double)v[i];
    for (int a = 0; a < m; a++) {
        double *row = h + (size_t)idx[a] * (size_t)n, va = val[a];
        for (int b = 0; b <= a; b++)
            row[idx[b]] += va * val[b];
    }
}

/* one patch of a valid (no padding) convolution input, (c, ki, kj) order */
static void patch(float *p, const float *x, const tq_conv_shape *g, int oy, int ox)
{
    int k = g->k, t = 0;
    for (int c = 0; c < g->c_in; c++)
        for (int a = 0; a < k; a++)
            for (int b = 0; b < k; b++)
                p[t++] = x[((size_t)c * g->h_in + (size_t)(oy * g->stride + a)) * g->w_in +
                           (size_t)(ox * g->stride + b)];
}

/* pass 1: conv1's patches (one output position in 8, rotating with the stack count: 50 of
 * 400 per stack), all of conv2's 81 patches, fc1's input */
static void hess_observe(tq_quant_calib *c, const float *x, const float *h1, const float *h2)
{
    float p[2592];
    int idx[2592];
    double val[2592];
    int pos = 0;
    for (int oy = 0; oy < 20; oy++)
        for (int ox = 0; ox < 20; ox++, pos++)
            if ((pos + (int)(c->stacks[1] % 8)) % 8 == 0) {
                patch(p, x, &conv1, oy, ox);
                rank1(c->hess + HS1, p, 256, idx, val);
            }
    for (int oy = 0; oy < 9; oy++)
        for (int ox = 0; ox < 9; ox++) {
            patch(p, h1, &conv2, oy, ox);
            rank1(c->hess + HS2, p, 256, idx, val);
        }
    rank1(c->hess + HS3, h2, 2592, idx, val);
}

tq_status tq_quant_gptq_layer(int8_t *q, double *ws, double *h, const float *w,
                              const float *scale, int rows, int n)
{
    if (!q || !ws || !h || !w || !scale || rows < 1 || n < 1)
        return TQ_ERR_ARG;
    const size_t N = (size_t)n;
    double *X = ws, *W = ws + N * N, *col = W + (size_t)rows * N;
    for (size_t i = 0; i < N; i++) /* the full symmetric matrix */
        for (size_t j = 0; j < i; j++)
            h[j * N + i] = h[i * N + j];
    double mean = 0.0;
    for (size_t i = 0; i < N; i++)
        mean += h[i * N + i];
    mean /= (double)n;
    double damp = mean > 0.0 ? 0.01 * mean : 1.0;
    for (size_t i = 0; i < N; i++) {
        if (h[i * N + i] == 0.0)
            h[i * N + i] = 1.0; /* an input never seen: its column moves nothing */
        h[i * N + i] += damp;
    }
    /* R = h with both indices reversed (a 180-degree turn of the matrix), Cholesky R = L L^T
     * in place, X = L^-1. Then U = P X P (P the reversal) is upper triangular with
     * U^T U = h^-1: GPTQ's Cholesky factor of the inverse Hessian, U[i][j] =
     * X[n-1-i][n-1-j]. */
    for (size_t k = 0; k < N * N / 2; k++) {
        double t = h[k];
        h[k] = h[N * N - 1 - k];
        h[N * N - 1 - k] = t;
    }
    for (size_t i = 0; i < N; i++)
        for (size_t j = 0; j <= i; j++) {
            double sum = h[i * N + j];
            const double *ri = h + i * N, *rj = h + j * N;
            for (size_t k = 0; k < j; k++)
                sum -= ri[k] * rj[k];
            if (i == j) {
                if (!(sum > 0.0) || !isfinite(sum))
                    return TQ_ERR_RANGE;
                h[i * N + i] = sqrt(sum);
            } else {
                h[i * N + j] = sum / h[j * N + j];
            }
        }
    for (size_t j = 0; j < N; j++) { /* column j of L^-1 by forward substitution */
        col[j] = 1.0 / h[j * N + j];
        X[j * N + j] = col[j];
        for (size_t i = j + 1; i < N; i++) {
            double sum = 0.0;
            const double *ri = h + i * N;
            for (size_t k = j; k < i; k++)
                sum -= ri[k] * col[k];
            col[i] = sum / h[i * N + i];
            X[i * N + j] = col[i];
        }
    }
    for (size_t i = 0; i < (size_t)rows * N; i++)
        W[i] = (double)w[i];
    for (size_t i = 0; i < N; i++) {
        const double *u = X + (N - 1 - i) * N; /* U[i][j] = u[n-1-j] */
        double d = u[N - 1 - i];
        for (int r = 0; r < rows; r++) {
            double *wr = W + (size_t)r * N, s = (double)scale[r];
            double v = llround(wr[i] / s);
            v = v > 127.0 ? 127.0 : v < -127.0 ? -127.0 : v;
            q[(size_t)r * N + i] = (int8_t)v;
            double err = (wr[i] - v * s) / d;
            for (size_t j = i + 1; j < N; j++)
                wr[j] -= err * u[N - 1 - j];
        }
    }
    return TQ_OK;
}

tq_status tq_quant_gptq_s8(tq_net_s8 *m, double *ws, const float *params,
                           const tq_net_s8_scales *s, tq_quant_calib *c)
{
    if (!m || !ws || !params || !s || !c)
        return TQ_ERR_ARG;
    if (!c->hess || c->pass != 1 || c->stacks[1] == 0 || c->stacks[1] != c->stacks[0])
        return TQ_ERR_STATE;
    tq_status st = tq_quant_gptq_layer(m->conv1_w, ws, c->hess + HS1, params + C1W, s->conv1_w,
                                       16, 256);
    if (!st)
        st = tq_quant_gptq_layer(m->conv2_w, ws, c->hess + HS2, params + C2W, s->conv2_w, 32,
                                 256);
    if (!st)
        st = tq_quant_gptq_layer(m->fc1_w, ws, c->hess + HS3, params + F1W, s->fc1_w, 256, 2592);
    if (st)
        return st;
    tq_net_s8_fold(m);
    return tq_net_s8_check(m, NULL, NULL);
}

tq_status tq_quant_calib_observe(tq_quant_calib *c, float *ws, const float *params,
                                 const float *x)
{
    if (!c || !ws || !params || !x)
        return TQ_ERR_ARG;
    float *h[3] = {ws, ws + TQ_NET_H1_SIZE, ws + TQ_NET_H1_SIZE + TQ_NET_H2_SIZE};
    float *scratch = h[2] + TQ_NET_H3_SIZE;
    static const size_t n[3] = {TQ_NET_H1_SIZE, TQ_NET_H2_SIZE, TQ_NET_H3_SIZE};
    tq_conv_forward_f32(h[0], scratch, x, params + C1W, params + C1B, 1, &conv1);
    tq_relu_forward_f32(h[0], h[0], n[0]);
    tq_conv_forward_f32(h[1], scratch, h[0], params + C2W, params + C2B, 1, &conv2);
    tq_relu_forward_f32(h[1], h[1], n[1]);
    tq_dense_forward_f32(h[2], NULL, h[1], params + F1W, params + F1B, 1, 2592, 256);
    tq_relu_forward_f32(h[2], h[2], n[2]);
    for (int l = 0; l < 3; l++) {
        if (c->pass == 0) {
            for (size_t i = 0; i < n[l]; i++)
                if (h[l][i] > c->max[l])
                    c->max[l] = h[l][i];
            continue;
        }
        if (!(c->max[l] > 0.0f))
            continue;
        for (size_t i = 0; i < n[l]; i++) {
            float v = h[l][i];
            if (!(v > 0.0f))
                continue;
            /* bins of equal width over (0, max]; a value above the pass-0 maximum (another
             * stack set) goes to the last bin */
            double b = (double)v / (double)c->max[l] * TQ_QUANT_BINS;
            size_t k = b >= TQ_QUANT_BINS ? TQ_QUANT_BINS - 1 : (size_t)b;
            c->hist[l][k]++;
            c->positive[l]++;
        }
    }
    if (c->pass == 1 && c->hess)
        hess_observe(c, x, h[0], h[1]);
    c->stacks[c->pass]++;
    return TQ_OK;
}

tq_status tq_quant_calib_next_pass(tq_quant_calib *c)
{
    if (!c)
        return TQ_ERR_ARG;
    if (c->pass != 0 || c->stacks[0] == 0)
        return TQ_ERR_STATE;
    c->pass = 1;
    return TQ_OK;
}

/* upper edge of the bin where the cumulative count reaches percentile of the positives */
static float calib_range(const tq_quant_calib *c, int l, double percentile)
{
    if (!(c->max[l] > 0.0f) || c->positive[l] == 0)
        return 1.0f; /* a dead layer: any positive scale */
    if (percentile >= 1.0)
        return c->max[l];
    double want = percentile * (double)c->positive[l];
    uint64_t cum = 0;
    for (int k = 0; k < TQ_QUANT_BINS; k++) {
        cum += c->hist[l][k];
        if ((double)cum >= want)
            return (float)((double)c->max[l] * (k + 1) / TQ_QUANT_BINS);
    }
    return c->max[l];
}

tq_status tq_quant_multiplier(int32_t *mult, int32_t *shift, double real)
{
    if (!(real >= 0.0) || !isfinite(real))
        return TQ_ERR_RANGE;
    *mult = 0;
    *shift = 0;
    if (real == 0.0)
        return TQ_OK;
    int e;
    double fr = frexp(real, &e); /* real = fr * 2^e, fr in [0.5, 1) */
    int64_t q = (int64_t)llround(fr * 2147483648.0);
    if (q == ((int64_t)1 << 31)) {
        q /= 2;
        e++;
    }
    if (e < TQ_S8_SHIFT_MIN)
        return TQ_OK; /* below the resolution: 0, as TFLite */
    if (e > TQ_S8_SHIFT_MAX)
        return TQ_ERR_RANGE;
    *mult = (int32_t)q;
    *shift = e;
    return TQ_OK;
}

/* symmetric per-row weights: scale max|w| / 127 (1 for an all-zero row) */
static float quant_rows(int8_t *q, float *scale, const float *w, int rows, int cols)
{
    float last = 1.0f;
    for (int r = 0; r < rows; r++) {
        const float *wr = w + (size_t)r * (size_t)cols;
        float m = 0.0f;
        for (int i = 0; i < cols; i++)
            m = fabsf(wr[i]) > m ? fabsf(wr[i]) : m;
        float s = m > 0.0f ? m / 127.0f : 1.0f;
        for (int i = 0; i < cols; i++) {
            long v = lroundf(wr[i] / s);
            q[(size_t)r * (size_t)cols + (size_t)i] = (int8_t)(v > 127 ? 127 : v < -127 ? -127 : v);
        }
        if (scale)
            scale[r] = s;
        last = s;
    }
    return last;
}

static tq_status quant_bias(int32_t *bq, const float *b, float s_in, const float *s_w, int n)
{
    for (int o = 0; o < n; o++) {
        double v = (double)b[o] / ((double)s_in * (double)s_w[o]);
        if (!(fabs(v) < 1073741824.0))
            return TQ_ERR_RANGE;
        bq[o] = (int32_t)llround(v);
    }
    return TQ_OK;
}

static tq_status quant_mults(int32_t *m, int32_t *sh, float s_in, const float *s_w, float s_out,
                             int n)
{
    for (int o = 0; o < n; o++) {
        tq_status st = tq_quant_multiplier(&m[o], &sh[o],
                                           (double)s_in * (double)s_w[o] / (double)s_out);
        if (st != TQ_OK)
            return st;
    }
    return TQ_OK;
}

tq_status tq_quant_net_s8(tq_net_s8 *m, tq_net_s8_scales *s, const float *params,
                          const tq_quant_calib *c, const tq_quant_config *cfg)
{
    if (!m || !s || !params || !c || !cfg)
        return TQ_ERR_ARG;
    if (!(cfg->percentile > 0.5 && cfg->percentile <= 1.0))
        return TQ_ERR_ARG;
    if (c->pass != 1 || c->stacks[0] == 0 || c->stacks[1] != c->stacks[0])
        return TQ_ERR_STATE;
    memset(m, 0, sizeof *m);
    memset(s, 0, sizeof *s);
    s->in = 1.0f / 255.0f;
    s->h1 = calib_range(c, 0, cfg->percentile) / 255.0f;
    /* h2 is int16 with 12 bits (net_s8.h): 4095 steps up to the same calibrated range */
    s->h2 = calib_range(c, 1, cfg->percentile) / (float)TQ_NET_S8_H2_MAX;
    /* h3 is int16: 32767 steps up to the largest activation seen, none clipped */
    s->h3 = calib_range(c, 2, 1.0) / (float)TQ_QUANT_H3_MAX;
    m->in_zp = m->h1_zp = -128;
    m->h2_zp = m->h3_zp = 0;
    quant_rows(m->conv1_w, s->conv1_w, params + C1W, 16, 256);
    quant_rows(m->conv2_w, s->conv2_w, params + C2W, 32, 256);
    quant_rows(m->fc1_w, s->fc1_w, params + F1W, 256, 2592);
    /* fc2: int16, one scale for the whole tensor, so the 5 accumulators share it */
    float mx = 0.0f;
    for (int i = 0; i < 5 * 256; i++)
        mx = fabsf(params[F2W + i]) > mx ? fabsf(params[F2W + i]) : mx;
    s->fc2_w = mx > 0.0f ? mx / (float)TQ_QUANT_FC2_MAX : 1.0f;
    for (int i = 0; i < 5 * 256; i++) {
        long v = lroundf(params[F2W + i] / s->fc2_w);
        m->fc2_w[i] = (int16_t)(v > TQ_QUANT_FC2_MAX    ? TQ_QUANT_FC2_MAX
                                : v < -TQ_QUANT_FC2_MAX ? -TQ_QUANT_FC2_MAX
                                                        : v);
    }
    s->q = s->h3 * s->fc2_w * (float)(1 << TQ_S8_ACC16_SHIFT);
    float f2[5] = {s->fc2_w, s->fc2_w, s->fc2_w, s->fc2_w, s->fc2_w};
    tq_status st = quant_bias(m->conv1_b, params + C1B, s->in, s->conv1_w, 16);
    if (!st)
        st = quant_bias(m->conv2_b, params + C2B, s->h1, s->conv2_w, 32);
    if (!st)
        st = quant_bias(m->fc1_b, params + F1B, s->h2, s->fc1_w, 256);
    if (!st)
        st = quant_bias(m->fc2_b, params + F2B, s->h3, f2, 5);
    if (!st)
        st = quant_mults(m->conv1_m, m->conv1_s, s->in, s->conv1_w, s->h1, 16);
    if (!st)
        st = quant_mults(m->conv2_m, m->conv2_s, s->h1, s->conv2_w, s->h2, 32);
    if (!st)
        st = quant_mults(m->fc1_m, m->fc1_s, s->h2, s->fc1_w, s->h3, 256);
    if (st)
        return st;
    tq_net_s8_fold(m);
    return tq_net_s8_check(m, NULL, NULL);
}

tq_status tq_quant_input_s8(int8_t *xq, const float *x, size_t n)
{
    if (!xq || !x)
        return TQ_ERR_ARG;
    for (size_t i = 0; i < n; i++) {
        if (!(x[i] >= 0.0f && x[i] <= 1.0f))
            return TQ_ERR_RANGE;
        xq[i] = (int8_t)(lrintf(x[i] * 255.0f) - 128);
    }
    return TQ_OK;
}

void tq_quant_q_f32(float *qf, const int32_t *q, const tq_net_s8_scales *s)
{
    for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
        qf[a] = (float)q[a] * s->q;
}

static int mult_agrees(int32_t mult, int32_t shift, double real)
{
    if (mult == 0)
        return real < ldexp(1.0, -31);
    double got = ldexp((double)mult, shift - 31);
    return fabs(got - real) <= 1e-6 * real;
}

tq_status tq_quant_check(const tq_net_s8 *m, const tq_net_s8_scales *s, const char **what,
                         size_t *index)
{
    const char *dummy;
    size_t di;
    if (!what)
        what = &dummy;
    if (!index)
        index = &di;
    *what = NULL;
    *index = 0;
    const float *all = &s->in;
    size_t n_all = sizeof *s / sizeof(float);
    for (size_t i = 0; i < n_all; i++)
        if (!(all[i] > 0.0f) || !isfinite(all[i])) {
            *what = "a scale is not a positive finite number";
            *index = i;
            return TQ_ERR_RANGE;
        }
    if (fabsf(s->q - s->h3 * s->fc2_w * (float)(1 << TQ_S8_ACC16_SHIFT)) > 1e-6f * s->q) {
        *what = "q scale is not h3 scale * fc2 weight scale * 2^8";
        return TQ_ERR_RANGE;
    }
    struct {
        const char *name;
        const int32_t *mult, *shift;
        float s_in;
        const float *s_w;
        float s_out;
        int n;
    } L[3] = {
        {"conv1 multiplier disagrees with the scales", m->conv1_m, m->conv1_s, s->in, s->conv1_w,
         s->h1, 16},
        {"conv2 multiplier disagrees with the scales", m->conv2_m, m->conv2_s, s->h1, s->conv2_w,
         s->h2, 32},
        {"fc1 multiplier disagrees with the scales", m->fc1_m, m->fc1_s, s->h2, s->fc1_w, s->h3,
         256},
    };
    for (int l = 0; l < 3; l++)
        for (int o = 0; o < L[l].n; o++) {
            double real = (double)L[l].s_in * (double)L[l].s_w[o] / (double)L[l].s_out;
            if (L[l].shift[o] < TQ_S8_SHIFT_MIN || L[l].shift[o] > TQ_S8_SHIFT_MAX ||
                !mult_agrees(L[l].mult[o], L[l].shift[o], real)) {
                *what = L[l].name;
                *index = (size_t)o;
                return TQ_ERR_RANGE;
            }
        }
    return tq_net_s8_check(m, what, index);
}
