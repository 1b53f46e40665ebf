/* Install check: a user program built only from the installed headers, libtinyq.a and the
 * pkg-config file (make check-install). Initialises the reference network and runs one
 * batch-1 forward pass. */
#include <stdio.h>

#include <tinyq/tinyq.h>

static float params[TQ_NET_N_PARAMS];
static float x[TQ_NET_IN_SIZE];

int main(void)
{
    tq_rng rng;
    tq_rng_seed(&rng, 1, 0);
    tq_net_init_f32(params, &rng);
    static float ws[1 << 16];
    if (tq_net_infer_ws_size_f32() > sizeof ws / sizeof ws[0]) {
        fprintf(stderr, "batch-1 workspace larger than expected\n");
        return 1;
    }
    for (size_t i = 0; i < TQ_NET_IN_SIZE; i++)
        x[i] = (float)(i % 255) / 255.0f;
    float q[TQ_NET_N_ACTIONS];
    tq_status st = tq_net_infer_f32(q, ws, params, x);
    if (st != TQ_OK) {
        fprintf(stderr, "tq_net_infer_f32: %s\n", tq_status_str(st));
        return 1;
    }
    printf("installed tinyq: q = %g %g %g %g %g\n", (double)q[0], (double)q[1], (double)q[2],
           (double)q[3], (double)q[4]);
    return 0;
}
