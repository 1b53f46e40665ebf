/* tinyq program — `tinyq bench fx`: the error of the fixed-point network against float32, per
 * layer and per phase, and the speed of an fx learn step next to an f32 one.
 *
 * Part 1, the golden inputs of tests/data/net_golden.* (parameters from PCG32 seed 1234
 * stream 7 + the generator's bias pattern, the hashed observation batches s and s'): for each
 * activation (forward), each parameter gradient (backward) and each parameter update (one
 * clipped Adam step), two errors of fx against f32:
 *   arith  against f32 run on the SAME values (fx parameters and inputs as floats): the error
 *          of the fx arithmetic alone;
 *   total  against f32 on the original float parameters and inputs (gray / 255): arithmetic
 *          + quantization of the parameters (14 bits per tensor) and of the inputs (2^-15).
 * Each as max |fx - f32| / max |f32| over the tensor ("of scale") and rms(fx - f32) /
 * rms(f32) ("rms"). Updates are compared in units of lr: max and mean |du_fx - du_f32| / lr.
 * Part 2, a small synthetic DQN problem: a fixed replay of 64 random transitions, batches
 * drawn by the same RNG for both, target sync every 50 steps, --steps learn steps of f32 and
 * fx side by side from the same parameters, and two f32 controls: "reorder", each batch in
 * reverse order (perturbations of float32 rounding size), and "gradq", f32 with only its
 * gradients rounded to fx16 (15 bits per tensor), to tell how much of fx's drift the
 * gradient rounding alone causes. Every 50 steps: mean losses, the rms Q error
 * against f32 on a fixed probe batch (fx and control), and each tensor's drift
 * ||p - p_f32|| / ||p_f32 - p_0|| (how far each strays, relative to how far training moved
 * the parameters). Then the median ms of the f32 and fx learn steps (f32: the portable
 * kernels, tq_net_*_f32 without an exec context). */
#include <math.h>
#include <time.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "fileio.h"
#include "net_golden.h"
#include "tinyq/adam.h"
#include "tinyq/checkpoint.h"
#include "tinyq/dqn.h"
#include "tinyq/loss.h"
#include "tinyq/net.h"
#include "tinyq/net_fx.h"

#define NP TQ_NET_N_PARAMS
#define CMD "bench fx"

/* CPU seconds of this process (one thread here): the machine is shared, so times are CPU
 * time, not wall time */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* max |a - b| / max |b| and rms(a - b) / rms(b) */
static void errs(double *max_rel, double *rms_rel, const float *a, const float *b, size_t n)
{
    double mx = 0, sc = 0, d2 = 0, b2 = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)a[i] - (double)b[i]);
        mx = d > mx ? d : mx;
        sc = fabs((double)b[i]) > sc ? fabs((double)b[i]) : sc;
        d2 += d * d, b2 += (double)b[i] * (double)b[i];
    }
    *max_rel = sc > 0 ? mx / sc : mx;
    *rms_rel = b2 > 0 ? sqrt(d2 / b2) : sqrt(d2);
}

static void print_err(const char *phase, const char *name, const float *fx, const float *arith,
                      const float *total, size_t n)
{
    double m1, r1, m2, r2;
    errs(&m1, &r1, fx, arith, n);
    if (arith == total) { /* one reference (--checkpoint: f32 on the same values) */
        printf("%s %-13s max %.2e rms %.2e\n", phase, name, m1, r1);
        return;
    }
    errs(&m2, &r2, fx, total, n);
    printf("%s %-13s arith_max %.2e arith_rms %.2e total_max %.2e total_rms %.2e\n", phase,
           name, m1, r1, m2, r2);
}

/* ---- state of both networks --------------------------------------------------------------- */

typedef struct nets {
    int batch;
    int grad_q; /* f32 with its gradients rounded to fx16 per tensor (a control) */
    /* f32 */
    float *p, *tp, *g, *m, *v, *ws, *wst;
    tq_adam_config acfg;
    uint32_t step;
    /* fx */
    int16_t *px, *tpx, *gx;
    int32_t *mx, *rx;
    tq_net_fx_scales sc, tsc, gsc;
    tq_net_fx_opt opt;
    tq_net_fx_learn_config cfg;
    void *wsx;
} nets;

static int nets_alloc(nets *n, int batch)
{
    memset(n, 0, sizeof *n);
    n->batch = batch;
    n->p = calloc(NP, 4), n->tp = calloc(NP, 4), n->g = calloc(NP, 4), n->m = calloc(NP, 4);
    n->v = calloc(NP, 4), n->ws = calloc(tq_net_train_ws_size_f32(), 4);
    n->wst = calloc(tq_net_train_ws_size_f32(), 4);
    n->px = calloc(NP, 2), n->tpx = calloc(NP, 2), n->gx = calloc(NP, 2);
    n->mx = calloc(NP, 4), n->rx = calloc(NP, 4), n->wsx = calloc(tq_net_train_ws_size_fx(), 1);
    if (!n->p || !n->tp || !n->g || !n->m || !n->v || !n->ws || !n->wst || !n->px || !n->tpx ||
        !n->gx || !n->mx || !n->rx || !n->wsx)
        return 0;
    n->acfg = tq_adam_default_config();
    n->cfg = tq_net_fx_learn_default_config();
    tq_net_fx_opt_init(&n->opt, n->mx, n->rx);
    return 1;
}

static void nets_free(nets *n)
{
    free(n->p), free(n->tp), free(n->g), free(n->m), free(n->v), free(n->ws), free(n->wst);
    free(n->px), free(n->tpx), free(n->gx), free(n->mx), free(n->rx), free(n->wsx);
}

/* fx parameters (or gradients) from float ones, `bits` per tensor, and those back into float */
static tq_status quantize_params(int16_t *px, tq_net_fx_scales *sc, float *back, const float *p,
                                 int bits)
{
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    tq_status st = TQ_OK;
    if (bits == 14)
        st = tq_net_fx_from_f32(px, sc, p);
    else
        for (size_t i = 0; i < nt && st == TQ_OK; i++)
            st = tq_fx16_from_f32(px + t[i].offset, &sc->e[i], p + t[i].offset, t[i].count,
                                  bits);
    if (st == TQ_OK && back)
        tq_net_fx_to_f32(back, px, sc);
    return st;
}

#define params_to_f32 tq_net_fx_to_f32

