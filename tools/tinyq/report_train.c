/* tinyq program — the training part of `tinyq report --target cortex-m4`: the bytes of the
 * fx training state and the instructions of one fx DQN learn step of the paper's network on
 * the Cortex-M4, measured as for inference: tools/mcu/train.c built in its timing mode
 * (TQ_MCU_REPORT) with arm-none-eabi-gcc and run under qemu-system-arm -M mps2-an386
 * -icount shift=0, the CMSDK TIMER0 (40 instructions a tick, checked on known loops) around
 * one whole tq_net_learn_fx and then around each of its phases. */
#include <glob.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "learn_data.h"
#include "model.h"
#include "tinyq/replay.h"

/* at most this many transitions go into the image (flash: 4 MiB with the 1.3 MB model) */
#define REPORT_MAX_TRANSITIONS 64

int tq_report_train(const float *params, const float *x, size_t n, const char *stacks_path,
                    const char *traj, int batch, const char *src, const char *dir);

/* appends ' PATH' for each match of src/pattern */
static size_t add_glob(char *cmd, size_t len, size_t cap, const char *src, const char *pattern)
{
    glob_t gl;
    char pat[4200];
    snprintf(pat, sizeof pat, "%s/%s", src, pattern);
    if (glob(pat, 0, NULL, &gl) == 0) {
        for (size_t i = 0; i < gl.gl_pathc && len + 4200 < cap; i++)
            len += (size_t)snprintf(cmd + len, cap - len, " '%s'", gl.gl_pathv[i]);
        globfree(&gl);
    }
    return len;
}

