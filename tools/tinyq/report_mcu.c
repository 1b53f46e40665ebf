/* tinyq program — `tinyq report --model FILE --target cortex-m4`: the deployment report of the
 * int8 network on a Cortex-M4F. It quantizes the model, writes the firmware's model and input
 * headers into a temporary directory, builds tools/mcu/demo.c in its timing mode with
 * arm-none-eabi-gcc (-O2 -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard), runs it under
 * qemu-system-arm -M mps2-an386 -icount shift=0 and reads the CMSDK TIMER0 ticks of each layer
 * (25 MHz, one instruction per virtual ns: 40 instructions a tick, which the firmware checks
 * first on loops of known length), then prints per layer parameters, MACs, bytes and
 * instructions, totals, the flash and RAM of the firmware, each numeric variant's error against
 * float32, and last `mcu_forward_instructions V`. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "mcu_run.h"
#include "model.h"

#ifndef TQ_SOURCE_DIR
#define TQ_SOURCE_DIR "."
#endif

#define FLASH_BUDGET 716800 /* 700 KiB: model + code of the int8 demo */
#define RAM_BUDGET 40960    /* 40 KiB: data + bss + stack */

static int have_program(const char *name)
{
    char cmd[512];
    snprintf(cmd, sizeof cmd, "command -v '%s' >/dev/null 2>&1", name);
    return system(cmd) == 0;
}

/* s8 against f32 over the stacks */
static int variant_error(const tqm_model *m, const float *x, size_t n)
{
    float *ws = malloc(tq_net_infer_ws_size_f32() * sizeof *ws);
    int8_t *ws8 = malloc(tq_net_infer_ws_size_s8()), *xq = malloc(TQ_NET_IN_SIZE);
    if (!ws || !ws8 || !xq) {
        free(ws), free(ws8), free(xq);
        fprintf(stderr, "tinyq report: out of memory\n");
        return 1;
    }
    double max_err = 0.0, sum_err = 0.0, qmin = INFINITY, qmax = -INFINITY;
    size_t agree = 0;
    for (size_t i = 0; i < n; i++) {
        const float *xi = x + i * TQ_NET_IN_SIZE;
        float qf[TQ_NET_N_ACTIONS], qs[TQ_NET_N_ACTIONS];
        int32_t q8[TQ_NET_N_ACTIONS];
        tq_net_infer_f32(qf, ws, m->params, xi);
        tq_quant_input_s8(xq, xi, TQ_NET_IN_SIZE);
        tq_net_infer_s8(q8, ws8, m->s8, xq);
        tq_quant_q_f32(qs, q8, &m->scales);
        int bf = 0;
        for (int a = 0; a < TQ_NET_N_ACTIONS; a++) {
            double e = fabs((double)qs[a] - (double)qf[a]);
            max_err = e > max_err ? e : max_err;
            sum_err += e;
            qmin = (double)qf[a] < qmin ? (double)qf[a] : qmin;
            qmax = (double)qf[a] > qmax ? (double)qf[a] : qmax;
            bf = qf[a] > qf[bf] ? a : bf;
        }
        agree += bf == tq_net_greedy_s8(q8);
    }
    printf("variant f32 reference (the float32 firmware equals the host bit for bit: make "
           "mcu-check)\n");
    printf("variant s8 stacks %zu max_abs_q_error %.6g mean_abs_q_error %.6g f32_q_range %.6g "
           "greedy_agreement %zu/%zu %.2f%%\n",
           n, max_err, sum_err / (double)(n * TQ_NET_N_ACTIONS), qmax - qmin, agree, n,
           100.0 * (double)agree / (double)n);
    printf("variant fx not in this build\n");
    free(ws), free(ws8), free(xq);
    return 0;
}

typedef struct layer_info {
    const char *name;
    long params, macs, weight_bytes, const_bytes, in_bytes, out_bytes, scratch_bytes;
} layer_info;

int tq_report_train(const float *params, const float *x, size_t n, const char *stacks_path,
                    const char *traj, int batch, const char *src, const char *dir);