/* one f32 learn step with the fx defaults' hyper-parameters (MSE, gamma 0.99, clip 10) */
/* one f32 learn step on the kernels of ex (NULL: the portable ones) */
static tq_status f32_learn_ex(nets *n, float *loss, const float *s, const uint8_t *a,
                              const float *r, const uint8_t *done, const float *s2, int b,
                              const tq_exec *ex)
{
    float qn[TQ_MAX_BATCH * 5], q[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH], dq[TQ_MAX_BATCH * 5];
    tq_status st = tq_net_forward_ex_f32(qn, n->wst, n->tp, s2, b, ex);
    if (st != TQ_OK)
        return st;
    tq_td_target_f32(y, qn, r, done, 0.99f, b, 5);
    if ((st = tq_net_forward_ex_f32(q, n->ws, n->p, s, b, ex)) != TQ_OK ||
        (st = tq_td_loss_f32(loss, dq, q, a, y, b, 5, TQ_LOSS_MSE, 0)) != TQ_OK ||
        (st = tq_net_backward_ex_f32(n->g, n->ws, n->p, s, dq, b, ex)) != TQ_OK)
        return st;
    if (n->grad_q) {
        tq_net_fx_scales gs;
        if ((st = quantize_params(n->gx, &gs, NULL, n->g, 15)) != TQ_OK)
            return st;
        params_to_f32(n->g, n->gx, &gs);
    }
    tq_clip_grad_norm_f32(n->g, NP, 10.0f);
    return tq_adam_step_ex_f32(n->p, n->m, n->v, &n->step, n->g, NP, &n->acfg, ex);
}

static tq_status f32_learn(nets *n, float *loss, const float *s, const uint8_t *a,
                           const float *r, const uint8_t *done, const float *s2, int b)
{
    return f32_learn_ex(n, loss, s, a, r, done, s2, b, NULL);
}

/* ---- part 1: golden inputs ---------------------------------------------------------------------- */

typedef struct batch {
    uint8_t *gs, *gs2; /* observations, gray levels */
    float *s, *s2;     /* gray / 255 */
    float *sd;         /* the fx input of s as floats */
    int16_t *x, *x2;   /* fx inputs */
    uint8_t a[TQ_MAX_BATCH], done[TQ_MAX_BATCH];
    float r[TQ_MAX_BATCH];
    int16_t rx[TQ_MAX_BATCH];
    int e_r;
} batch;

static int batch_alloc(batch *b)
{
    const size_t n = (size_t)TQ_MAX_BATCH * TQ_NET_IN_SIZE;
    memset(b, 0, sizeof *b);
    b->gs = malloc(n), b->gs2 = malloc(n), b->s = malloc(n * 4), b->s2 = malloc(n * 4);
    b->x = malloc(n * 2), b->x2 = malloc(n * 2), b->sd = malloc(n * 4);
    return b->gs && b->gs2 && b->s && b->s2 && b->x && b->x2 && b->sd;
}

static void batch_free(batch *b)
{
    free(b->gs), free(b->gs2), free(b->s), free(b->s2), free(b->x), free(b->x2), free(b->sd);
}

/* floats and fx inputs of the gray levels and rewards */
static tq_status batch_convert(batch *b, int n)
{
    const size_t cnt = (size_t)n * TQ_NET_IN_SIZE;
    for (size_t i = 0; i < cnt; i++)
        b->s[i] = (float)b->gs[i] / 255.0f, b->s2[i] = (float)b->gs2[i] / 255.0f;
    tq_net_fx_obs_from_u8(b->x, b->gs, cnt);
    tq_net_fx_obs_from_u8(b->x2, b->gs2, cnt);
    tq_fx16_to_f32(b->sd, b->x, cnt, TQ_NET_FX_OBS_EXP);
    return tq_fx16_from_f32(b->rx, &b->e_r, b->r, (size_t)n, 15);
}

static void f32_acts(const float *ws, float *h1, float *h2, float *h3, int n)
{
    /* the f32 training workspace: stamp (8 floats) | h1 (B,6400) | h2 (B,2592) | h3 (B,256)
     * (net_f32.c's layout) */
    const float *w1 = ws + 8, *w2 = w1 + (size_t)TQ_NET_H1_SIZE * TQ_MAX_BATCH;
    const float *w3 = w2 + (size_t)TQ_NET_H2_SIZE * TQ_MAX_BATCH;
    memcpy(h1, w1, (size_t)n * TQ_NET_H1_SIZE * 4);
    memcpy(h2, w2, (size_t)n * TQ_NET_H2_SIZE * 4);
    memcpy(h3, w3, (size_t)n * TQ_NET_H3_SIZE * 4);
}

