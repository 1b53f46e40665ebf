/* tinyq program — `tinyq infer --model FILE --input FILE`: Q-values and greedy actions of a
 * safetensors network for raw float32 observations. */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "tinyq/exec.h"
#include "cmds.h"
#include "fileio.h"
#include "tinyq/net.h"
#include "tinyq/safetensors.h"

#define SAMPLE_BYTES ((size_t)TQ_NET_IN_SIZE * 4)

static void infer_usage(FILE *f)
{
    fprintf(f, "usage: tinyq infer --model FILE --input FILE [--kernels ref|fast]\n\n"
               "Runs the network in FILE (safetensors, F32 tensors conv1.weight ... fc2.bias in\n"
               "PyTorch layouts) on every sample of the input: raw little-endian float32 of\n"
               "shape (N,4,84,84), N from the file size (%zu bytes per sample).\n"
               "Prints one line per sample: the 5 Q-values (%%.9g) separated by spaces, then\n"
               "the greedy action (index of the first largest Q-value).\n"
               "  --model FILE   network weights (.safetensors), required\n"
               "  --input FILE   observations, required\n"
               "  --kernels K    ref (default): the portable reference kernels; fast: the FMA\n"
               "                 kernels for this CPU (Q-values differ in the last bits)\n",
            SAMPLE_BYTES);
}

static int fail_msg(const char *msg)
{
    fprintf(stderr, "tinyq infer: %s\n", msg);
    return 1;
}

/* params <- the network in path; 0 on success, else prints why and returns 1 */
static int load_model(float *params, const char *path)
{
    char err[512];
    uint8_t *file;
    size_t size;
    /* the largest valid file: the data plus a header at its limit */
    size_t max = 8 + (size_t)TQ_ST_MAX_HEADER + 4 * (size_t)TQ_NET_N_PARAMS;
    if (tq_file_read(&file, &size, err, path, max, sizeof err) != TQ_OK)
        return fail_msg(err);
    tq_st_error e;
    tq_status st = tq_st_net_load(params, &e, file, size);
    free(file);
    if (st != TQ_OK) {
        tq_st_error_message(err, &e, sizeof err);
        fprintf(stderr, "tinyq infer: %s: %s\n", path, err);
        return 1;
    }
    return 0;
}

/* x <- one sample decoded from little-endian bytes (any host byte order); 0 if finite */
static int decode_sample(float *x, const uint8_t *b, size_t *bad)
{
    for (size_t i = 0; i < (size_t)TQ_NET_IN_SIZE; i++, b += 4) {
        uint32_t u = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 |
                     (uint32_t)b[3] << 24;
        if ((u & 0x7f800000u) == 0x7f800000u) {
            *bad = i;
            return 1;
        }
        memcpy(&x[i], &u, 4);
    }
    return 0;
}

static int run(float *params, float *infer_ws, float *x, uint8_t *raw, const char *input,
               const tq_exec *ex)
{
    char err[512];
    FILE *in;
    uint64_t size;
    if (tq_file_open(&in, &size, err, input, sizeof err) != TQ_OK)
        return fail_msg(err);
    if (size != UINT64_MAX && (size == 0 || size % SAMPLE_BYTES != 0)) {
        fclose(in);
        fprintf(stderr,
                "tinyq infer: %s: %llu bytes is not a positive multiple of one sample "
                "(4x84x84 float32 = %zu bytes)\n",
                input, (unsigned long long)size, SAMPLE_BYTES);
        return 1;
    }
    int rc = 0;
    unsigned long long n = 0;
    for (;; n++) {
        size_t got = fread(raw, 1, SAMPLE_BYTES, in);
        if (got != SAMPLE_BYTES) {
            if (ferror(in)) {
                fprintf(stderr, "tinyq infer: %s: read error\n", input);
                rc = 1;
            } else if (got != 0 || n == 0) { /* a stream of unknown size ended badly */
                fprintf(stderr,
                        "tinyq infer: %s: %llu bytes is not a positive multiple of one sample "
                        "(4x84x84 float32 = %zu bytes)\n",
                        input, n * (unsigned long long)SAMPLE_BYTES + got, SAMPLE_BYTES);
                rc = 1;
            }
            break;
        }
        size_t bad;
        if (decode_sample(x, raw, &bad)) {
            fprintf(stderr, "tinyq infer: %s: sample %llu, element %zu is not finite\n", input,
                    n, bad);
            rc = 1;
            break;
        }
        float q[TQ_NET_N_ACTIONS];
        tq_status st = tq_net_infer_ex_f32(q, infer_ws, params, x, ex);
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
        {"kernels", required_argument, 0, 'k'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    const char *model = NULL, *input = NULL;
    int kernels = TQ_KERNELS_REF;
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
        case 'k':
            if (!tq_cli_parse_kernels("infer", optarg, &kernels))
                return 2;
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
    float *params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *params);
    float *infer_ws = malloc(tq_net_infer_ws_size_f32() * sizeof *infer_ws);
    float *x = malloc((size_t)TQ_NET_IN_SIZE * sizeof *x);
    uint8_t *raw = malloc(SAMPLE_BYTES);
    int rc;
    if (!params || !infer_ws || !x || !raw)
        rc = tq_cli_fail("infer", "allocating the network", TQ_ERR_NOMEM);
    else {
        tq_exec ex;
        rc = load_model(params, model);
        if (rc == 0 && tq_exec_init(&ex, kernels, 1, NULL, NULL) != TQ_OK)
            rc = tq_cli_fail("infer", "execution context", TQ_ERR_ARG);
        if (rc == 0)
            rc = run(params, infer_ws, x, raw, input, &ex);
    }
    free(params);
    free(infer_ws);
    free(x);
    free(raw);
    return rc;
}
