/* tinyq program — `tinyq track --seed S`: prints Gymnasium's CarRacing track for a seed. */
#include <errno.h>
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "tinyq/sim/track.h"

static void track_usage(FILE *f)
{
    fprintf(f, "usage: tinyq track --seed S [--kerbs]\n\n"
               "Prints the CarRacing-v3 track of reset(seed=S) as CSV index,alpha,beta,x,y\n"
               "(floats %%.17g, equal to Gymnasium's env.unwrapped.track).\n"
               "  --seed S   track seed (non-negative integer), required\n"
               "  --kerbs    add a column kerb (0/1, the red-white border flag)\n");
}

int tq_cmd_track(int argc, char **argv)
{
    static const struct option opts[] = {
        {"seed", required_argument, 0, 's'},
        {"kerbs", no_argument, 0, 'k'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    unsigned long long seed = 0;
    int have_seed = 0, kerbs = 0, c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 's':
            if (!tq_cli_parse_u64("track", "--seed", optarg, &seed))
                return 2;
            have_seed = 1;
            break;
        case 'k':
            kerbs = 1;
            break;
        case 'h':
            track_usage(stdout);
            return 0;
        default:
            track_usage(stderr);
            return 2;
        }
    }
    if (!tq_cli_args_done("track", argc, argv, optind, have_seed ? NULL : "--seed S")) {
        track_usage(stderr);
        return 2;
    }
    tq_track *t = malloc(sizeof *t);
    if (!t)
        return tq_cli_fail("track", "allocating the track", TQ_ERR_NOMEM);
    tq_status st = tq_track_generate_seed(t, seed);
    if (st != TQ_OK) {
        free(t);
        return tq_cli_fail("track", "generating the track", st);
    }
    printf(kerbs ? "index,alpha,beta,x,y,kerb\n" : "index,alpha,beta,x,y\n");
    for (size_t i = 0; i < t->n; i++) {
        const tq_track_point *p = &t->pts[i];
        printf("%zu,%.17g,%.17g,%.17g,%.17g", i, p->alpha, p->beta, p->x, p->y);
        if (kerbs)
            printf(",%d", t->kerb[i]);
        printf("\n");
    }
    free(t);
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "tinyq track: writing to stdout: %s\n", strerror(errno));
        return 1;
    }
    return 0;
}