static int part_golden(nets *nt_, batch *b, int n)
{
    float *p0 = nt_->tp; /* scratch: original float params */
    float *pd = nt_->p;  /* fx params as floats */
    tq_golden_params(p0);
    tq_status st = quantize_params(nt_->px, &nt_->sc, pd, p0, 14);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "quantizing the parameters", st);
    tq_golden_gray(b->gs, (size_t)n * TQ_NET_IN_SIZE, 0);
    tq_golden_gray(b->gs2, (size_t)n * TQ_NET_IN_SIZE, TQ_GOLDEN_SALT2);
    for (int i = 0; i < n; i++) {
        b->a[i] = (uint8_t)((3 * i + 1) % 5);
        b->r[i] = (float)(i % 7 - 3) * 0.25f;
        b->done[i] = i % 8 == 7;
    }
    if ((st = batch_convert(b, n)) != TQ_OK)
        return tq_cli_fail(CMD, "rewards", st);
    const size_t c1 = (size_t)n * TQ_NET_H1_SIZE, c2 = (size_t)n * TQ_NET_H2_SIZE,
                 c3 = (size_t)n * TQ_NET_H3_SIZE;
    float *a1 = malloc(c1 * 4), *a2 = malloc(c2 * 4), *a3 = malloc(c3 * 4);
    float *t1 = malloc(c1 * 4), *t2 = malloc(c2 * 4), *t3 = malloc(c3 * 4);
    float *f1 = malloc(c1 * 4), *f2 = malloc(c2 * 4), *f3 = malloc(c3 * 4);
    float *ga = malloc(NP * 4), *gt = malloc(NP * 4), *gf = malloc(NP * 4);
    float *ws2 = malloc(tq_net_train_ws_size_f32() * 4);
    if (!a1 || !a2 || !a3 || !t1 || !t2 || !t3 || !f1 || !f2 || !f3 || !ga || !gt || !gf || !ws2)
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    printf("golden batch %d (errors of fx against f32: arith = same values, total = original "
           "float parameters)\n", n);
    /* TD target with the fx target network = the online one */
    int16_t qn[TQ_MAX_BATCH * 5], q[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH], dq[TQ_MAX_BATCH * 5];
    int e_qn, e_q, e_y, e_dq, e_l;
    int32_t loss;
    st = tq_net_forward_fx(qn, &e_qn, nt_->wsx, nt_->px, &nt_->sc, b->x2, TQ_NET_FX_OBS_EXP, n);
    if (st == TQ_OK)
        st = tq_td_target_fx(y, &e_y, qn, e_qn, b->rx, b->e_r, b->done, nt_->cfg.gamma_q30, n, 5);
    if (st == TQ_OK)
        st = tq_net_forward_fx(q, &e_q, nt_->wsx, nt_->px, &nt_->sc, b->x, TQ_NET_FX_OBS_EXP, n);
    if (st == TQ_OK)
        st = tq_td_loss_fx(&loss, &e_l, dq, &e_dq, q, e_q, b->a, y, e_y, n, 5, TQ_LOSS_MSE, 0);
    tq_net_fx_acts acts;
    if (st == TQ_OK)
        st = tq_net_fx_activations(&acts, nt_->wsx);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "fx forward", st);
    tq_fx16_to_f32(f1, acts.h1, c1, acts.e_h1);
    tq_fx16_to_f32(f2, acts.h2, c2, acts.e_h2);
    tq_fx16_to_f32(f3, acts.h3, c3, acts.e_h3);
    float qa[TQ_MAX_BATCH * 5], qt[TQ_MAX_BATCH * 5], qf[TQ_MAX_BATCH * 5];
    float dqf[TQ_MAX_BATCH * 5];
    tq_fx16_to_f32(qf, q, (size_t)n * 5, e_q);
    tq_fx16_to_f32(dqf, dq, (size_t)n * 5, e_dq);
    /* f32 on the same values, and on the original parameters; the same dq for both */
    if ((st = tq_net_forward_f32(qa, nt_->ws, pd, b->sd, n)) != TQ_OK ||
        (st = tq_net_forward_f32(qt, ws2, p0, b->s, n)) != TQ_OK)
        return tq_cli_fail(CMD, "f32 forward", st);
    f32_acts(nt_->ws, a1, a2, a3, n);
    f32_acts(ws2, t1, t2, t3, n);
    print_err("forward", "h1", f1, a1, t1, c1);
    print_err("forward", "h2", f2, a2, t2, c2);
    print_err("forward", "h3", f3, a3, t3, c3);
    print_err("forward", "q", qf, qa, qt, (size_t)n * 5);
    if ((st = tq_net_backward_f32(ga, nt_->ws, pd, b->sd, dqf, n)) != TQ_OK ||
        (st = tq_net_backward_f32(gt, ws2, p0, b->s, dqf, n)) != TQ_OK ||
        (st = tq_net_backward_fx(nt_->gx, &nt_->gsc, nt_->wsx, nt_->px, &nt_->sc, b->x, dq,
                                 e_dq, n)) != TQ_OK)
        return tq_cli_fail(CMD, "backward", st);
    params_to_f32(gf, nt_->gx, &nt_->gsc);
    size_t ntn;
    const tq_net_tensor *t = tq_net_tensors(&ntn);
    for (size_t i = 0; i < ntn; i++)
        print_err("backward", t[i].name, gf + t[i].offset, ga + t[i].offset, gt + t[i].offset,
                  t[i].count);
    /* update: clip + one Adam step from each side's own gradients, same starting params */
    uint64_t norm;
    int en;
    tq_clip_grad_norm_fx(nt_->gx, nt_->gsc.e, &norm, &en, tq_net_fx_bounds(), TQ_NET_N_TENSORS,
                         nt_->cfg.max_norm_q16, TQ_FX_ROUND_NEAREST, NULL);
    float na = tq_clip_grad_norm_f32(ga, NP, 10.0f);
    printf("update grad_norm fx %.6g f32 %.6g\n", ldexp((double)norm, en), (double)na);
    memcpy(gt, pd, NP * 4); /* gt now: the parameters before the step */
    tq_rng rng;
    tq_rng_seed(&rng, 3, 3);
    tq_adam_fx_config acfg = nt_->cfg.adam;
    acfg.rounding = TQ_FX_ROUND_NEAREST;
    if ((st = tq_adam_step_fx(nt_->px, nt_->sc.e, nt_->mx, nt_->opt.m_scales.e, nt_->rx,
                              nt_->opt.r_scales.e, &nt_->opt.adam, nt_->gx, nt_->gsc.e,
                              tq_net_fx_bounds(), TQ_NET_N_TENSORS, &acfg, &rng)) != TQ_OK ||
        (st = tq_adam_step_f32(pd, nt_->m, nt_->v, &nt_->step, ga, NP, &nt_->acfg)) != TQ_OK)
        return tq_cli_fail(CMD, "adam", st);
    params_to_f32(gf, nt_->px, &nt_->sc); /* fx params after */
    const double lr = nt_->acfg.lr;
    for (size_t i = 0; i < ntn; i++) {
        double mx = 0, sum = 0;
        for (size_t j = t[i].offset; j < t[i].offset + t[i].count; j++) {
            double du_fx = (double)gf[j] - (double)gt[j], du_f = (double)pd[j] - (double)gt[j];
            double d = fabs(du_fx - du_f) / lr;
            mx = d > mx ? d : mx;
            sum += d;
        }
        printf("update %-13s max %.3f lr mean %.4f lr\n", t[i].name, mx, sum / (double)t[i].count);
    }
    free(a1), free(a2), free(a3), free(t1), free(t2), free(t3), free(f1), free(f2), free(f3);
    free(ga), free(gt), free(gf), free(ws2);
    return 0;
}

/* ---- part 2: synthetic problem ------------------------------------------------------------------- */

#define REPLAY 64
#define SYNC_EVERY 50

