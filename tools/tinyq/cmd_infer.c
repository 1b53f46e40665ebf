/* tinyq program — `tinyq infer --model FILE --input FILE [--numeric f32|s8|fx]`: Q-values
 * and greedy actions of a network for raw float32 observations, in float32, int8 or fixed
 * point (tq_net_infer_fx). */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "tinyq/exec.h"
#include "cmds.h"
#include "fileio.h"
#include "threads.h"
#include "model.h"
#include "obsfile.h"
#include "tinyq/net.h"
#include "tinyq/net_fx.h"
#include "tinyq/safetensors.h"

#define SAMPLE_BYTES ((size_t)TQ_NET_IN_SIZE * 4)

static void infer_usage(FILE *f)
{
    fprintf(f, "usage: tinyq infer --model FILE --input FILE [--kernels ref|fast]\n"
               "                   [--numeric f32|s8|fx] [--calib FILE] [--raw] [--compare]\n"
               "                   [--rounding gptq|nearest]\n\n"
               "Runs the network in FILE (safetensors, F32 tensors conv1.weight ... fc2.bias in\n"
               "PyTorch layouts, or an int8 network from tinyq export --numeric s8) on every\n"
               "sample of the input: raw little-endian float32 of shape (N,4,84,84), N from the\n"
               "file size (%zu bytes per sample).\n"
               "Prints one line per sample: the 5 Q-values (%%.9g) separated by spaces, then\n"
               "the greedy action (index of the first largest Q-value).\n"
               "  --model FILE    network weights (.safetensors), required\n"
               "  --input FILE    observations, required\n"
               "  --kernels K     float32: ref (default), the portable reference kernels; fast:\n"
               "                  the FMA kernels for this CPU (Q-values differ in the last bits)\n"
               "  --numeric N     f32 (default for a float32 file) or s8: the int8 network\n"
               "                  (TFLite convention; default for an int8 file). Its Q-values\n"
               "                  are int32 accumulators times one scale. fx: the fixed-point\n"
               "                  network (default for an fx file from tinyq train --numeric\n"
               "                  fx; a float32 FILE is rounded to 14 bits per tensor); the\n"
               "                  input is rounded to 2^-14, Q-values are int16 times 2^e.\n"
               "  --calib FILE    observation stacks (tinyq rollout --stacks) calibrating the\n"
               "                  int8 activation ranges of a float32 FILE (needed for s8)\n"
               "  --rounding R    int8 weights of a float32 FILE: gptq (default; GPTQ, the\n"
               "                  rounding errors moved to later inputs by the calibration\n"
               "                  Hessian) or nearest (each weight rounded alone)\n"
               "  --raw           s8: print the int32 accumulators instead of Q-values (the\n"
               "                  format of the firmware demo, build/mcu/demo-m4.elf)\n"
               "  --compare       s8 from a float32 FILE: also run float32 and print to stderr\n"
               "                  the largest Q error, the greedy-action agreement, and how many\n"
               "                  disagreements are near-ties (f32's best two Q-values within\n"
               "                  1 %% of |Q|)\n",
            SAMPLE_BYTES);
}

static int fail_msg(const char *msg)
{
    fprintf(stderr, "tinyq infer: %s\n", msg);
    return 1;
}

typedef struct infer_opts {
    int s8, fx, raw, compare;
    const tq_exec *ex; /* float32 kernels */
} infer_opts;

/* s8 against f32 over the samples */
typedef struct compare_acc {
    unsigned long long n, agree;
    unsigned long long close;      /* samples whose f32 top-2 gap is below 1 % of |Q| */
    unsigned long long close_dis;  /* disagreements among them */
    double max_err, q_min, q_max;
} compare_acc;

