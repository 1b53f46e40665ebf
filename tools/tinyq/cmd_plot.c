/* tinyq program — `tinyq plot DIR [--out DIR2]`: the pictures of a training run, drawn with
 * PLplot (its memcairo device: cairo renders into our RGB buffer, text through pango), written
 * as PNG through sim/image.h (temp file + rename):
 *   score.png    return per episode and its 50-episode moving average (paper Fig. 7)
 *   loss.png     mean TD loss per episode (Fig. 8)
 *   filters.png  the 16 first-layer filters, 4 input frames each (Fig. 9)
 * Everything is read and checked before anything is drawn or written. */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <plplot.h>

#include "cli.h"
#include "cmds.h"
#include "fileio.h"
#include "model_file.h"
#include "plot_data.h"
#include "tinyq/net.h"
#include "tinyq/sim/image.h"

#define AVG_WINDOW 50
#define PL_DEVICE "memcairo"

static void plot_usage(FILE *f)
{
    fprintf(f, "usage: tinyq plot DIR [--out DIR2]\n\n"
               "Draws the pictures of a `tinyq train` run from DIR/log.csv and\n"
               "DIR/model.safetensors (PNG, PLplot):\n"
               "  score.png    score (return) per episode and its %d-episode moving average\n"
               "  loss.png     mean TD loss per episode\n"
               "  filters.png  the 16 first-layer filters (conv1.weight), one 8x8 image per\n"
               "               input frame (rows: oldest frame t-3 at the top)\n"
               "  --out DIR2   write the pictures into DIR2 (created if missing; default DIR)\n",
            AVG_WINDOW);
}

static int plot_fail(const char *msg)
{
    fprintf(stderr, "tinyq plot: %s\n", msg);
    return 1;
}

/* ---- PLplot helpers ------------------------------------------------------------------- */

/* cmap0 entries used below */
enum { COL_BG = 0, COL_FG = 1, COL_RAW = 2, COL_AVG = 3, COL_LOSS = 4, COL_NOTE = 5 };

static int pl_device_available(void)
{
    const char *menus[64], *names[64];
    const char **pm = menus, **pn = names;
    int n = 64; /* in: room; out: devices listed */
    plgDevs(&pm, &pn, &n);
    for (int i = 0; i < n; i++)
        if (strcmp(names[i], PL_DEVICE) == 0)
            return 1;
    return 0;
}

/* Starts a picture of w x h pixels drawn into rgb (white). */
static void pl_begin(uint8_t *rgb, int w, int h)
{
    memset(rgb, 255, (size_t)w * (size_t)h * 3);
    plsdev(PL_DEVICE);
    plsmem(w, h, rgb);
    plscol0(COL_BG, 255, 255, 255);
    plscol0(COL_FG, 0, 0, 0);
    plscol0(COL_RAW, 170, 170, 170);
    plscol0(COL_AVG, 31, 119, 180);
    plscol0(COL_LOSS, 214, 39, 40);
    plscol0(COL_NOTE, 90, 90, 90);
    plinit();
    pladv(0);
    plschr(0.0, 0.9);
    plcol0(COL_FG);
}

/* data range [lo, hi] of the finite values, widened by 5 % (or by 1 when flat) */
static void pad_range(double *lo, double *hi)
{
    if (*hi - *lo <= 1e-12 * (fabs(*lo) + fabs(*hi)) || *hi - *lo <= 0.0) {
        *lo -= 1.0;
        *hi += 1.0;
    } else {
        double m = 0.05 * (*hi - *lo);
        *lo -= m;
        *hi += m;
    }
}

/* Axes for episodes 1..n and values [ylo, yhi] in the standard viewport. */
static void pl_axes(size_t n, double ylo, double yhi, const char *ylabel, const char *title)
{
    double xlo = n > 1 ? 1.0 : 0.0, xhi = n > 1 ? (double)n : 2.0;
    plvpor(0.11, 0.97, 0.13, 0.91);
    plwind(xlo, xhi, ylo, yhi);
    plcol0(COL_FG);
    plwidth(1.0);
    plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 0);
    pllab("episode", ylabel, title);
}

/* A line through the points (x[i], y[i]) with colour and width. A single point is drawn as
 * a symbol (a line needs two). */