static int part_synthetic(nets *nn, nets *ctl, nets *gq, batch *b, batch *bc, int n,
                          long steps, uint64_t seed)
{
    tq_rng rng;
    tq_rng_seed(&rng, seed, 11);
    const size_t obs = TQ_NET_IN_SIZE;
    uint8_t *rs = malloc(REPLAY * obs), *rs2 = malloc(REPLAY * obs);
    uint8_t ra[REPLAY], rd[REPLAY];
    float rr[REPLAY];
    float *p0 = malloc(NP * 4), *pf = malloc(NP * 4);
    double *tf = calloc((size_t)steps, sizeof *tf), *tx = calloc((size_t)steps, sizeof *tx);
    if (!rs || !rs2 || !p0 || !pf || !tf || !tx)
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    /* smooth random images (blocks of 12x12 pixels) so the convolutions see structure */
    for (int k = 0; k < REPLAY; k++) {
        for (size_t i = 0; i < obs; i++) {
            size_t c = i / (84 * 84), yy = (i / 84) % 84, xx = i % 84;
            uint32_t h = (uint32_t)(k * 131 + c * 17 + (yy / 12) * 7 + xx / 12) * 2654435761u;
            rs[(size_t)k * obs + i] = (uint8_t)((h >> 24) ^ (uint8_t)tq_rng_below(&rng, 16));
            rs2[(size_t)k * obs + i] = (uint8_t)((h >> 16) & 0xff);
        }
        ra[k] = (uint8_t)tq_rng_below(&rng, 5);
        rr[k] = (float)((int)tq_rng_below(&rng, 9) - 4) * 0.25f;
        rd[k] = tq_rng_below(&rng, 10) == 0;
    }
    /* the same start for both: Xavier in f32, quantized, f32 continues from the fx values */
    tq_net_init_f32(p0, &rng);
    tq_status st = quantize_params(nn->px, &nn->sc, nn->p, p0, 14);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "quantizing the parameters", st);
    memcpy(p0, nn->p, NP * 4);
    memcpy(nn->tp, nn->p, NP * 4);
    memcpy(nn->tpx, nn->px, NP * 2);
    nn->tsc = nn->sc;
    tq_net_fx_opt_init(&nn->opt, nn->mx, nn->rx);
    memset(nn->m, 0, NP * 4), memset(nn->v, 0, NP * 4);
    nn->step = 0;
    /* the control: f32 again, from the same parameters, each batch in reverse order (its sums
     * over the batch round differently: perturbations of float32 rounding size) */
    memcpy(ctl->p, nn->p, NP * 4);
    memcpy(ctl->tp, nn->p, NP * 4);
    ctl->step = 0;
    /* a second control: f32 with only its gradients rounded to fx16 (15 bits per tensor) */
    memcpy(gq->p, nn->p, NP * 4);
    memcpy(gq->tp, nn->p, NP * 4);
    gq->step = 0;
    gq->grad_q = 1;
    printf("synthetic replay %d, batch %d, %ld steps, target sync every %d, lr %g\n", REPLAY, n,
           steps, SYNC_EVERY, (double)nn->acfg.lr);
    /* probe batch: the first n transitions */
    int16_t *probe = malloc((size_t)n * obs * 2);
    float *probef = malloc((size_t)n * obs * 4);
    if (!probe || !probef)
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    tq_net_fx_obs_from_u8(probe, rs, (size_t)n * obs);
    for (size_t i = 0; i < (size_t)n * obs; i++)
        probef[i] = (float)rs[i] / 255.0f;
    double lsum_f = 0, lsum_x = 0;
    for (long k = 1; k <= steps; k++) {
        for (int i = 0; i < n; i++) {
            uint32_t j = tq_rng_below(&rng, REPLAY);
            memcpy(b->gs + (size_t)i * obs, rs + (size_t)j * obs, obs);
            memcpy(b->gs2 + (size_t)i * obs, rs2 + (size_t)j * obs, obs);
            b->a[i] = ra[j], b->r[i] = rr[j], b->done[i] = rd[j];
            const int ic = n - 1 - i;
            memcpy(bc->gs + (size_t)ic * obs, rs + (size_t)j * obs, obs);
            memcpy(bc->gs2 + (size_t)ic * obs, rs2 + (size_t)j * obs, obs);
            bc->a[ic] = ra[j], bc->r[ic] = rr[j], bc->done[ic] = rd[j];
        }
        if ((st = batch_convert(b, n)) != TQ_OK || (st = batch_convert(bc, n)) != TQ_OK)
            return tq_cli_fail(CMD, "batch", st);
        float lf;
        double t0 = cpu_s();
        st = f32_learn(nn, &lf, b->s, b->a, b->r, b->done, b->s2, n);
        double t1 = cpu_s();
        tq_net_fx_learn_stats ls;
        if (st == TQ_OK)
            st = tq_net_learn_fx(&ls, nn->px, &nn->sc, &nn->opt, nn->gx, &nn->gsc, nn->wsx, &rng,
                                 nn->tpx, &nn->tsc, b->x, TQ_NET_FX_OBS_EXP, b->a, b->rx, b->e_r,
                                 b->done, b->x2, n, &nn->cfg);
        double t2 = cpu_s();
        if (st != TQ_OK)
            return tq_cli_fail(CMD, "learn step", st);
        float lc;
        if (st == TQ_OK)
            st = f32_learn(ctl, &lc, bc->s, bc->a, bc->r, bc->done, bc->s2, n);
        if (st == TQ_OK)
            st = f32_learn(gq, &lc, b->s, b->a, b->r, b->done, b->s2, n);
        if (st != TQ_OK)
            return tq_cli_fail(CMD, "control step", st);
        tf[k - 1] = t1 - t0, tx[k - 1] = t2 - t1;
        lsum_f += (double)lf, lsum_x += ldexp(ls.loss, ls.e_loss);
        if (k % SYNC_EVERY == 0) {
            memcpy(nn->tp, nn->p, NP * 4);
            memcpy(ctl->tp, ctl->p, NP * 4);
            memcpy(gq->tp, gq->p, NP * 4);
            memcpy(nn->tpx, nn->px, NP * 2);
            nn->tsc = nn->sc;
        }
        if (k % 50 == 0 || k == steps) {
            float qa[TQ_MAX_BATCH * 5], qf[TQ_MAX_BATCH * 5], qc[TQ_MAX_BATCH * 5];
            float qg[TQ_MAX_BATCH * 5];
            int16_t q[TQ_MAX_BATCH * 5];
            int e_q;
            if ((st = tq_net_forward_f32(qa, nn->ws, nn->p, probef, n)) != TQ_OK ||
                (st = tq_net_forward_f32(qc, ctl->ws, ctl->p, probef, n)) != TQ_OK ||
                (st = tq_net_forward_f32(qg, gq->ws, gq->p, probef, n)) != TQ_OK ||
                (st = tq_net_forward_fx(q, &e_q, nn->wsx, nn->px, &nn->sc, probe,
                                        TQ_NET_FX_OBS_EXP, n)) != TQ_OK)
                return tq_cli_fail(CMD, "probe", st);
            tq_fx16_to_f32(qf, q, (size_t)n * 5, e_q);
            double qm, qr, cm, cr, gm, gr;
            errs(&qm, &qr, qf, qa, (size_t)n * 5);
            errs(&cm, &cr, qc, qa, (size_t)n * 5);
            errs(&gm, &gr, qg, qa, (size_t)n * 5);
            const long span = k % 50 == 0 ? 50 : k % 50;
            printf("synthetic step %ld loss_f32 %.5g loss_fx %.5g q_err_rms fx %.2e reorder %.2e "
                   "gradq %.2e\n", k, lsum_f / span, lsum_x / span, qr, cr, gr);
            lsum_f = lsum_x = 0;
            params_to_f32(pf, nn->px, &nn->sc);
            size_t ntn;
            const tq_net_tensor *t = tq_net_tensors(&ntn);
            for (size_t i = 0; i < ntn; i++) {
                double d2 = 0, c2 = 0, g2 = 0, m2 = 0;
                for (size_t j = t[i].offset; j < t[i].offset + t[i].count; j++) {
                    double d = (double)pf[j] - (double)nn->p[j];
                    double c = (double)ctl->p[j] - (double)nn->p[j];
                    double gg = (double)gq->p[j] - (double)nn->p[j];
                    double mv = (double)nn->p[j] - (double)p0[j];
                    d2 += d * d, c2 += c * c, g2 += gg * gg, m2 += mv * mv;
                }
                m2 = m2 > 0 ? m2 : 1;
                printf("synthetic step %ld drift %-13s fx %.3g reorder %.3g gradq %.3g\n", k,
                       t[i].name, sqrt(d2 / m2), sqrt(c2 / m2), sqrt(g2 / m2));
            }
            (void)qm, (void)cm, (void)gm;
        }
    }
    qsort(tf, (size_t)steps, sizeof *tf, cmp_double);
    qsort(tx, (size_t)steps, sizeof *tx, cmp_double);
    printf("learn_step_cpu_ms_f32 %.2f\n", 1e3 * tf[steps / 2]);
    printf("learn_step_cpu_ms_fx %.2f\n", 1e3 * tx[steps / 2]);
    printf("learn_step_fx_over_f32 %.2f\n", tx[steps / 2] / tf[steps / 2]);
    free(rs), free(rs2), free(p0), free(pf), free(tf), free(tx), free(probe), free(probef);
    return 0;
}


