/* tinyq program — `tinyq select --seed S [--stages N1,N2,...] [--keep K1,...]
 * [--incumbent FILE] [--max-steps N] MODEL...`: picks the best of many models (a run's
 * kept models, --keep-models) by validation tracks in stages, the rule of tools/models/README.md
 * ("Choosing among models every 10 episodes by validation"): stage 1 runs every candidate on
 * N1 tracks from seed S; each later stage runs the K best so far (by the mean over all the
 * tracks they ran) on the next tracks; the incumbent, if given, runs every stage. Prints
 *   stage J seeds A-B model FILE mean V total_mean V tracks T
 * for every model of every stage (in the order given), then
 *   winner FILE total_mean V tracks T
 *   incumbent FILE total_mean V tracks T
 *   paired_difference D stderr E tracks T
 *   result replaces|keeps
 * (the winner replaces the incumbent when its mean over the same tracks is higher). Every
 * model file is read once before any episode runs, so a bad file costs no evaluation time. */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cmds.h"
#include "evalrun.h"

#define CMD "select"
#define MAX_STAGES 8

static void select_usage(FILE *f)
{
    fprintf(f,
            "usage: tinyq select --seed S [--stages N1,N2,...] [--keep K1,...]\n"
            "                    [--incumbent FILE] [--max-steps N] MODEL...\n\n"
            "Chooses the best MODEL by greedy episodes on validation tracks, in stages:\n"
            "stage 1 runs every MODEL on N1 tracks from seed S; stage j > 1 runs the K(j-1)\n"
            "best so far (mean over all tracks they ran; ties: the earlier MODEL) on the next\n"
            "Nj tracks. The incumbent runs every stage; the winner replaces it when its mean\n"
            "over the same tracks is higher. Prints 'stage J seeds A-B model FILE mean V\n"
            "total_mean V tracks T' per model and stage, then 'winner', 'incumbent',\n"
            "'paired_difference D stderr E tracks T' and 'result replaces|keeps'.\n"
            "  --seed S        first validation track\n"
            "  --stages LIST   tracks per stage (default 100,200,200), at most %d stages\n"
            "  --keep LIST     candidates kept after each stage but the last (default 5,\n"
            "                  then 3 after each later stage)\n"
            "  --incumbent F   the model to beat (e.g. the published one)\n"
            "  --max-steps N   frames before truncation (default 1000, Gymnasium's)\n",
            MAX_STAGES);
}

/* "a,b,c" -> up to max values in [1, hi]; the count, or 0 after a message */
static int parse_list(const char *opt, const char *text, long *v, int max, long hi)
{
    int n = 0;
    const char *p = text;
    for (;;) {
        const char *comma = strchr(p, ',');
        size_t len = comma ? (size_t)(comma - p) : strlen(p);
        char item[32];
        if (n == max || len == 0 || len >= sizeof item) {
            fprintf(stderr, "tinyq " CMD ": invalid value for %s: '%s' (expected 1 to %d "
                            "comma-separated integers)\n", opt, text, max);
            return 0;
        }
        memcpy(item, p, len);
        item[len] = '\0';
        if (!tq_cli_parse_long(CMD, opt, item, 1, hi, &v[n]))
            return 0;
        n++;
        if (!comma)
            return n;
        p = comma + 1;
    }
}

typedef struct entry {
    const char *path;
    double *score; /* (total tracks) per track, in track order */
    long ran;      /* tracks run so far: always the first `ran` */
    double sum;
} entry;

static double mean_of(const entry *e) { return e->ran ? e->sum / (double)e->ran : 0.0; }

/* candidates (not the incumbent) by total mean, best first; ties: the earlier given */
static void rank(entry **order, int n)
{
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0; j--) {
            const double a = mean_of(order[j - 1]), b = mean_of(order[j]);
            if (b > a || (b == a && order[j] < order[j - 1])) {
                entry *t = order[j - 1];
                order[j - 1] = order[j];
                order[j] = t;
            }
        }
}

/* tracks from .. from+count-1 of e; *stage_sum: their scores' sum */
static int run_tracks(entry *e, tq_eval_agent *agent, tq_racing *env, unsigned long long seed,
                      long from, long count, double *stage_sum)
{
    if (tq_eval_agent_load(agent, CMD, e->path))
        return 1;
    const tq_eval_out none = {0};
    *stage_sum = 0;
    for (long t = from; t < from + count; t++) {
        size_t tiles;
        long steps;
        if (tq_eval_episode(agent, env, CMD, t, seed + (unsigned long long)t, &none,
                            &e->score[t], &tiles, &steps))
            return 1;
        *stage_sum += e->score[t];
    }
    e->sum += *stage_sum;
    e->ran = from + count;
    return 0;
}