static int run(const tqm_model *m, const infer_opts *io, float *infer_ws, int8_t *ws8,
               float *x, uint8_t *raw, const char *input)
{
    compare_acc cmp = {0, 0, 0, 0, 0.0, 0.0, 0.0};
    static _Alignas(4) int8_t xq[TQ_NET_IN_SIZE]; /* consumed by tq_net_infer_s8 (h2) */
    char err[4400];
    FILE *in;
    uint64_t size;
    if (tq_file_open(&in, &size, err, input, sizeof err) != TQ_OK)
        return fail_msg(err);
    tq_obs_reader rd; /* obsfile.h: sizes, short reads and non-finite values */
    if (!tq_obs_begin(&rd, err, in, size, input, raw, sizeof err)) {
        fclose(in);
        return fail_msg(err);
    }
    int rc = 0;
    for (;;) {
        int got = tq_obs_next(&rd, x, err, sizeof err);
        if (got <= 0) {
            if (got < 0)
                rc = fail_msg(err);
            break;
        }
        unsigned long long n = rd.n - 1;
        float q[TQ_NET_N_ACTIONS];
        if (io->fx) {
            static int16_t xf[TQ_NET_IN_SIZE];
            int16_t q16[TQ_NET_N_ACTIONS];
            int e_q = 0;
            tq_status st = tq_fx16_from_f32_at(xf, x, TQ_NET_IN_SIZE, TQ_NET_FX_OBS_EXP);
            if (st == TQ_OK)
                st = tq_net_infer_fx(q16, &e_q, m->infer_ws_fx, m->fx, &m->fx_scales, xf,
                                     TQ_NET_FX_OBS_EXP);
            if (st != TQ_OK) {
                rc = tq_cli_fail("infer", "fx forward", st);
                break;
            }
            int best = 0;
            for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
                printf("%.9g ", ldexp((double)q16[a], e_q));
                best = q16[a] > q16[best] ? a : best;
            }
            printf("%d\n", best);
            continue;
        }
        if (io->s8) {
            int32_t q8[TQ_NET_N_ACTIONS];
            if (tq_quant_input_s8(xq, x, TQ_NET_IN_SIZE) != TQ_OK) {
                fprintf(stderr,
                        "tinyq infer: %s: sample %llu has values outside [0, 1]: the int8 "
                        "input is gray / 255\n",
                        input, n);
                rc = 1;
                break;
            }
            tq_status st = tq_net_infer_s8(q8, ws8, m->s8, xq);
            if (st != TQ_OK) {
                rc = tq_cli_fail("infer", "int8 forward", st);
                break;
            }
            tqm_print_s8(q8, &m->scales, io->raw);
            if (!io->compare)
                continue;
            float qs[TQ_NET_N_ACTIONS];
            tq_quant_q_f32(qs, q8, &m->scales);
            if ((st = tq_net_infer_ex_f32(q, infer_ws, m->params, x, io->ex)) != TQ_OK) {
                rc = tq_cli_fail("infer", "forward", st);
                break;
            }
            int bf = 0;
            for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
                double e = (double)qs[a] - (double)q[a];
                cmp.max_err = e > cmp.max_err ? e : -e > cmp.max_err ? -e : cmp.max_err;
                if (cmp.n == 0 && a == 0)
                    cmp.q_min = cmp.q_max = (double)q[a];
                cmp.q_min = (double)q[a] < cmp.q_min ? (double)q[a] : cmp.q_min;
                cmp.q_max = (double)q[a] > cmp.q_max ? (double)q[a] : cmp.q_max;
                bf = q[a] > q[bf] ? a : bf;
            }
            int second = bf == 0 ? 1 : 0;
            for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
                second = a != bf && q[a] > q[second] ? a : second;
            double gap = (double)q[bf] - (double)q[second];
            int close = gap < 0.01 * ((double)q[bf] < 0 ? -(double)q[bf] : (double)q[bf]);
            int agree = bf == tq_net_greedy_s8(q8);
            cmp.agree += agree;
            cmp.close += close;
            cmp.close_dis += close && !agree;
            cmp.n++;
            continue;
        }
        tq_status st = tq_net_infer_ex_f32(q, infer_ws, m->params, x, io->ex);
        if (st != TQ_OK) {
            rc = tq_cli_fail("infer", "forward", st);
            break;
        }
        int best = 0;
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
            if (!(q[a] - q[a] == 0.0f)) { /* inf or NaN: the input is too large for f32 */
                fprintf(stderr, "tinyq infer: %s: sample %llu: Q-value %d is not finite\n",
                        input, n, a);
                rc = 1;
                break;
            }
            if (q[a] > q[best])
                best = a;
        }
        if (rc)
            break;
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++)
            printf("%.9g ", (double)q[a]);
        printf("%d\n", best);
    }
    fclose(in);
    if (rc == 0 && io->compare && cmp.n > 0)
        fprintf(stderr,
                "tinyq infer: s8 against f32 on %llu samples: max |Q error| %.6g (f32 Q in "
                "[%.6g, %.6g]), greedy agreement %llu/%llu (%.2f %%); %llu disagreements, "
                "%llu of them where f32's best two Q-values are within 1 %% of |Q| (%llu "
                "samples are)\n",
                cmp.n, cmp.max_err, cmp.q_min, cmp.q_max, cmp.agree, cmp.n,
                100.0 * (double)cmp.agree / (double)cmp.n, cmp.n - cmp.agree, cmp.close_dis,
                cmp.close);
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "tinyq infer: writing the output failed\n");
        rc = 1;
    }
    return rc;
}