/* ---- --speed: ref and fast kernels of both formats, timed in the same run ------------------------ */

static double median(double *t, long n)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    return t[n / 2];
}

static uint32_t fnv16(uint32_t h, const int16_t *x, size_t n)
{
    for (size_t i = 0; i < n; i++)
        h = (h ^ (uint16_t)x[i]) * 16777619u;
    return h;
}

/* CPU ms per learn step (target forward, TD target, forward, loss, backward, clip, Adam; batch
 * n) and per batch-1 forward (acting), each median of `steps` runs, the four variants run in
 * turn so that the machine's load hits them alike; fx fast must end with the bits of fx ref */
static int part_speed(batch *b, int n, long steps, uint64_t seed)
{
    tq_exec fast;
    if (tq_exec_init(&fast, TQ_KERNELS_FAST, 1, NULL, NULL) != TQ_OK)
        return tq_cli_fail(CMD, "exec", TQ_ERR_ARG);
    nets f32[2], fx[2];
    tq_rng rng;
    tq_rng_seed(&rng, seed, 12);
    for (int k = 0; k < 2; k++)
        if (!nets_alloc(&f32[k], n) || !nets_alloc(&fx[k], n))
            return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    tq_net_init_f32(f32[0].p, &rng);
    tq_status st = quantize_params(fx[0].px, &fx[0].sc, NULL, f32[0].p, 14);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "quantizing the parameters", st);
    for (int k = 0; k < 2; k++) {
        memcpy(f32[k].p, f32[0].p, NP * 4), memcpy(f32[k].tp, f32[0].p, NP * 4);
        memcpy(fx[k].px, fx[0].px, NP * 2), memcpy(fx[k].tpx, fx[0].px, NP * 2);
        fx[k].sc = fx[k].tsc = fx[0].sc;
        fx[k].cfg.max_norm_q16 = 10u << 16;
    }
    const size_t obs = TQ_NET_IN_SIZE;
    for (size_t i = 0; i < (size_t)n * obs; i++) { /* blocky images with noise */
        const size_t yy = (i / 84) % 84, xx = i % 84, k = i / obs;
        b->gs[i] = (uint8_t)((k * 131 + (yy / 12) * 7 + xx / 12) * 37 + tq_rng_below(&rng, 16));
        b->gs2[i] = (uint8_t)(b->gs[i] ^ 0x5a);
    }
    for (int i = 0; i < n; i++)
        b->a[i] = (uint8_t)(i % 5), b->r[i] = (float)(i % 9 - 4) * 0.25f, b->done[i] = i % 7 == 0;
    if ((st = batch_convert(b, n)) != TQ_OK)
        return tq_cli_fail(CMD, "batch", st);
    double *t[8];
    for (int k = 0; k < 8; k++)
        if (!(t[k] = calloc((size_t)steps, sizeof(double))))
            return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    void *iws = calloc(tq_net_infer_ws_size_fx() / 8 + 1, 8);
    float *iwf = calloc(tq_net_infer_ws_size_f32(), 4);
    tq_rng rx[2] = {rng, rng};
    if (!iws || !iwf)
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    for (long s = 0; s < steps && st == TQ_OK; s++)
        for (int k = 0; k < 2 && st == TQ_OK; k++) { /* k = 0 ref, 1 fast */
            const tq_exec *ex = k ? &fast : NULL;
            float loss, qf[5];
            int16_t q[5];
            int e_q;
            double t0 = cpu_s();
            st = f32_learn_ex(&f32[k], &loss, b->s, b->a, b->r, b->done, b->s2, n, ex);
            double t1 = cpu_s();
            if (st == TQ_OK)
                st = tq_net_learn_ex_fx(NULL, fx[k].px, &fx[k].sc, &fx[k].opt, fx[k].gx,
                                        &fx[k].gsc, fx[k].wsx, &rx[k], fx[k].tpx, &fx[k].tsc,
                                        b->x, TQ_NET_FX_OBS_EXP, b->a, b->rx, b->e_r, b->done,
                                        b->x2, n, &fx[k].cfg, ex);
            double t2 = cpu_s();
            if (st == TQ_OK)
                st = tq_net_infer_ex_f32(qf, iwf, f32[k].p, b->s + (size_t)(s % n) * obs, ex);
            double t3 = cpu_s();
            if (st == TQ_OK)
                st = tq_net_infer_ex_fx(q, &e_q, iws, fx[k].px, &fx[k].sc,
                                        b->x + (size_t)(s % n) * obs, TQ_NET_FX_OBS_EXP, ex);
            double t4 = cpu_s();
            t[k][s] = t1 - t0, t[2 + k][s] = t2 - t1, t[4 + k][s] = t3 - t2, t[6 + k][s] = t4 - t3;
        }
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "step", st);
    const int same = memcmp(fx[0].px, fx[1].px, NP * 2) == 0 &&
                     memcmp(fx[0].mx, fx[1].mx, NP * 4) == 0 &&
                     memcmp(fx[0].rx, fx[1].rx, NP * 4) == 0 &&
                     memcmp(&fx[0].sc, &fx[1].sc, sizeof fx[0].sc) == 0 &&
                     memcmp(&rx[0], &rx[1], sizeof rx[0]) == 0;
    double md[8];
    for (int k = 0; k < 8; k++)
        md[k] = 1e3 * median(t[k], steps);
    printf("speed batch %d, %ld steps each, one thread, CPU ms (median), isa %s\n", n, steps,
           tq_exec_isa_name(fast.isa));
    printf("learn_step_cpu_ms_f32_ref %.2f\nlearn_step_cpu_ms_f32_fast %.2f\n", md[0], md[1]);
    printf("learn_step_cpu_ms_fx_ref %.2f\nlearn_step_cpu_ms_fx_fast %.2f\n", md[2], md[3]);
    printf("act_forward_cpu_ms_f32_ref %.3f\nact_forward_cpu_ms_f32_fast %.3f\n", md[4], md[5]);
    printf("act_forward_cpu_ms_fx_ref %.3f\nact_forward_cpu_ms_fx_fast %.3f\n", md[6], md[7]);
    printf("learn_fx_fast_over_f32_fast %.2f\nlearn_fx_ref_over_fx_fast %.2f\n", md[3] / md[1],
           md[2] / md[3]);
    printf("act_fx_fast_over_f32_fast %.2f\nact_fx_ref_over_fx_fast %.2f\n", md[7] / md[5],
           md[6] / md[7]);
    printf("fx_fast_equals_ref %d (parameters, moments, exponents, RNG after %ld steps; hash "
           "%08x)\n", same, steps, (unsigned)fnv16(2166136261u, fx[1].px, NP));
    for (int k = 0; k < 8; k++)
        free(t[k]);
    free(iws), free(iwf);
    for (int k = 0; k < 2; k++)
        nets_free(&f32[k]), nets_free(&fx[k]);
    return same ? 0 : 1;
}