static void pl_curve(const PLFLT *x, const PLFLT *y, size_t n, int col, double width)
{
    plcol0(col);
    plwidth(width);
    if (n == 1)
        plpoin(1, x, y, 17);
    else if (n > 1)
        plline((PLINT)n, x, y);
}

/* Legend in the top-left corner: colours col[k], texts text[k]. */
static void pl_legend(int nl, const PLINT *col, const char *const *text)
{
    PLINT opt[4], tcol[4], style[4], zero[4];
    PLFLT widths[4], scales[4];
    for (int k = 0; k < nl; k++) {
        opt[k] = PL_LEGEND_LINE;
        tcol[k] = COL_FG;
        style[k] = 1;
        zero[k] = 0;
        widths[k] = 3.0;
        scales[k] = 1.0;
    }
    PLFLT lw, lh;
    plwidth(1.0);
    pllegend(&lw, &lh, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
             PL_POSITION_TOP | PL_POSITION_LEFT | PL_POSITION_INSIDE, 0.02, 0.02, 0.08, COL_BG,
             COL_FG, 1, 0, 0, nl, opt, 1.0, 1.0, 2.0, 0.0, tcol, (const char **)text, NULL,
             NULL, scales, widths, col, style, widths, NULL, NULL, zero, NULL);
}

/* ---- the three pictures --------------------------------------------------------------- */

static int draw_score(uint8_t *rgb, const tq_runlog_row *rows, size_t n)
{
    PLFLT *x = malloc(n * sizeof *x), *y = malloc(n * sizeof *y), *avg = malloc(n * sizeof *avg);
    if (!x || !y || !avg) {
        free(x), free(y), free(avg);
        return 0;
    }
    double lo = rows[0].ret, hi = rows[0].ret;
    for (size_t i = 0; i < n; i++) {
        x[i] = (double)rows[i].episode;
        y[i] = rows[i].ret;
        lo = fmin(lo, y[i]);
        hi = fmax(hi, y[i]);
    }
    tq_moving_average(avg, y, n, AVG_WINDOW);
    pad_range(&lo, &hi);
    pl_begin(rgb, TQ_PLOT_W, TQ_PLOT_H);
    pl_axes(n, lo, hi, "score (return)", "Score per episode");
    pl_curve(x, y, n, COL_RAW, 1.0);
    pl_curve(x, avg, n, COL_AVG, 3.0);
    char label[64];
    snprintf(label, sizeof label, "%d-episode average", AVG_WINDOW);
    const char *text[2] = {"episode", label};
    const PLINT col[2] = {COL_RAW, COL_AVG};
    pl_legend(2, col, text);
    plend();
    free(x), free(y), free(avg);
    return 1;
}

static int draw_loss(uint8_t *rgb, const tq_runlog_row *rows, size_t n)
{
    PLFLT *x = malloc(n * sizeof *x), *y = malloc(n * sizeof *y);
    if (!x || !y) {
        free(x), free(y);
        return 0;
    }
    size_t m = 0;
    double lo = 0.0, hi = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (!rows[i].has_loss)
            continue;
        x[m] = (double)rows[i].episode;
        y[m] = rows[i].mean_loss;
        lo = m ? fmin(lo, y[m]) : y[m];
        hi = m ? fmax(hi, y[m]) : y[m];
        m++;
    }
    if (m == 0)
        hi = 1.0;
    pad_range(&lo, &hi);
    pl_begin(rgb, TQ_PLOT_W, TQ_PLOT_H);
    pl_axes(n, lo, hi, "mean loss", "Mean TD loss per episode");
    pl_curve(x, y, m, COL_LOSS, 2.0);
    if (m == 0) {
        plcol0(COL_NOTE);
        plmtex("t", -5.0, 0.5, 0.5, "no loss recorded (learning has not started)");
    }
    plend();
    free(x), free(y);
    return 1;
}