int tq_report_mcu(const char *model, const char *calib, const char *input, const char *src,
                  const char *traj, int train_batch);
int tq_report_mcu(const char *model, const char *calib, const char *input, const char *src,
                  const char *traj, int train_batch)
{
    static const char *const tools[3] = {"arm-none-eabi-gcc", "arm-none-eabi-size",
                                         "qemu-system-arm"};
    static const char *const pkgs[3] = {"gcc-arm-none-eabi libnewlib-arm-none-eabi",
                                        "binutils-arm-none-eabi", "qemu-system-arm"};
    if (!src)
        src = TQ_SOURCE_DIR;
    for (int i = 0; i < 3; i++)
        if (!have_program(tools[i])) {
            fprintf(stderr, "tinyq report: %s not found: the cortex-m4 report builds and runs "
                            "the firmware (Debian: %s; tools/install-deps.sh firmware)\n",
                    tools[i], pkgs[i]);
            return 1;
        }
    char path[4096];
    snprintf(path, sizeof path, "%s/tools/mcu/demo.c", src);
    struct stat sb;
    if (stat(path, &sb) != 0) {
        fprintf(stderr, "tinyq report: %s not found: give the tinyq source tree with --source "
                        "DIR\n", path);
        return 1;
    }
    tqm_model m;
    if (tqm_load("report", &m, model, 1, calib))
        return 1;
    if (!m.has_f32) {
        fprintf(stderr, "tinyq report: %s is an int8 network: the report compares with float32, "
                        "give the float32 model and --calib\n", model);
        tqm_free(&m);
        return 1;
    }
    float *x = NULL;
    size_t n = 0;
    int rc = tqm_read_stacks("report", &x, &n, input ? input : calib);
    char dir[] = "/tmp/tinyq_report_XXXXXX";
    int have_dir = 0;
    if (!rc) {
        have_dir = mkdtemp(dir) != NULL;
        if (!have_dir) {
            fprintf(stderr, "tinyq report: cannot create a temporary directory\n");
            rc = 1;
        }
    }
    char mh[4200], oh[4200], elf[4200], out[4200], cmd[4400];
    snprintf(mh, sizeof mh, "%s/model_s8.h", dir);
    snprintf(oh, sizeof oh, "%s/obs.h", dir);
    snprintf(elf, sizeof elf, "%s/report-m4.elf", dir);
    snprintf(out, sizeof out, "%s/report.out", dir);
    if (!rc)
        rc = tqm_write_c_s8("report", mh, m.s8, &m.scales, model);
    if (!rc)
        rc = tqm_write_c_stacks("report", oh, x, 1);
    if (!rc) {
        static const char *const srcs[] = {"tools/mcu/demo.c", "tools/mcu/startup.c",
                                           "tools/mcu/semihost.c", "src/nn/*_s8.c", NULL};
        rc = tqm_mcu_build("firmware", src, dir, "-DTQ_MCU_S8 -DTQ_MCU_REPORT", srcs, 1024, elf);
    }
    if (!rc)
        rc = tqm_mcu_run("firmware", elf, out);
    long ticks[4] = {0}, reps[4] = {0}, fwd = -1, stack = -1;
    int calib_ok = 1, ncal = 0;
    char calib_text[256] = "";
    tqm_elf_sizes sz = {-1, -1, -1, -1, 0, 0};
    if (!rc) {
        FILE *f = fopen(out, "r");
        char line[256];
        while (f && fgets(line, sizeof line, f)) {
            long a, b, c;
            if (tqm_mcu_calib_line(line, &ncal, &calib_ok, calib_text, sizeof calib_text))
                continue;
            if (sscanf(line, "layer %ld ticks %ld reps %ld", &a, &b, &c) == 3 && a >= 0 &&
                a < 4) {
                ticks[a] = b;
                reps[a] = c;
            } else if (sscanf(line, "forward 1 ticks %ld", &a) == 1)
                fwd = a;
            else if (sscanf(line, "stack_used %ld", &a) == 1)
                stack = a;
        }
        if (f)
            fclose(f);
        tqm_mcu_sizes(elf, &sz);
        if (ncal != 3 || !calib_ok || fwd < 0 || reps[3] == 0 || sz.text < 0) {
            fprintf(stderr, "tinyq report: the firmware's timing output is incomplete or the "
                            "timer is not 40 instructions a tick (%s); see %s\n",
                    calib_text, out);
            rc = 1;
        }
    }
    long text = sz.text, data = sz.data, bss = sz.bss, stk = sz.stack, obs = sz.obs;
    if (!rc) {
        /* the Cortex-M4 build takes the DSP path: 2 patches of 256 taps as int16 */
        const long m4_scratch = TQ_CONV_S8_COLS * 2 * 256;
        const layer_info L[4] = {
            {"conv1", 16 * 256 + 16, 16L * 400 * 256, 4096, 4096 + 16 * 16, 28224, 6400,
             m4_scratch},
            /* h2 is int16 (2592 x 2 bytes, over the input) */
            {"conv2", 32 * 256 + 32, 32L * 81 * 256, 8192, 8192 + 32 * 16, 6400, 5184,
             m4_scratch},
            {"fc1", 256L * 2592 + 256, 256L * 2592, 256L * 2592, 256L * 2592 + 256 * 16, 5184,
             512, 0},
            {"fc2", 5 * 256 + 5, 5 * 256, 5 * 256 * 2, 5 * 256 * 2 + 5 * 8, 512, 20, 0},
        };
        printf("target cortex-m4 qemu mps2-an386 -icount shift=0, CMSDK TIMER0 25 MHz = 40 "
               "instructions per tick (checked: %s), -O2 -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 "
               "-mfloat-abi=hard\n", calib_text);
        long tp = 0, tm = 0, tw = 0, tc = 0;
        double ti = 0.0;
        for (int l = 0; l < 4; l++) {
            double insn = 40.0 * (double)ticks[l] / (double)reps[l];
            printf("layer %s params %ld macs %ld weight_bytes %ld const_bytes %ld in_bytes %ld "
                   "out_bytes %ld scratch_bytes %ld instructions %.0f insn_per_mac %.3f\n",
                   L[l].name, L[l].params, L[l].macs, L[l].weight_bytes, L[l].const_bytes,
                   L[l].in_bytes, L[l].out_bytes, L[l].scratch_bytes, insn,
                   insn / (double)L[l].macs);
            tp += L[l].params, tm += L[l].macs, tw += L[l].weight_bytes,
                tc += L[l].const_bytes, ti += insn;
        }
        printf("total params %ld macs %ld weight_bytes %ld const_bytes %ld workspace_bytes %d "
               "input_bytes %d layer_instructions %.0f insn_per_mac %.3f\n",
               tp, tm, tw, tc, TQ_NET_S8_WS_MAX, TQ_NET_IN_SIZE, ti, ti / (double)tm);
        long flash = text + (data > 0 ? data : 0), ram = (data > 0 ? data : 0) + bss + stk;
        printf("firmware flash_bytes %ld (budget %d; the %ld bytes of .obs test input excluded) "
               "ram_bytes %ld (budget %d: data %ld + bss %ld + stack %ld, %ld of it used)\n",
               flash, FLASH_BUDGET, obs, ram, RAM_BUDGET, data > 0 ? data : 0, bss, stk, stack);
        rc = variant_error(&m, x, n);
        if (!rc && train_batch > 0)
            rc = tq_report_train(m.params, x, n, input ? input : calib, traj, train_batch, src,
                                 dir);
        printf("mcu_forward_instructions %ld\n", 40 * fwd);
        if (!rc && (flash > FLASH_BUDGET || ram > RAM_BUDGET)) {
            fprintf(stderr, "tinyq report: the int8 firmware is over the cortex-m4 budget "
                            "(flash %ld of %d, RAM %ld of %d bytes)\n",
                    flash, FLASH_BUDGET, ram, RAM_BUDGET);
            rc = 1;
        }
    }
    if (have_dir) {
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
        if (system(cmd) != 0)
            fprintf(stderr, "tinyq report: could not remove %s\n", dir);
    }
    free(x);
    tqm_free(&m);
    return rc;
}
