/* tinyq program — `tinyq report`: the memory map of the reference network. */
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/dqn.h"
#include "tinyq/net.h"
#include "tinyq/replay.h"

int tq_report_mcu(const char *model, const char *calib, const char *input, const char *src,
                  const char *traj, int train_batch);

static void usage(FILE *f)
{
    fprintf(f, "usage: tinyq report [--replay-capacity N]\n"
               "       tinyq report --model FILE --target cortex-m4 --calib STACKS [--input STACKS]\n"
               "                    [--trajectory CSV] [--train-batch B] [--source DIR]\n\n"
               "Prints the memory map of the float32 reference network as 'name value' lines\n"
               "(bytes): one parameter block, gradients, Adam state, and the activations and\n"
               "scratch of the training workspace at the compile-time TQ_MAX_BATCH and of the\n"
               "batch-1 forward, then the parameter tensors (name shape offset count), then the\n"
               "DQN agent of tq_dqn_default_config() (batch 32) with a replay of N entries\n"
               "(default 100,000, the paper's): replay bytes per entry and in all, the rest of\n"
               "the agent (networks, Adam, workspaces, minibatch) and the total.\n\n"
               "With --model: the deployment report of the int8 network on a Cortex-M4F. The\n"
               "float32 FILE is quantized (activation ranges from --calib STACKS, observation\n"
               "stacks of tinyq rollout --stacks), the firmware tools/mcu/demo.c is built with\n"
               "arm-none-eabi-gcc and run under qemu-system-arm -M mps2-an386 -icount shift=0;\n"
               "the CMSDK TIMER0 (25 MHz: 40 instructions a tick, checked on known loops) times\n"
               "every layer. Prints per layer params, MACs, weight and constant bytes, input,\n"
               "output and scratch bytes, instructions; totals; the firmware's flash and RAM; the\n"
               "error of each numeric variant against float32 on --input STACKS (default the\n"
               "calibration stacks); then training in fixed point: the bytes of the fx training\n"
               "state (parameters, target, gradients, Adam m and r, workspace, the batch's stacks,\n"
               "replay per transition) and the instructions of one fx DQN learn step of the\n"
               "paper's network (tools/mcu/train.c, timed the same way: whole, then per phase:\n"
               "target forward, TD target, forward, loss, backward, clip, Adam) on the --input\n"
               "stacks as transitions, last 'mcu_learn_step_instructions V'; finally\n"
               "'mcu_forward_instructions V' (one whole int8 forward).\n"
               "  --trajectory CSV  the tinyq rollout CSV of the --input stacks (actions,\n"
               "                    rewards, done); without it the stacks in sequence with\n"
               "                    action t mod 5 and reward 0\n"
               "  --train-batch B   batch of the timed learn step, 0..32 (default 32, the\n"
               "                    paper's; 0 leaves the training part out)\n"
               "  --source DIR      the tinyq source tree (default: where this program was built)\n");
}

int tq_cmd_report(int argc, char **argv)
{
    tq_dqn_config dc = tq_dqn_default_config();
    const char *model = NULL, *target = NULL, *calib = NULL, *input = NULL, *src = NULL,
               *traj = NULL;
    long train_batch = 32;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        }
        if (strcmp(argv[i], "--replay-capacity") == 0 && i + 1 < argc) {
            long cap;
            if (!tq_cli_parse_long("report", "--replay-capacity", argv[++i],
                                   TQ_REPLAY_MIN_CAPACITY, 2147483647L, &cap))
                return 2;
            dc.replay_capacity = (uint32_t)cap;
            continue;
        }
        if (strcmp(argv[i], "--train-batch") == 0 && i + 1 < argc) {
            if (!tq_cli_parse_long("report", "--train-batch", argv[++i], 0, TQ_MAX_BATCH,
                                   &train_batch))
                return 2;
            continue;
        }
        const char **dst = !strcmp(argv[i], "--model")    ? &model
                           : !strcmp(argv[i], "--target") ? &target
                           : !strcmp(argv[i], "--calib")  ? &calib
                           : !strcmp(argv[i], "--input")  ? &input
                           : !strcmp(argv[i], "--source") ? &src
                           : !strcmp(argv[i], "--trajectory") ? &traj
                                                          : NULL;
        if (dst && i + 1 < argc) {
            *dst = argv[++i];
            continue;
        }
        fprintf(stderr, "tinyq report: %s '%s'\n",
                argv[i][0] == '-' ? "unknown option" : "unexpected argument", argv[i]);
        usage(stderr);
        return 2;
    }
    if (model || target || calib || input || src || traj) {
        if (!model || !target) {
            fprintf(stderr, "tinyq report: the deployment report needs --model FILE and "
                            "--target cortex-m4\n");
            return 2;
        }
        if (strcmp(target, "cortex-m4") != 0) {
            fprintf(stderr, "tinyq report: unknown --target '%s' (known: cortex-m4)\n", target);
            return 2;
        }
        return tq_report_mcu(model, calib, input, src, traj, (int)train_batch);
    }
    tq_net_mem_map m;
    tq_net_mem_map_get(&m);
    int b = m.max_batch;
    printf("network_params %d\n", TQ_NET_N_PARAMS);
    printf("max_batch %d\n", b);
    printf("params_bytes %zu\n", m.params);
    printf("grads_bytes %zu\n", m.grads);
    printf("adam_bytes %zu\n", m.adam);
    printf("activations_bytes_batch%d %zu\n", b, m.activations);
    printf("scratch_bytes_batch%d %zu\n", b, m.scratch);
    printf("activations_bytes_batch1 %zu\n", m.infer_activations);
    printf("scratch_bytes_batch1 %zu\n", m.infer_scratch);
    /* an agent: online + target parameters, gradients, Adam, training workspace */
    printf("train_total_bytes %zu\n",
           2 * m.params + m.grads + m.adam + m.activations + m.scratch);
    printf("infer_total_bytes %zu\n", m.params + m.infer_activations + m.infer_scratch);
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt);
    for (size_t i = 0; i < nt; i++) {
        char shape[64] = "";
        size_t len = 0;
        for (int d = 0; d < t[i].ndim; d++)
            len += (size_t)snprintf(shape + len, sizeof shape - len, d ? "x%d" : "%d",
                                    (int)t[i].shape[d]);
        printf("tensor %s %s %zu %zu\n", t[i].name, shape, t[i].offset, t[i].count);
    }
    /* the agent (dqn.h): replay + networks, Adam, two training workspaces, the batch-1
     * workspace, the minibatch and the frame stack, in one block */
    size_t total = tq_dqn_mem_size(&dc), replay = tq_replay_mem_size(dc.replay_capacity);
    printf("agent_replay_bytes_per_entry %d\n", TQ_REPLAY_BYTES_PER_ENTRY);
    printf("agent_replay_capacity %u\n", (unsigned)dc.replay_capacity);
    printf("agent_replay_bytes %zu\n", replay);
    printf("agent_batch %d\n", dc.batch);
    printf("agent_workspace_bytes %zu\n", total - replay);
    printf("agent_total_bytes %zu\n", total);
    return 0;
}
