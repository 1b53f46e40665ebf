/* tinyq program — training log reader, moving average (see plot_data.h). */
#include "plot_data.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const column_names[TQ_RUNLOG_COLUMNS] = {
    "episode", "env_steps", "return", "length", "tiles", "epsilon", "mean_loss",
};

static tq_status log_fail(char *err, size_t errcap, const char *fmt, ...)
{
    if (err && errcap) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, errcap, fmt, ap);
        va_end(ap);
    }
    return TQ_ERR_FORMAT;
}

/* A cell's text for a message: at most 40 bytes, non-printable bytes as '?'. */
static void quote_cell(char *out, size_t cap, const char *s, size_t len)
{
    size_t n = 0;
    for (size_t i = 0; i < len && n + 4 < cap; i++) {
        if (i == 40) {
            memcpy(out + n, "...", 3);
            n += 3;
            break;
        }
        unsigned char ch = (unsigned char)s[i];
        out[n++] = ch >= 0x20 && ch < 0x7f ? (char)ch : '?';
    }
    out[n] = '\0';
}

/* a non-empty run of decimal digits that fits uint64 */
static int parse_u64_cell(uint64_t *out, const char *s, size_t len)
{
    uint64_t v = 0;
    if (len == 0)
        return 0;
    for (size_t i = 0; i < len; i++) {
        if (s[i] < '0' || s[i] > '9')
            return 0;
        unsigned d = (unsigned)(s[i] - '0');
        if (v > (UINT64_MAX - d) / 10)
            return 0;
        v = v * 10 + d;
    }
    *out = v;
    return 1;
}

/* a finite decimal number: digits, '.', exponent, signs only (no inf/nan/hex/space) */
static int parse_double_cell(double *out, const char *s, size_t len)
{
    char buf[64];
    if (len == 0 || len >= sizeof buf)
        return 0;
    for (size_t i = 0; i < len; i++) {
        char ch = s[i];
        if (!((ch >= '0' && ch <= '9') || ch == '.' || ch == 'e' || ch == 'E' || ch == '+' ||
              ch == '-'))
            return 0;
    }
    memcpy(buf, s, len);
    buf[len] = '\0';
    char *end = NULL;
    double v = strtod(buf, &end);
    if (end != buf + len || !isfinite(v))
        return 0;
    *out = v;
    return 1;
}

/* Parses one row (the line's bytes, no newline) into r; 0 with err set on failure. */
static int parse_row(tq_runlog_row *r, char *err, size_t errcap, const char *line, size_t len,
                     const char *name, size_t lineno, uint64_t want_episode)
{
    const char *cell[TQ_RUNLOG_COLUMNS];
    size_t clen[TQ_RUNLOG_COLUMNS];
    size_t nc = 0, start = 0;
    for (size_t i = 0; i <= len; i++) {
        if (i < len && line[i] != ',')
            continue;
        if (nc == TQ_RUNLOG_COLUMNS) {
            log_fail(err, errcap, "%s:%zu: more than %d cells (columns %s)", name, lineno,
                     TQ_RUNLOG_COLUMNS, TQ_RUNLOG_HEADER);
            return 0;
        }
        cell[nc] = line + start;
        clen[nc] = i - start;
        nc++;
        start = i + 1;
    }
    if (nc != TQ_RUNLOG_COLUMNS) {
        log_fail(err, errcap, "%s:%zu: %zu cells, expected %d (columns %s)", name, lineno, nc,
                 TQ_RUNLOG_COLUMNS, TQ_RUNLOG_HEADER);
        return 0;
    }
    uint64_t *ints[TQ_RUNLOG_COLUMNS] = {&r->episode, &r->env_steps, NULL, &r->length,
                                         &r->tiles, NULL, NULL};
    double *reals[TQ_RUNLOG_COLUMNS] = {NULL, NULL, &r->ret, NULL, NULL, &r->epsilon,
                                        &r->mean_loss};
    r->has_loss = 0;
    for (int k = 0; k < TQ_RUNLOG_COLUMNS; k++) {
        char q[48];
        if (k == 6 && clen[k] == 0) /* mean_loss: empty before learning starts */
            continue;
        int ok = ints[k] ? parse_u64_cell(ints[k], cell[k], clen[k])
                         : parse_double_cell(reals[k], cell[k], clen[k]);
        if (!ok) {
            quote_cell(q, sizeof q, cell[k], clen[k]);
            log_fail(err, errcap, "%s:%zu: column '%s': '%s' is not %s", name, lineno,
                     column_names[k], q,
                     ints[k] ? "a non-negative integer" : "a finite decimal number");
            return 0;
        }
    }
    r->has_loss = clen[6] != 0;
    if (r->episode != want_episode) {
        log_fail(err, errcap, "%s:%zu: episode %llu, expected %llu (episodes count 1, 2, 3, ...)",
                 name, lineno, (unsigned long long)r->episode,
                 (unsigned long long)want_episode);
        return 0;
    }
    if (!(r->epsilon >= 0.0 && r->epsilon <= 1.0)) {
        log_fail(err, errcap, "%s:%zu: column 'epsilon': %g is outside 0..1", name, lineno,
                 r->epsilon);
        return 0;
    }
    return 1;
}