/* w: conv1.weight (16, 4, 8, 8) */
static void draw_filters(uint8_t *rgb, const float *w)
{
    const double W = TQ_FILT_W, H = TQ_FILT_H;
    PLFLT cells[TQ_FILT_K][TQ_FILT_K];
    PLFLT *cols[TQ_FILT_K];
    for (int i = 0; i < TQ_FILT_K; i++)
        cols[i] = cells[i];
    PLFLT pos[2] = {0.0, 1.0}, ramp[2] = {0.0, 1.0};
    /* cell (i, j) spans [i, i + 1] x [j, j + 1]: the corners plimagefr maps through pltr1 */
    PLFLT edges[TQ_FILT_K + 1];
    for (int i = 0; i <= TQ_FILT_K; i++)
        edges[i] = i;
    PLcGrid corners = {edges, edges, NULL, TQ_FILT_K + 1, TQ_FILT_K + 1, 0};

    pl_begin(rgb, TQ_FILT_W, TQ_FILT_H);
    plscmap1n(256);
    plscmap1l(1, 2, pos, ramp, ramp, ramp, NULL);
    /* page coordinates = pixels, y up */
    plvpor(0.0, 1.0, 0.0, 1.0);
    plwind(0.0, W, 0.0, H);
    plcol0(COL_FG);
    plschr(0.0, 1.0);
    plptex(W / 2, H - 24, 1.0, 0.0, 0.5,
           "First-layer filters (conv1.weight), filter 1..16 by input frame");
    plschr(0.0, 0.75);
    static const char *const frames[TQ_FILT_C] = {"frame t-3", "frame t-2", "frame t-1",
                                                  "frame t"};
    for (int c = 0; c < TQ_FILT_C; c++)
        plptex(TQ_FILT_LEFT - 10, H - (TQ_FILT_Y0(c) + TQ_FILT_CELL / 2.0) - 4, 1.0, 0.0, 1.0,
               frames[c]);
    for (int f = 0; f < TQ_FILT_N; f++) {
        char t[32];
        snprintf(t, sizeof t, "%d", f + 1);
        plptex(TQ_FILT_X0(f) + TQ_FILT_CELL / 2.0, H - TQ_FILT_TOP + 6, 1.0, 0.0, 0.5, t);
    }
    plptex(W / 2, 18, 1.0, 0.0, 0.5,
           "gray = 0, white / black = + / - the largest |weight| of each filter");

    for (int f = 0; f < TQ_FILT_N; f++) {
        const float *wf = w + (size_t)f * TQ_FILT_C * TQ_FILT_K * TQ_FILT_K;
        double s = 0.0;
        for (int i = 0; i < TQ_FILT_C * TQ_FILT_K * TQ_FILT_K; i++)
            s = fmax(s, fabs((double)wf[i]));
        if (s == 0.0)
            s = 1.0; /* an all-zero filter is plain gray */
        for (int c = 0; c < TQ_FILT_C; c++) {
            const float *k = wf + (size_t)c * TQ_FILT_K * TQ_FILT_K;
            /* plimage's cells[ix][iy] has iy = 0 at the bottom; kernel row 0 is the top */
            for (int r = 0; r < TQ_FILT_K; r++)
                for (int q = 0; q < TQ_FILT_K; q++)
                    cells[q][TQ_FILT_K - 1 - r] = k[r * TQ_FILT_K + q];
            double x0 = TQ_FILT_X0(f), y0 = TQ_FILT_Y0(c);
            plvpor(x0 / W, (x0 + TQ_FILT_CELL) / W, 1.0 - (y0 + TQ_FILT_CELL) / H, 1.0 - y0 / H);
            plwind(0.0, TQ_FILT_K, 0.0, TQ_FILT_K);
            /* plimagefr maps [-s, s] onto the colour map (plimage would stretch each
             * cell's own range) */
            plimagefr((PLFLT_MATRIX)cols, TQ_FILT_K, TQ_FILT_K, 0.0, TQ_FILT_K, 0.0, TQ_FILT_K,
                      -s, s, -s, s, pltr1, &corners);
            plcol0(COL_NOTE); /* a frame, so white weights show against the page */
            plwidth(1.0);
            plbox("bc", 0.0, 0, "bc", 0.0, 0);
        }
    }
    plend();
}

/* ---- the command ---------------------------------------------------------------------- */

/* *rows, *n <- DIR/log.csv; 0 on success, else prints why and returns 1 */
static int load_log(tq_runlog_row **rows, size_t *n, const char *path)
{
    char err[4400];
    uint8_t *text;
    size_t size;
    if (tq_file_read(&text, &size, err, path, TQ_RUNLOG_MAX_BYTES, sizeof err) != TQ_OK)
        return plot_fail(err);
    tq_status st = tq_runlog_parse(rows, n, err, (const char *)text, size, path, sizeof err);
    free(text);
    if (st != TQ_OK)
        return plot_fail(err);
    if (*n == 0) {
        free(*rows);
        *rows = NULL;
        fprintf(stderr, "tinyq plot: %s: no episode rows yet (only the header)\n", path);
        return 1;
    }
    return 0;
}

