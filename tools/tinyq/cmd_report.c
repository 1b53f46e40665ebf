/* tinyq program — `tinyq report`: the memory map of the reference network. */
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/net.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: tinyq report\n\n"
               "Prints the memory map of the float32 reference network as 'name value' lines\n"
               "(bytes): one parameter block, gradients, Adam state, and the activations and\n"
               "scratch of the training workspace at the compile-time TQ_MAX_BATCH and of the\n"
               "batch-1 forward, then the parameter tensors (name shape offset count).\n");
}

int tq_cmd_report(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        }
        fprintf(stderr, "tinyq report: %s '%s'\n",
                argv[i][0] == '-' ? "unknown option" : "unexpected argument", argv[i]);
        usage(stderr);
        return 2;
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
    return 0;
}