/* ---- part 3: the state of a training run (--checkpoint) ------------------------------------- */

/* f32 forward activations of n samples in ws vs the fx ones left in wsx */
static void print_acts(const char *phase, const void *wsx, const float *ws, int n)
{
    const size_t c1 = (size_t)n * TQ_NET_H1_SIZE, c2 = (size_t)n * TQ_NET_H2_SIZE,
                 c3 = (size_t)n * TQ_NET_H3_SIZE;
    float *a1 = malloc(c1 * 4), *a2 = malloc(c2 * 4), *a3 = malloc(c3 * 4);
    float *f1 = malloc(c1 * 4), *f2 = malloc(c2 * 4), *f3 = malloc(c3 * 4);
    tq_net_fx_acts acts;
    if (a1 && a2 && a3 && f1 && f2 && f3 && tq_net_fx_activations(&acts, wsx) == TQ_OK) {
        tq_fx16_to_f32(f1, acts.h1, c1, acts.e_h1);
        tq_fx16_to_f32(f2, acts.h2, c2, acts.e_h2);
        tq_fx16_to_f32(f3, acts.h3, c3, acts.e_h3);
        f32_acts(ws, a1, a2, a3, n);
        print_err(phase, "h1", f1, a1, a1, c1);
        print_err(phase, "h2", f2, a2, a2, c2);
        print_err(phase, "h3", f3, a3, a3, c3);
    }
    free(a1), free(a2), free(a3), free(f1), free(f2), free(f3);
}

/* The errors of fx against f32 at the state a `tinyq train --numeric fx` checkpoint holds:
 * its online and target parameters, its Adam moments and step, on n transitions of the
 * replay records it carries. f32 runs on the same values (exact float copies; v = r^2), so
 * arith = total and only arith is meaningful. */
