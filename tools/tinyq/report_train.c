/* tinyq program — the training part of `tinyq report --target cortex-m4`: the bytes of the
 * fx training state and the instructions of one fx DQN learn step of the paper's network on
 * the Cortex-M4, measured as for inference: tools/mcu/train.c built in its timing mode
 * (TQ_MCU_REPORT) with arm-none-eabi-gcc and run under qemu-system-arm -M mps2-an386
 * -icount shift=0, the CMSDK TIMER0 (40 instructions a tick, checked on known loops) around
 * one whole tq_net_learn_fx and then around each of its phases. */
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "learn_data.h"
#include "mcu_run.h"
#include "model.h"
#include "tinyq/replay.h"

/* at most this many transitions go into the image (flash: 4 MiB with the 1.3 MB model) */
#define REPORT_MAX_TRANSITIONS 64

int tq_report_train(const float *params, const float *x, size_t n, const char *stacks_path,
                    const char *traj, int batch, const char *src, const char *dir);

int tq_report_train(const float *params, const float *x, size_t n, const char *stacks_path,
                    const char *traj, int batch, const char *src, const char *dir)
{
    tql_data d;
    if (!traj && n < 2) {
        printf("train not measured: %s holds 1 observation stack and a transition needs 2\n",
               stacks_path);
        return 0;
    }
    if (!traj && n > REPORT_MAX_TRANSITIONS + 1)
        n = REPORT_MAX_TRANSITIONS + 1;
    if (tql_prepare("report", &d, params, x, n, stacks_path, traj))
        return 1;
    if (d.n > REPORT_MAX_TRANSITIONS)
        d.n = REPORT_MAX_TRANSITIONS;
    char oh[4200], dh[4200], elf[4200], out[4200];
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
        static const char *const srcs[] = {
            "tools/mcu/train.c", "tools/mcu/learn.c",  "tools/mcu/startup.c",
            "tools/mcu/semihost.c", "src/nn/rng.c", "src/nn/status.c",
            "src/nn/conv_shape.c", "src/nn/*_fx.c", NULL};
        rc = tqm_mcu_build("training firmware", src, dir, "-DTQ_MCU_REPORT", srcs, 16384, elf);
    }
    if (!rc)
        rc = tqm_mcu_run("training firmware", elf, out);
    static const char *const phases[7] = {"target_forward", "td_target", "forward", "loss",
                                          "backward",       "clip",      "adam"};
    long ph[7], learn = -1, stack = -1;
    for (int i = 0; i < 7; i++)
        ph[i] = -1;
    int ncal = 0, calib_ok = 1;
    char calib_text[256] = "";
    tqm_elf_sizes sz = {-1, -1, -1, -1, 0, 0};
    if (!rc) {
        FILE *f = fopen(out, "r");
        char line[256], name[32];
        while (f && fgets(line, sizeof line, f)) {
            long a;
            if (tqm_mcu_calib_line(line, &ncal, &calib_ok, calib_text, sizeof calib_text))
                continue;
            if (sscanf(line, "learn ticks %ld", &a) == 1)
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
        tqm_mcu_sizes(elf, &sz);
        int complete = ncal == 3 && calib_ok && learn >= 0 && sz.text >= 0;
        for (int i = 0; i < 7; i++)
            complete &= ph[i] >= 0;
        if (!complete) {
            fprintf(stderr, "tinyq report: the training firmware's timing output is incomplete "
                            "or the timer is not 40 instructions a tick (%s); see %s\n",
                    calib_text, out);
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
               sz.text, sz.obs, sz.bss, sz.psram, 16384, stack);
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
