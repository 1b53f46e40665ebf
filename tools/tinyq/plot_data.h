/* tinyq program — the data behind `tinyq plot`, kept apart from the drawing (PLplot) so the
 * tests and the fuzzers use it without a plotting library: the training log reader
 * (DIR/log.csv of `tinyq train`), the moving average of Fig. 7 and the pixel layout of the
 * first-layer filter picture (Fig. 9). Host code. */
#ifndef TINYQ_PLOT_DATA_H
#define TINYQ_PLOT_DATA_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

/* The header line of log.csv (the contract with `tinyq train`). */
#define TQ_RUNLOG_HEADER "episode,env_steps,return,length,tiles,epsilon,mean_loss"
#define TQ_RUNLOG_COLUMNS 7

/* Largest log.csv read (bytes); a 100,000-episode log is under 10 MB. */
#define TQ_RUNLOG_MAX_BYTES ((size_t)64 << 20)

/* One episode of the log. */
typedef struct tq_runlog_row {
    uint64_t episode;   /* 1, 2, 3, ... (row k holds episode k + 1) */
    uint64_t env_steps; /* cumulative environment frames */
    double ret;         /* episode return (finite) */
    uint64_t length;    /* frames of this episode */
    uint64_t tiles;     /* tiles visited */
    double epsilon;     /* exploration rate, 0..1 */
    double mean_loss;   /* mean TD loss of the episode (finite); valid if has_loss */
    int has_loss;       /* 0 when the cell is empty */
} tq_runlog_row;

/* Parses the text of a log.csv (size bytes, need not be NUL-terminated): the exact header
 * line, then one row per episode, each with TQ_RUNLOG_COLUMNS comma-separated cells, episodes
 * numbered 1, 2, 3, ... in order. Integers are plain decimal digits; return, epsilon and
 * mean_loss are finite decimal numbers (strtod syntax, no leading space), epsilon in 0..1,
 * mean_loss may be empty. Lines end in "\n" (or "\r\n"); the last may lack it; blank lines
 * are errors. A log with no episode yet is valid (n = 0).
 * On success *rows is a malloc()ed array of *n rows (free() it; non-NULL even for n = 0).
 * On failure (TQ_ERR_FORMAT, TQ_ERR_NOMEM) *rows is NULL and err holds one line
 * "NAME:LINE: what is wrong" (errcap bytes, cut short if needed). */
tq_status tq_runlog_parse(tq_runlog_row **rows, size_t *n, char *err, const char *text,
                          size_t size, const char *name, size_t errcap);

/* out[i] = mean of x[max(0, i - window + 1) .. i] (a trailing average; the first episodes
 * average what there is). window >= 1. out may not alias x. */
void tq_moving_average(double *out, const double *x, size_t n, size_t window);

/* ---- the filter picture (Fig. 9): a grid of 16 filters (columns) x 4 input frames (rows),
 * each an 8x8 kernel drawn as CELL x CELL pixels, kernel row 0 at the top; gray 128 is 0,
 * white/black +-(largest |weight| of that filter). Pixel coordinates, row 0 at the top. */
#define TQ_FILT_N 16         /* conv1 output channels */
#define TQ_FILT_C 4          /* input channels (frames, oldest first) */
#define TQ_FILT_K 8          /* kernel side */
#define TQ_FILT_CELL 48      /* pixels per kernel side (6 per weight) */
#define TQ_FILT_GAP 8        /* pixels between cells */
#define TQ_FILT_LEFT 110     /* left margin (row labels) */
#define TQ_FILT_TOP 70       /* top margin (title, column labels) */
#define TQ_FILT_W (TQ_FILT_LEFT + TQ_FILT_N * (TQ_FILT_CELL + TQ_FILT_GAP) + 20)
#define TQ_FILT_H (TQ_FILT_TOP + TQ_FILT_C * (TQ_FILT_CELL + TQ_FILT_GAP) + 50)
/* top-left pixel of the cell of filter f, input channel c */
#define TQ_FILT_X0(f) (TQ_FILT_LEFT + (f) * (TQ_FILT_CELL + TQ_FILT_GAP))
#define TQ_FILT_Y0(c) (TQ_FILT_TOP + (c) * (TQ_FILT_CELL + TQ_FILT_GAP))

/* Size of the two curve pictures (score, loss), pixels. */
#define TQ_PLOT_W 1000
#define TQ_PLOT_H 600

#endif /* TINYQ_PLOT_DATA_H */