/* params <- DIR/model.safetensors; 0 on success, else prints why and returns 1 */
static int load_model(float *params, const char *path)
{
    char err[4400];
    int action_repeat; /* not needed here */
    if (!model_load(path, params, &action_repeat, err, sizeof err))
        return plot_fail(err);
    return 0;
}

static int write_png(const char *dir, const char *name, const uint8_t *rgb, int w, int h)
{
    char path[4200], err[4400];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    if (tq_image_write_png_err(path, rgb, w, h, err, sizeof err) != TQ_OK)
        return plot_fail(err[0] ? err : "writing a picture failed");
    fprintf(stderr, "tinyq plot: wrote %s\n", path);
    return 1;
}

int tq_cmd_plot(int argc, char **argv)
{
    static const struct option opts[] = {
        {"out", required_argument, 0, 'o'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    const char *out = NULL;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'o':
            if (optarg[0] == '\0') {
                fprintf(stderr, "tinyq plot: invalid value for --out: '' (expected a directory)\n");
                return 2;
            }
            out = optarg;
            break;
        case 'h':
            plot_usage(stdout);
            return 0;
        default:
            plot_usage(stderr);
            return 2;
        }
    }
    if (optind != argc - 1) {
        if (optind < argc - 1)
            fprintf(stderr, "tinyq plot: unexpected argument '%s'\n", argv[optind + 1]);
        else
            fprintf(stderr, "tinyq plot: missing the run directory DIR\n");
        plot_usage(stderr);
        return 2;
    }
    const char *dir = argv[optind];
    if (!out)
        out = dir;
    if (strlen(dir) > 4000 || strlen(out) > 4000)
        return plot_fail("directory name too long");

    char path[4200];
    tq_runlog_row *rows = NULL;
    size_t n = 0;
    float *params = malloc((size_t)TQ_NET_N_PARAMS * sizeof *params);
    uint8_t *score = malloc((size_t)TQ_PLOT_W * TQ_PLOT_H * 3);
    uint8_t *loss = malloc((size_t)TQ_PLOT_W * TQ_PLOT_H * 3);
    uint8_t *filt = malloc((size_t)TQ_FILT_W * TQ_FILT_H * 3);
    int rc = 1;
    if (!params || !score || !loss || !filt) {
        rc = tq_cli_fail("plot", "allocating the pictures", TQ_ERR_NOMEM);
        goto done;
    }
    snprintf(path, sizeof path, "%s/log.csv", dir);
    if (load_log(&rows, &n, path))
        goto done;
    snprintf(path, sizeof path, "%s/model.safetensors", dir);
    if (load_model(params, path))
        goto done;
    if (!pl_device_available()) {
        plot_fail("PLplot has no '" PL_DEVICE "' device (install plplot-driver-cairo)");
        goto done;
    }
    char err[4400];
    if (tq_dir_make(err, out, sizeof err) != TQ_OK) {
        plot_fail(err);
        goto done;
    }
    size_t nt;
    const tq_net_tensor *t = tq_net_tensors(&nt); /* conv1.weight is the first */
    if (strcmp(t[0].name, "conv1.weight") != 0 ||
        t[0].count != (size_t)TQ_FILT_N * TQ_FILT_C * TQ_FILT_K * TQ_FILT_K) {
        plot_fail("internal error: the network's first tensor is not conv1.weight (16,4,8,8)");
        goto done;
    }
    if (!draw_score(score, rows, n) || !draw_loss(loss, rows, n)) {
        rc = tq_cli_fail("plot", "allocating the curves", TQ_ERR_NOMEM);
        goto done;
    }
    draw_filters(filt, params + t[0].offset);
    if (write_png(out, "score.png", score, TQ_PLOT_W, TQ_PLOT_H) &&
        write_png(out, "loss.png", loss, TQ_PLOT_W, TQ_PLOT_H) &&
        write_png(out, "filters.png", filt, TQ_FILT_W, TQ_FILT_H))
        rc = 0;
done:
    free(rows);
    free(params);
    free(score);
    free(loss);
    free(filt);
    return rc;
}