int tq_report_train(const float *params, const float *x, size_t n, const char *stacks_path,
                    const char *traj, int batch, const char *src, const char *dir)
{
    tql_data d;
    if (!traj && n > REPORT_MAX_TRANSITIONS + 1)
        n = REPORT_MAX_TRANSITIONS + 1;
    if (tql_prepare("report", &d, params, x, n, stacks_path, traj))
        return 1;
    if (d.n > REPORT_MAX_TRANSITIONS)
        d.n = REPORT_MAX_TRANSITIONS;
    char oh[4200], dh[4200], elf[4200], out[4200], cmd[32768];
    snprintf(oh, sizeof oh, "%s/train_obs.h", dir);
    snprintf(dh, sizeof dh, "%s/train_data.h", dir);
    snprintf(elf, sizeof elf, "%s/train-report-m4.elf", dir);
    snprintf(out, sizeof out, "%s/train-report.out", dir);
    tq_mcu_learn_setup su = {1, batch, 1, 1};
    int rc = tqm_write_c_stacks("report", oh, x, (size_t)d.n + 1);
    if (!rc)
        rc = tql_write_header("report", dh, &d, &su, stacks_path);
    int synthetic = d.synthetic, nt = d.n;
    tql_free(&d);
    if (!rc) {
        size_t len = (size_t)snprintf(
            cmd, sizeof cmd,
            "arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard "
            "-std=c11 -O2 -ffp-contract=off -ffunction-sections -fdata-sections -I'%s/include' "
            "-I'%s/tools/mcu' -I'%s' -DTQ_USER_CONFIG='\"mcu_config.h\"' -DTQ_MCU_REPORT "
            "'%s/tools/mcu/train.c' '%s/tools/mcu/learn.c' '%s/tools/mcu/startup.c' "
            "'%s/tools/mcu/semihost.c' '%s/src/nn/rng.c' '%s/src/nn/status.c' '%s/src/nn/conv_shape.c'",
            src, src, dir, src, src, src, src, src, src, src);
        len = add_glob(cmd, len, sizeof cmd, src, "src/nn/*_fx.c");
        snprintf(cmd + len, sizeof cmd - len,
                 " -nostartfiles --specs=nosys.specs -Wl,--gc-sections -T "
                 "'%s/tools/mcu/mps2-an386.ld' -Wl,--defsym=TQ_MCU_STACK=16384 -o '%s'",
                 src, elf);
        if (system(cmd) != 0) {
            fprintf(stderr, "tinyq report: building the training firmware failed: %s\n", cmd);
            rc = 1;
        }
    }
    if (!rc) {
        snprintf(cmd, sizeof cmd,
                 "timeout 600 qemu-system-arm -M mps2-an386 -display none -monitor none "
                 "-serial none -chardev stdio,id=sh0 -semihosting-config "
                 "enable=on,target=native,chardev=sh0 -icount shift=0 -kernel '%s' > '%s'",
                 elf, out);
        if (system(cmd) != 0) {
            fprintf(stderr, "tinyq report: the training firmware failed under QEMU: %s\n", cmd);
            rc = 1;
        }
    }
    static const char *const phases[7] = {"target_forward", "td_target", "forward", "loss",
                                          "backward",       "clip",      "adam"};
    long ph[7], learn = -1, stack = -1, bss = -1, psram = -1, text = -1, obs = 0;
    for (int i = 0; i < 7; i++)
        ph[i] = -1;
    int ncal = 0, calib_ok = 1;
    if (!rc) {
        FILE *f = fopen(out, "r");
        char line[256], name[32];
        while (f && fgets(line, sizeof line, f)) {
            long a, b;
            if (sscanf(line, "calib %ld ticks %ld", &a, &b) == 2) {
                calib_ok &= a == 40 * b;
                ncal++;
            } else if (sscanf(line, "learn ticks %ld", &a) == 1)
                learn = a;
            else if (sscanf(line, "phase %31s ticks %ld", name, &a) == 2) {
                for (int i = 0; i < 7; i++)
                    if (!strcmp(name, phases[i]))
                        ph[i] = a;
            } else if (sscanf(line, "stack_used %ld", &a) == 1)
                stack = a;
        }
        if (f)
            fclose(f);
        snprintf(cmd, sizeof cmd, "arm-none-eabi-size -A '%s'", elf);
        FILE *p = popen(cmd, "r");
        while (p && fgets(line, sizeof line, p)) {
            long sz;
            if (sscanf(line, "%31s %ld", name, &sz) != 2)
                continue;
            if (!strcmp(name, ".text"))
                text = sz;
            else if (!strcmp(name, ".bss"))
                bss = sz;
            else if (!strcmp(name, ".psram"))
                psram = sz;
            else if (!strcmp(name, ".obs"))
                obs = sz;
        }
        if (p)
            pclose(p);
        int complete = ncal == 3 && calib_ok && learn >= 0 && text >= 0;
        for (int i = 0; i < 7; i++)
            complete &= ph[i] >= 0;
        if (!complete) {
            fprintf(stderr, "tinyq report: the training firmware's timing output is incomplete "
                            "or the timer is not 40 instructions a tick; see %s\n", out);
            rc = 1;
        }
    }
    if (!rc) {
        const long np = TQ_NET_N_PARAMS;
        const long stacks_bytes = 2L * TQ_MAX_BATCH * TQ_NET_IN_SIZE * 2;
        const long ws = (long)tq_net_train_ws_size_fx();
        printf("train numeric fx network paper (all %ld parameters trained) batch %d "
               "transitions %d (%s)\n",
               np, batch, nt,
               synthetic ? "synthetic: the stacks in sequence, action t mod 5, reward 0; give "
                           "--trajectory CSV for recorded ones"
                         : "recorded: --input stacks and --trajectory");
        printf("train_state params_bytes %ld target_bytes %ld grads_bytes %ld adam_m_bytes %ld "
               "adam_r_bytes %ld workspace_bytes %ld batch_stacks_bytes %ld (s and s' int16 at "
               "batch %d) total_bytes %ld\n",
               2 * np, 2 * np, 2 * np, 4 * np, 4 * np, ws, stacks_bytes, TQ_MAX_BATCH,
               14 * np + ws + stacks_bytes);
        printf("train_replay bytes_per_transition %d (the agent's replay entry: 84x84 frame, "
               "reward, action, done, distance) firmware_table_bytes_per_transition %d (action, "
               "reward, done, 4 frame indices; frames %d bytes each, shared between stacks)\n",
               TQ_REPLAY_BYTES_PER_ENTRY, 1 + 2 + 1 + 8, TQ_MCU_FRAME);
        printf("train_firmware flash_bytes %ld (.obs frames %ld more) sram_bytes %ld (bss, of "
               "4 MiB at 0x20000000) psram_bytes %ld (of 16 MiB at 0x21000000) stack %d, %ld "
               "used\n",
               text, obs, bss, psram, 16384, stack);
        long sum = 0;
        for (int i = 0; i < 7; i++) {
            printf("train_phase %s instructions %ld\n", phases[i], 40 * ph[i]);
            sum += 40 * ph[i];
        }
        printf("train_phases_sum_instructions %ld\n", sum);
        printf("mcu_learn_step_instructions %ld\n", 40 * learn);
    }
    return rc;
}
