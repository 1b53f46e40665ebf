/* tinyq program — `tinyq export`: a network in the numeric variant and file format a
 * deployment needs (int8 or float32; safetensors or a C header for firmware), and
 * observation stacks as a C header. */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "model.h"
#include "model_file.h"
#include "tinyq/init.h"
#include "tinyq/rng.h"

/* Cortex-M4 demo budget (issue 10): model + code in 700 KiB of flash. The model alone must
 * leave room for the code: 16 KiB. */
#define M4_FLASH_BUDGET (700u * 1024u)
#define M4_CODE_RESERVE (16u * 1024u)

static void usage(FILE *f)
{
    fprintf(f,
            "usage: tinyq export (--model FILE | --xavier SEED) --numeric s8|f32|fx\n"
            "                    --format c|safetensors --out PATH [--calib STACKS]\n"
            "                    [--target cortex-m4]\n"
            "       tinyq export --stacks FILE --out PATH [--count N]\n\n"
            "Writes the network in FILE (float32 or int8 safetensors) as\n"
            "  --numeric s8     int8, TFLite convention (a float32 FILE is quantized with the\n"
            "                   activation ranges of --calib STACKS, observation stacks from\n"
            "                   tinyq rollout --stacks)\n"
            "  --numeric f32    float32 (from a float32 FILE, or an fx FILE: its exact values)\n"
            "  --numeric fx     fixed point (tinyq train --numeric fx's model format: I16\n"
            "                   tensors and an I32 exponent <name>_exp each); a float32 FILE\n"
            "                   is rounded to nearest at 14 bits per tensor; safetensors only\n"
            "  --format c       a C header of const arrays (flash): tq_net_s8 tq_model_s8 or\n"
            "                   float tq_model_f32[], with the quantization parameters\n"
            "  --format safetensors   int8: I8 weights, I32 biases/multipliers/shifts/zero\n"
            "                   points, F32 scales; f32: the usual F32 tensors\n"
            "  --xavier SEED    instead of --model: a Xavier-initialised network\n"
            "                   (tq_net_init_f32, PCG32 seeded with SEED, stream 0)\n"
            "  --target cortex-m4   refuse a network whose constants do not fit the demo's\n"
            "                   700 KiB of flash with 16 KiB left for code\n"
            "  --stacks FILE    observation stacks (N,4,84,84) float32 -> a C header of int8\n"
            "                   frames (each distinct frame once) for the firmware demo;\n"
            "                   --count N keeps the first N stacks\n"
            "The output appears whole or not at all.\n");
}

static int export_stacks(const char *path, const char *out, long count)
{
    float *x;
    size_t n;
    if (tqm_read_stacks("export", &x, &n, path))
        return 1;
    if (count > 0 && (size_t)count > n) {
        fprintf(stderr, "tinyq export: --count %ld but %s holds %zu stacks\n", count, path, n);
        free(x);
        return 1;
    }
    int rc = tqm_write_c_stacks("export", out, x, count > 0 ? (size_t)count : n);
    free(x);
    return rc;
}