static int part_checkpoint(const char *path, int n)
{
    uint8_t *file = NULL;
    size_t size = 0;
    char err[4400];
    if (tq_file_read(&file, &size, err, path, (size_t)1 << 40, sizeof err) != TQ_OK) {
        fprintf(stderr, "tinyq " CMD ": %s\n", err);
        return 1;
    }
    tq_checkpoint_info info;
    const char *what = NULL;
    tq_status st = tq_checkpoint_peek(&info, &what, file, size, NULL);
    if (st == TQ_OK && info.numeric != TQ_NUMERIC_FX) {
        fprintf(stderr, "tinyq " CMD ": %s holds a float32 run: --checkpoint takes the "
                        "checkpoint of a tinyq train --numeric fx run\n", path);
        free(file);
        return 1;
    }
    size_t bytes = st == TQ_OK ? tq_dqn_mem_size(&info.cfg) : 0;
    void *mem = bytes ? malloc(bytes) : NULL;
    tq_dqn a;
    if (st == TQ_OK && !mem)
        st = TQ_ERR_NOMEM;
    if (st == TQ_OK && (st = tq_dqn_init(&a, mem, bytes, &info.cfg, 0)) == TQ_OK)
        st = tq_checkpoint_load(&a, &what, file, size, NULL);
    free(file);
    if (st != TQ_OK) {
        fprintf(stderr, "tinyq " CMD ": %s: %s\n", path, what ? what : tq_status_str(st));
        free(mem);
        return 1;
    }
    /* transitions whose stacks lie in the carried records, spread evenly */
    const tq_replay *rb = &a.replay;
    uint64_t cand[4096];
    size_t nc = 0;
    for (uint64_t i = info.rec_first; i + 1 < rb->total && nc < 4096; i++)
        if (tq_replay_valid(rb, i) && i - rb->dist[i % rb->capacity] >= info.rec_first)
            cand[nc++] = i;
    if (nc == 0) {
        fprintf(stderr, "tinyq " CMD ": %s carries no whole transition\n", path);
        free(mem);
        return 1;
    }
    if ((size_t)n > nc)
        n = (int)nc;
    nets nn;
    batch b;
    if (!nets_alloc(&nn, n) || !batch_alloc(&b)) {
        free(mem);
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    }
    const size_t X = TQ_NET_IN_SIZE;
    for (int k = 0; k < n; k++) {
        uint64_t i = cand[(size_t)k * nc / (size_t)n];
        const uint8_t *f[4], *f2[4];
        (void)tq_replay_stack(f, rb, i);
        (void)tq_replay_stack(f2, rb, i + 1);
        for (int j = 0; j < 4; j++) {
            memcpy(b.gs + (size_t)k * X + (size_t)j * TQ_PP_FRAME, f[j], TQ_PP_FRAME);
            memcpy(b.gs2 + (size_t)k * X + (size_t)j * TQ_PP_FRAME, f2[j], TQ_PP_FRAME);
        }
        size_t sl = (size_t)(i % rb->capacity);
        b.a[k] = rb->action[sl];
        b.r[k] = rb->reward[sl];
        b.done[k] = rb->done[sl];
    }
    const size_t cnt = (size_t)n * X;
    for (size_t i = 0; i < cnt; i++)
        b.s[i] = (float)b.gs[i] / 255.0f, b.s2[i] = (float)b.gs2[i] / 255.0f;
    tq_net_fx_obs_from_u8(b.x, b.gs, cnt);
    tq_net_fx_obs_from_u8(b.x2, b.gs2, cnt);
    tq_fx16_to_f32(b.sd, b.x, cnt, TQ_NET_FX_OBS_EXP);
    float *sd2 = malloc(cnt * 4);
    float *ga = malloc(NP * 4), *gf = malloc(NP * 4), *p_before = malloc(NP * 4);
    if (!sd2 || !ga || !gf || !p_before) {
        free(mem);
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    }
    tq_fx16_to_f32(sd2, b.x2, cnt, TQ_NET_FX_OBS_EXP);
    const tq_dqn_fx *fx = &a.fx;
    const tq_dqn_config *c = &a.cfg;
    const int e_r = c->fx_reward_exp;
    for (int k = 0; k < n; k++) {
        float v = ldexpf(b.r[k], -e_r);
        b.rx[k] = (int16_t)(v < 0 ? -floorf(-v + 0.5f) : floorf(v + 0.5f));
    }
    /* the f32 copies: online p, target tp, m, v = r^2 */
    params_to_f32(nn.p, fx->online, &fx->online_scales);
    params_to_f32(nn.tp, fx->target, &fx->target_scales);
    {
        size_t nt;
        const tq_net_tensor *t = tq_net_tensors(&nt);
        for (size_t k = 0; k < nt; k++) {
            tq_fx32_to_f32(nn.m + t[k].offset, fx->opt.m + t[k].offset, t[k].count,
                           fx->opt.m_scales.e[k]);
            tq_fx32_to_f32(nn.v + t[k].offset, fx->opt.r + t[k].offset, t[k].count,
                           fx->opt.r_scales.e[k]);
        }
        for (size_t i = 0; i < NP; i++)
            nn.v[i] *= nn.v[i];
    }
    memcpy(nn.px, fx->online, NP * 2);
    nn.sc = fx->online_scales;
    memcpy(nn.mx, fx->opt.m, NP * 4);
    memcpy(nn.rx, fx->opt.r, NP * 4);
    nn.opt.m_scales = fx->opt.m_scales;
    nn.opt.r_scales = fx->opt.r_scales;
    nn.opt.adam = fx->opt.adam;
    nn.step = fx->opt.adam.step;
    nn.acfg = c->adam;
    const tq_net_fx_learn_config *lc = &fx->cfg.learn;
    printf("checkpoint %s: agent step %llu, gradient steps %llu, Adam step %u; %d transitions "
           "of its replay records (errors of fx against f32 on the same values)\n",
           path, (unsigned long long)info.agent_steps, (unsigned long long)info.grad_steps,
           (unsigned)fx->opt.adam.step, n);
    /* TD targets: fx as tq_dqn_fx_learn, f32 the same way on the float copies */
    int16_t qn[TQ_MAX_BATCH * 5], qo[TQ_MAX_BATCH * 5], q[TQ_MAX_BATCH * 5], y[TQ_MAX_BATCH];
    int16_t dq[TQ_MAX_BATCH * 5];
    float qnf[TQ_MAX_BATCH * 5], qof[TQ_MAX_BATCH * 5], yf[TQ_MAX_BATCH], yfx[TQ_MAX_BATCH];
    float qa[TQ_MAX_BATCH * 5], qf[TQ_MAX_BATCH * 5], dqf[TQ_MAX_BATCH * 5];
    int e_qn, e_qo = 0, e_q, e_y, e_dq, e_l;
    int32_t loss;
    st = tq_net_forward_fx(qn, &e_qn, nn.wsx, fx->target, &fx->target_scales, b.x2,
                           TQ_NET_FX_OBS_EXP, n);
    if (st == TQ_OK && c->double_dqn)
        st = tq_net_forward_fx(qo, &e_qo, nn.wsx, nn.px, &nn.sc, b.x2, TQ_NET_FX_OBS_EXP, n);
    if (st == TQ_OK)
        st = tq_net_forward_f32(qnf, nn.wst, nn.tp, sd2, n);
    if (st == TQ_OK && c->double_dqn)
        st = tq_net_forward_f32(qof, nn.ws, nn.p, sd2, n);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "target forward", st);
    float rf[TQ_MAX_BATCH];
    tq_fx16_to_f32(rf, b.rx, (size_t)n, e_r); /* f32 gets the same (rounded) rewards */
    for (int i = 0; i < n; i++) {
        int bf = 0, bx = 0;
        for (int k = 1; k < 5; k++) {
            if (c->double_dqn ? qof[i * 5 + k] > qof[i * 5 + bf] : qnf[i * 5 + k] > qnf[i * 5 + bf])
                bf = k;
            if (c->double_dqn ? qo[i * 5 + k] > qo[i * 5 + bx] : qn[i * 5 + k] > qn[i * 5 + bx])
                bx = k;
        }
        yf[i] = rf[i] + (b.done[i] ? 0.0f : c->gamma * qnf[i * 5 + bf]);
        int16_t v = qn[i * 5 + bx];
        for (int k = 0; k < 5; k++)
            qn[i * 5 + k] = v;
    }
    st = tq_td_target_fx(y, &e_y, qn, e_qn, b.rx, e_r, b.done, lc->gamma_q30, n, 5);
    if (st == TQ_OK)
        st = tq_net_forward_fx(q, &e_q, nn.wsx, nn.px, &nn.sc, b.x, TQ_NET_FX_OBS_EXP, n);
    if (st == TQ_OK)
        st = tq_td_loss_fx(&loss, &e_l, dq, &e_dq, q, e_q, b.a, y, e_y, n, 5, lc->loss,
                           lc->huber_delta_q16);
    if (st == TQ_OK)
        st = tq_net_forward_f32(qa, nn.ws, nn.p, b.sd, n);
    if (st != TQ_OK)
        return tq_cli_fail(CMD, "forward", st);
    print_acts("forward", nn.wsx, nn.ws, n);
    tq_fx16_to_f32(qf, q, (size_t)n * 5, e_q);
    print_err("forward", "q", qf, qa, qa, (size_t)n * 5);
    tq_fx16_to_f32(yfx, y, (size_t)n, e_y);
    print_err("forward", "td_target", yfx, yf, yf, (size_t)n);
    float lf = 0;
    float dq32[TQ_MAX_BATCH * 5];
    (void)tq_td_loss_f32(&lf, dq32, qa, b.a, yf, n, 5, c->loss, c->huber_delta);
    printf("forward loss fx %.6g f32 %.6g\n", ldexp((double)loss, e_l), (double)lf);
    /* backward from the same dq (fx's, as floats) */
    tq_fx16_to_f32(dqf, dq, (size_t)n * 5, e_dq);
    if ((st = tq_net_backward_f32(ga, nn.ws, nn.p, b.sd, dqf, n)) != TQ_OK ||
        (st = tq_net_backward_fx(nn.gx, &nn.gsc, nn.wsx, nn.px, &nn.sc, b.x, dq, e_dq, n)) !=
            TQ_OK)
        return tq_cli_fail(CMD, "backward", st);
    params_to_f32(gf, nn.gx, &nn.gsc);
    size_t ntn;
    const tq_net_tensor *t = tq_net_tensors(&ntn);
    for (size_t i = 0; i < ntn; i++)
        print_err("backward", t[i].name, gf + t[i].offset, ga + t[i].offset, ga + t[i].offset,
                  t[i].count);
    /* update: the run's clip and one Adam step from its moments, each side's own gradients */
    uint64_t norm;
    int en;
    if (lc->max_norm_q16)
        tq_clip_grad_norm_fx(nn.gx, nn.gsc.e, &norm, &en, tq_net_fx_bounds(), TQ_NET_N_TENSORS,
                             lc->max_norm_q16, TQ_FX_ROUND_NEAREST, NULL);
    else
        tq_grad_norm_fx(&norm, &en, nn.gx, nn.gsc.e, tq_net_fx_bounds(), TQ_NET_N_TENSORS);
    float na = c->grad_clip > 0 ? tq_clip_grad_norm_f32(ga, NP, c->grad_clip)
                                : tq_grad_norm_f32(ga, NP);
    printf("update grad_norm fx %.6g f32 %.6g\n", ldexp((double)norm, en), (double)na);
    memcpy(p_before, nn.p, NP * 4);
    tq_rng rng;
    tq_rng_seed(&rng, 3, 3);
    tq_adam_fx_config acfg = lc->adam;
    acfg.rounding = TQ_FX_ROUND_NEAREST;
    if ((st = tq_adam_step_fx(nn.px, nn.sc.e, nn.mx, nn.opt.m_scales.e, nn.rx,
                              nn.opt.r_scales.e, &nn.opt.adam, nn.gx, nn.gsc.e,
                              tq_net_fx_bounds(), TQ_NET_N_TENSORS, &acfg, &rng)) != TQ_OK ||
        (st = tq_adam_step_f32(nn.p, nn.m, nn.v, &nn.step, ga, NP, &nn.acfg)) != TQ_OK)
        return tq_cli_fail(CMD, "adam", st);
    params_to_f32(gf, nn.px, &nn.sc);
    const double lr = nn.acfg.lr;
    for (size_t i = 0; i < ntn; i++) {
        double mx = 0, sum = 0;
        for (size_t j = t[i].offset; j < t[i].offset + t[i].count; j++) {
            double du_fx = (double)gf[j] - (double)p_before[j];
            double du_f = (double)nn.p[j] - (double)p_before[j];
            double d = fabs(du_fx - du_f) / lr;
            mx = d > mx ? d : mx;
            sum += d;
        }
        printf("update %-13s max %.3f lr mean %.4f lr\n", t[i].name, mx,
               sum / (double)t[i].count);
    }
    free(sd2), free(ga), free(gf), free(p_before);
    nets_free(&nn);
    batch_free(&b);
    free(mem);
    return 0;
}