tq_status tq_runlog_parse(tq_runlog_row **rows, size_t *n, char *err, const char *text,
                          size_t size, const char *name, size_t errcap)
{
    *rows = NULL;
    *n = 0;
    /* count the lines to size the array: every '\n', plus a last line without one */
    size_t lines = 0;
    for (size_t i = 0; i < size; i++)
        lines += text[i] == '\n';
    if (size > 0 && text[size - 1] != '\n')
        lines++;
    if (lines == 0)
        return log_fail(err, errcap, "%s: empty file (expected the header line %s)", name,
                        TQ_RUNLOG_HEADER);
    tq_runlog_row *out = malloc(lines * sizeof *out);
    if (!out) {
        if (err && errcap)
            snprintf(err, errcap, "%s: out of memory for %zu rows", name, lines);
        return TQ_ERR_NOMEM;
    }
    size_t pos = 0, lineno = 0, count = 0;
    while (pos < size) {
        const char *line = text + pos;
        const char *nl = memchr(line, '\n', size - pos);
        size_t len = nl ? (size_t)(nl - line) : size - pos;
        pos += len + (nl != NULL);
        lineno++;
        if (len > 0 && line[len - 1] == '\r')
            len--;
        if (lineno == 1) {
            if (len != strlen(TQ_RUNLOG_HEADER) || memcmp(line, TQ_RUNLOG_HEADER, len) != 0) {
                char q[48];
                quote_cell(q, sizeof q, line, len);
                free(out);
                return log_fail(err, errcap, "%s:1: header '%s', expected '%s'", name, q,
                                TQ_RUNLOG_HEADER);
            }
            continue;
        }
        if (len == 0) {
            free(out);
            return log_fail(err, errcap, "%s:%zu: blank line (one row per episode expected)",
                            name, lineno);
        }
        if (!parse_row(&out[count], err, errcap, line, len, name, lineno,
                       (uint64_t)count + 1)) {
            free(out);
            return TQ_ERR_FORMAT;
        }
        count++;
    }
    *rows = out;
    *n = count;
    return TQ_OK;
}

void tq_moving_average(double *out, const double *x, size_t n, size_t window)
{
    /* a fresh sum per output: no drift from a running sum's rounding */
    for (size_t i = 0; i < n; i++) {
        size_t lo = i + 1 > window ? i + 1 - window : 0;
        double s = 0.0;
        for (size_t j = lo; j <= i; j++)
            s += x[j];
        out[i] = s / (double)(i + 1 - lo);
    }
}