int tq_cmd_export(int argc, char **argv)
{
    static const struct option opts[] = {
        {"model", required_argument, 0, 'm'},  {"xavier", required_argument, 0, 'x'},
        {"numeric", required_argument, 0, 'n'}, {"format", required_argument, 0, 'f'},
        {"out", required_argument, 0, 'o'},    {"calib", required_argument, 0, 'c'},
        {"target", required_argument, 0, 't'}, {"stacks", required_argument, 0, 's'},
        {"count", required_argument, 0, 'k'},  {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    const char *model = NULL, *numeric = NULL, *format = NULL, *out = NULL, *calib = NULL,
               *target = NULL, *stacks = NULL;
    unsigned long long seed = 0;
    int have_seed = 0, c;
    long count = 0;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'm': model = optarg; break;
        case 'x':
            if (!tq_cli_parse_u64("export", "--xavier", optarg, &seed))
                return 2;
            have_seed = 1;
            break;
        case 'n': numeric = optarg; break;
        case 'f': format = optarg; break;
        case 'o': out = optarg; break;
        case 'c': calib = optarg; break;
        case 't': target = optarg; break;
        case 's': stacks = optarg; break;
        case 'k':
            if (!tq_cli_parse_long("export", "--count", optarg, 1, 1000, &count))
                return 2;
            break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (optind != argc) {
        fprintf(stderr, "tinyq export: unexpected argument '%s'\n", argv[optind]);
        usage(stderr);
        return 2;
    }
    if (stacks) {
        if (!out || model || have_seed || numeric || format || calib || target) {
            fprintf(stderr, "tinyq export: --stacks FILE takes --out PATH (and --count N) only\n");
            return 2;
        }
        return export_stacks(stacks, out, count);
    }
    const char *missing = !model && !have_seed ? "--model FILE or --xavier SEED"
                          : !numeric           ? "--numeric s8|f32|fx"
                          : !format            ? "--format c|safetensors"
                          : !out               ? "--out PATH"
                                               : NULL;
    if (missing || (model && have_seed)) {
        if (missing)
            fprintf(stderr, "tinyq export: missing %s\n", missing);
        else
            fprintf(stderr, "tinyq export: --model and --xavier exclude each other\n");
        usage(stderr);
        return 2;
    }
    int s8 = strcmp(numeric, "s8") == 0, cfmt = strcmp(format, "c") == 0;
    int fx = strcmp(numeric, "fx") == 0;
    if (!s8 && !fx && strcmp(numeric, "f32") != 0) {
        fprintf(stderr,
                "tinyq export: invalid value for --numeric: '%s' (expected s8, f32 or fx)\n",
                numeric);
        return 2;
    }
    if (fx && (cfmt || target)) {
        fprintf(stderr, "tinyq export: --numeric fx writes --format safetensors only (no "
                        "--format c or --target)\n");
        return 2;
    }
    if (!cfmt && strcmp(format, "safetensors") != 0) {
        fprintf(stderr,
                "tinyq export: invalid value for --format: '%s' (expected c or safetensors)\n",
                format);
        return 2;
    }
    if (target && strcmp(target, "cortex-m4") != 0) {
        fprintf(stderr, "tinyq export: unknown --target '%s' (known: cortex-m4)\n", target);
        return 2;
    }
    if (calib && !s8) {
        fprintf(stderr, "tinyq export: --calib goes with --numeric s8\n");
        return 2;
    }
    tqm_model m;
    char source[64];
    if (have_seed) {
        memset(&m, 0, sizeof m);
        m.action_repeat = 1;
        m.params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *m.params);
        if (!m.params)
            return tq_cli_fail("export", "allocating the network", TQ_ERR_NOMEM);
        tq_rng rng;
        tq_rng_seed(&rng, seed, 0);
        tq_net_init_f32(m.params, &rng);
        m.has_f32 = 1;
        snprintf(source, sizeof source, "a Xavier initialisation, seed %llu", seed);
        if (s8) {
            if (!calib) {
                fprintf(stderr, "tinyq export: --numeric s8 needs --calib STACKS\n");
                tqm_free(&m);
                return 1;
            }
            float *x;
            size_t n;
            int rc = tqm_read_stacks("export", &x, &n, calib);
            if (!rc) {
                rc = tqm_quantize("export", &m, x, n);
                free(x);
            }
            if (rc) {
                tqm_free(&m);
                return 1;
            }
        }
    } else {
        if (tqm_load("export", &m, model, s8, calib))
            return 1;
        snprintf(source, sizeof source, "%s", strrchr(model, '/') ? strrchr(model, '/') + 1
                                                                  : model);
        if (!s8 && !m.has_f32) {
            fprintf(stderr, "tinyq export: %s is an int8 network: it cannot be exported as "
                            "float32\n", model);
            tqm_free(&m);
            return 1;
        }
    }
    int rc = 0;
    if (fx) {
        tq_status st = TQ_OK;
        if (!m.has_fx) { /* float32: rounded to fx */
            m.fx = malloc((size_t)TQ_NET_N_PARAMS * sizeof *m.fx);
            st = m.fx ? tq_net_fx_from_f32(m.fx, &m.fx_scales, m.params) : TQ_ERR_NOMEM;
        }
        char err[4400];
        if (st != TQ_OK)
            rc = tq_cli_fail("export", "rounding the network to fx", st);
        else if (!model_save_fx(out, m.fx, &m.fx_scales, m.action_repeat, err, sizeof err))
            rc = fprintf(stderr, "tinyq export: %s\n", err) > 0;
        tqm_free(&m);
        return rc;
    }
    if (target) {
        size_t need = s8 ? sizeof(tq_net_s8) : (size_t)TQ_NET_N_PARAMS * sizeof(float);
        if (need + M4_CODE_RESERVE > M4_FLASH_BUDGET) {
            fprintf(stderr,
                    "tinyq export: the %s network needs %zu bytes of flash constants: over the "
                    "cortex-m4 budget of %u bytes (700 KiB, %u kept for code)\n",
                    s8 ? "int8" : "float32", need, M4_FLASH_BUDGET, M4_CODE_RESERVE);
            rc = 1;
        }
    }
    if (!rc) {
        if (s8)
            rc = cfmt ? tqm_write_c_s8("export", out, m.s8, &m.scales, source)
                      : tqm_save_s8("export", out, m.s8, &m.scales);
        else if (m.has_fx && !cfmt) { /* an fx file's exact values, its metadata kept */
            char err[4400];
            if (!model_save(out, m.params, m.action_repeat, err, sizeof err))
                rc = fprintf(stderr, "tinyq export: %s\n", err) > 0;
        } else
            rc = cfmt ? tqm_write_c_f32("export", out, m.params, source)
                      : tqm_save_f32("export", out, m.params);
    }
    tqm_free(&m);
    return rc;
}