#define FX_USAGE                                                                               \
    "usage: tinyq bench fx [--steps N] [--batch B] [--golden-batch G] [--seed S]\n"           \
    "       tinyq bench fx --speed [--steps N] [--batch B] [--seed S]\n"                       \
    "       tinyq bench fx --checkpoint FILE [--golden-batch G]\n"

int tq_bench_fx(int argc, char **argv)
{
    long steps = 300, bsz = 8, gbatch = TQ_MAX_BATCH;
    unsigned long long seed = 1;
    const char *ckpt = NULL;
    int speed = 0, steps_set = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--speed") == 0) {
            speed = 1;
            continue;
        }
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            printf(FX_USAGE "\n"
                   "Error of the fixed-point network against float32: per layer (forward),\n"
                   "per gradient (backward) and per update (one clipped Adam step) on the\n"
                   "golden inputs of the tests (batch G, default %d), then N (default 300) learn\n"
                   "steps of both on a small synthetic DQN problem (batch B, default 8; replay\n"
                   "seed S, default 1) with losses, Q error and parameter drift every 50 steps\n"
                   "(against two f32 controls: batches reordered, and f32 with its gradients\n"
                   "rounded to 15 bits), and the median learn-step time of f32 and fx.\n"
                   "--checkpoint FILE: instead, the same per-layer and per-phase errors at the\n"
                   "state of a tinyq train --numeric fx run (its checkpoint: parameters, target\n"
                   "network, Adam moments) on G transitions of the replay records it carries,\n"
                   "f32 running on the same values (TD target and loss included).\n"
                   "--speed: instead, CPU ms per learn step (batch B) and per batch-1 forward\n"
                   "of f32 and fx, each with the ref and the fast kernels, in turns (medians\n"
                   "of N, default here 20), and whether fx fast kept fx ref's bits (exit 1 if\n"
                   "not).\n",
                   TQ_MAX_BATCH);
            return 0;
        }
        long *dst = strcmp(argv[i], "--steps") == 0   ? &steps
                    : strcmp(argv[i], "--batch") == 0 ? &bsz
                    : strcmp(argv[i], "--golden-batch") == 0 ? &gbatch
                                                              : NULL;
        if (dst || strcmp(argv[i], "--seed") == 0) {
            if (i + 1 == argc) {
                fprintf(stderr, "tinyq bench fx: option '%s' requires a value\n", argv[i]);
                return 2;
            }
            const char *opt = argv[i++];
            steps_set |= dst == &steps;
            if (dst ? !tq_cli_parse_long(CMD, opt, argv[i], 1, dst == &steps ? 1000000 : TQ_MAX_BATCH, dst)
                    : !tq_cli_parse_u64(CMD, opt, argv[i], &seed))
                return 2;
            continue;
        }
        if (strcmp(argv[i], "--checkpoint") == 0) {
            if (i + 1 == argc) {
                fprintf(stderr, "tinyq bench fx: option '%s' requires a value\n", argv[i]);
                return 2;
            }
            ckpt = argv[++i];
            continue;
        }
        fprintf(stderr, "tinyq bench fx: %s '%s'\n" FX_USAGE,
                argv[i][0] == '-' ? "unknown option" : "unexpected argument", argv[i]);
        return 2;
    }
    if (ckpt)
        return part_checkpoint(ckpt, (int)gbatch);
    if (speed) {
        batch sb;
        if (!batch_alloc(&sb))
            return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
        int rc = part_speed(&sb, (int)bsz, steps_set ? steps : 20, seed);
        batch_free(&sb);
        return rc;
    }
    nets n, c, g;
    batch b, bc;
    if (!nets_alloc(&n, (int)bsz) || !batch_alloc(&b) || !batch_alloc(&bc))
        return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
    int rc = part_golden(&n, &b, (int)gbatch);
    nets_free(&n);
    if (rc == 0) {
        if (!nets_alloc(&n, (int)bsz) || !nets_alloc(&c, (int)bsz) || !nets_alloc(&g, (int)bsz))
            return tq_cli_fail(CMD, "allocation", TQ_ERR_NOMEM);
        rc = part_synthetic(&n, &c, &g, &b, &bc, (int)bsz, steps, seed);
        nets_free(&n);
        nets_free(&c);
        nets_free(&g);
    }
    batch_free(&b);
    batch_free(&bc);
    return rc;
}