int tq_cmd_infer(int argc, char **argv)
{
    static const struct option opts[] = {
        {"model", required_argument, 0, 'm'},
        {"input", required_argument, 0, 'i'},
        {"numeric", required_argument, 0, 'n'},
        {"calib", required_argument, 0, 'c'},
        {"raw", no_argument, 0, 'r'},
        {"compare", no_argument, 0, 'C'},
        {"kernels", required_argument, 0, 'k'},
        {"rounding", required_argument, 0, 'R'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    const char *model = NULL, *input = NULL, *numeric = NULL, *calib = NULL;
    infer_opts io = {0, 0, 0, 0, NULL};
    int kernels = TQ_KERNELS_REF, nearest = 0;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'm':
            model = optarg;
            break;
        case 'i':
            input = optarg;
            break;
        case 'n':
            if (strcmp(optarg, "f32") != 0 && strcmp(optarg, "s8") != 0 &&
                strcmp(optarg, "fx") != 0) {
                fprintf(stderr, "tinyq infer: invalid value for --numeric: '%s' (expected f32, "
                                "s8 or fx)\n", optarg);
                return 2;
            }
            numeric = optarg;
            break;
        case 'c':
            calib = optarg;
            break;
        case 'r':
            io.raw = 1;
            break;
        case 'C':
            io.compare = 1;
            break;
        case 'k':
            if (!tq_cli_parse_kernels("infer", optarg, &kernels))
                return 2;
            break;
        case 'R':
            if (strcmp(optarg, "gptq") != 0 && strcmp(optarg, "nearest") != 0) {
                fprintf(stderr, "tinyq infer: invalid value for --rounding: '%s' (expected gptq "
                                "or nearest)\n", optarg);
                return 2;
            }
            nearest = strcmp(optarg, "nearest") == 0;
            break;
        case 'h':
            infer_usage(stdout);
            return 0;
        default:
            infer_usage(stderr);
            return 2;
        }
    }
    if (!tq_cli_args_done("infer", argc, argv, optind,
                          !model ? "--model FILE" : !input ? "--input FILE" : NULL)) {
        infer_usage(stderr);
        return 2;
    }
    int want_s8 = numeric && strcmp(numeric, "s8") == 0;
    int want_fx = numeric && strcmp(numeric, "fx") == 0;
    if ((io.raw || io.compare || calib) && numeric && !want_s8) {
        fprintf(stderr, "tinyq infer: --raw, --compare and --calib go with --numeric s8\n");
        return 2;
    }
    want_s8 |= io.raw || io.compare || calib != NULL;
    tqm_model m;
    if (tqm_load("infer", &m, model, want_s8 && nearest ? TQM_S8_NEAREST : want_s8, calib) != 0)
        return 1;
    if (numeric && !want_s8 && !m.has_f32) {
        fprintf(stderr, "tinyq infer: %s is an int8 network: it runs with --numeric s8 only\n",
                model);
        tqm_free(&m);
        return 1;
    }
    if (want_fx && !m.has_fx && !m.has_f32) {
        fprintf(stderr, "tinyq infer: %s is an int8 network: it runs with --numeric s8 only\n",
                model);
        tqm_free(&m);
        return 1;
    }
    if (want_fx && !m.has_fx) { /* a float32 file: rounded to fx (14 bits per tensor) */
        m.fx = malloc((size_t)TQ_NET_N_PARAMS * sizeof *m.fx);
        tq_status st = m.fx ? tq_net_fx_from_f32(m.fx, &m.fx_scales, m.params) : TQ_ERR_NOMEM;
        if (st != TQ_OK) {
            tqm_free(&m);
            return tq_cli_fail("infer", "rounding the network to fx", st);
        }
        m.has_fx = 1;
    }
    io.fx = want_fx || (!numeric && m.has_fx && !want_s8);
    io.s8 = !io.fx && (want_s8 || !m.has_f32);
    if (io.fx) {
        m.infer_ws_fx = malloc(tq_net_infer_ws_size_fx());
        if (!m.infer_ws_fx) {
            tqm_free(&m);
            return tq_cli_fail("infer", "allocating the network", TQ_ERR_NOMEM);
        }
    }
    tq_exec ex;
    tq_pool *pool; /* NULL: one thread */
    if (!tq_exec_make(&ex, &pool, "infer", kernels, 1)) { /* TQ_ISA refused */
        tqm_free(&m);
        return 2;
    }
    io.ex = &ex;
    if (io.compare && !m.has_f32) {
        fprintf(stderr, "tinyq infer: --compare needs a float32 network (%s is int8)\n", model);
        tqm_free(&m);
        return 1;
    }
    float *infer_ws = malloc(tq_net_infer_ws_size_f32() * sizeof *infer_ws);
    int8_t *ws8 = malloc(tq_net_infer_ws_size_s8());
    float *x = malloc((size_t)TQ_NET_IN_SIZE * sizeof *x);
    uint8_t *raw = malloc(SAMPLE_BYTES);
    int rc;
    if (!infer_ws || !ws8 || !x || !raw)
        rc = tq_cli_fail("infer", "allocating the network", TQ_ERR_NOMEM);
    else
        rc = run(&m, &io, infer_ws, ws8, x, raw, input);
    tqm_free(&m);
    free(infer_ws);
    free(ws8);
    free(x);
    free(raw);
    return rc;
}