int tq_cmd_select(int argc, char **argv)
{
    static const struct option opts[] = {
        {"seed", required_argument, 0, 's'},      {"stages", required_argument, 0, 'n'},
        {"keep", required_argument, 0, 'k'},      {"incumbent", required_argument, 0, 'i'},
        {"max-steps", required_argument, 0, 'x'}, {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    long stages[MAX_STAGES] = {100, 200, 200}, keep[MAX_STAGES] = {5, 3}, max_steps = 1000;
    int n_stages = 3, n_keep = 2, have_seed = 0, have_keep = 0, c;
    unsigned long long seed = 0;
    const char *incumbent = NULL;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 's':
            if (!tq_cli_parse_u64(CMD, "--seed", optarg, &seed))
                return 2;
            have_seed = 1;
            break;
        case 'n':
            if (!(n_stages = parse_list("--stages", optarg, stages, MAX_STAGES, 1000000)))
                return 2;
            break;
        case 'k':
            if (!(n_keep = parse_list("--keep", optarg, keep, MAX_STAGES, 1000000)))
                return 2;
            have_keep = 1;
            break;
        case 'i': incumbent = optarg; break;
        case 'x':
            if (!tq_cli_parse_long(CMD, "--max-steps", optarg, 1, 100000000L, &max_steps))
                return 2;
            break;
        case 'h': select_usage(stdout); return 0;
        default: select_usage(stderr); return 2;
        }
    }
    const int n_models = argc - optind;
    if (!have_seed || n_models < 1) {
        fprintf(stderr, "tinyq " CMD ": --seed S and at least one MODEL are required\n");
        select_usage(stderr);
        return 2;
    }
    if (!have_keep) { /* 5 after the first stage, 3 after each later one */
        n_keep = n_stages - 1;
        for (int j = 0; j < n_keep; j++)
            keep[j] = j == 0 ? 5 : 3;
    }
    if (n_keep != n_stages - 1) {
        fprintf(stderr, "tinyq " CMD ": --keep gives %d number(s) for %d stage(s): one for each "
                        "stage but the last (%d)\n", n_keep, n_stages, n_stages - 1);
        return 2;
    }
    for (int j = 1; j < n_keep; j++)
        if (keep[j] > keep[j - 1]) {
            fprintf(stderr, "tinyq " CMD ": --keep must not grow from one stage to the next "
                            "(%ld after %ld): a model dropped cannot come back\n", keep[j],
                    keep[j - 1]);
            return 2;
        }
    long total = 0;
    for (int j = 0; j < n_stages; j++)
        total += stages[j];
    if (seed > ~0ULL - (unsigned long long)total) {
        fprintf(stderr, "tinyq " CMD ": --seed %llu plus %ld tracks passes the last seed\n",
                seed, total);
        return 2;
    }
    const int n = n_models + (incumbent != NULL);
    entry *es = calloc((size_t)n, sizeof *es);
    entry **order = calloc((size_t)n, sizeof *order);
    double *scores = calloc((size_t)n * (size_t)total, sizeof *scores);
    tq_eval_agent agent;
    tq_racing *env = NULL;
    int rcode = 1, agent_made = 0;
    if (!es || !order || !scores) {
        tq_cli_fail(CMD, "memory", TQ_ERR_NOMEM);
        goto done;
    }
    for (int m = 0; m < n; m++) {
        es[m].path = m < n_models ? argv[optind + m] : incumbent;
        es[m].score = scores + (size_t)m * (size_t)total;
        order[m] = &es[m];
    }
    if (tq_eval_agent_new(&agent, CMD))
        goto done;
    agent_made = 1;
    for (int m = 0; m < n; m++) /* every file checked before the first episode */
        if (tq_eval_agent_load(&agent, CMD, es[m].path))
            goto done;
    if (!(env = tq_eval_env_new(CMD, max_steps, 0)))
        goto done;
    entry *inc = incumbent ? &es[n_models] : NULL;
    int alive = n_models; /* order[0 .. alive-1]: the candidates still in */
    long from = 0;
    for (int j = 0; j < n_stages; j++) {
        if (j > 0) {
            rank(order, alive);
            if (keep[j - 1] < alive)
                alive = (int)keep[j - 1];
        }
        for (int m = 0; m < n; m++) { /* in the order given: the output is stable */
            entry *e = &es[m];
            int in = e == inc;
            for (int q = 0; q < alive && !in; q++)
                in = order[q] == e;
            if (!in)
                continue;
            double sm;
            if (run_tracks(e, &agent, env, seed, from, stages[j], &sm))
                goto done;
            printf("stage %d seeds %llu-%llu model %s mean %.4f total_mean %.4f tracks %ld\n",
                   j + 1, seed + (unsigned long long)from,
                   seed + (unsigned long long)(from + stages[j] - 1), e->path,
                   sm / (double)stages[j], mean_of(e), e->ran);
            fflush(stdout);
        }
        from += stages[j];
    }
    rank(order, alive);
    const entry *w = order[0];
    printf("winner %s total_mean %.4f tracks %ld\n", w->path, mean_of(w), w->ran);
    if (inc) {
        /* track by track: the winner, in the last stage, ran every track, as the incumbent */
        TQ_ASSERT(w->ran == inc->ran);
        double d = 0, d2 = 0;
        for (long t = 0; t < w->ran; t++) {
            const double x = w->score[t] - inc->score[t];
            d += x, d2 += x * x;
        }
        const double k = (double)w->ran, md = d / k, inc_mean = mean_of(inc);
        const double var = k > 1 ? (d2 - k * md * md) / (k - 1) : 0.0;
        printf("incumbent %s total_mean %.4f tracks %ld\n", inc->path, inc_mean, inc->ran);
        printf("paired_difference %.4f stderr %.4f tracks %ld\n", md,
               sqrt(var > 0 ? var / k : 0.0), w->ran);
        printf("result %s\n", mean_of(w) > inc_mean ? "replaces" : "keeps");
    }
    rcode = fflush(stdout) != 0;
done:
    if (env)
        tq_racing_destroy(env);
    if (agent_made)
        tq_eval_agent_free(&agent);
    free(es);
    free(order);
    free(scores);
    return rcode;
}
