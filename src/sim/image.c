/* tinyq simulator — PPM (P6) and PNG still images. PNG goes through libpng's simplified API
 * (png_image_write_to_stdio), which reports failures in a message instead of longjmp. */
#include "tinyq/sim/image.h"

#include "tinyq/sim/outfile.h"

#include <errno.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void set_err(char *err, size_t err_len, const char *what, const char *path,
                    const char *why)
{
    if (err != NULL && err_len > 0)
        snprintf(err, err_len, "%s '%s': %s", what, path ? path : "(null)", why);
}

static tq_status check_args(const char *path, const uint8_t *rgb, int w, int h, char *err,
                            size_t err_len)
{
    if (path == NULL || rgb == NULL) {
        set_err(err, err_len, "cannot write image", path, "null path or pixel pointer");
        return TQ_ERR_ARG;
    }
    if (w < 1 || h < 1 || w > TQ_IMAGE_MAX_SIDE || h > TQ_IMAGE_MAX_SIDE) {
        set_err(err, err_len, "cannot write image", path, "size outside 1..16384");
        return TQ_ERR_ARG;
    }
    return TQ_OK;
}

/* Opens the picture's temporary file (sim/outfile.h: a failure leaves neither a truncated
 * picture nor a lost earlier one). */
static tq_status out_open(tq_outfile *o, const char *path, char *err, size_t err_len)
{
    int e = tq_outfile_open(o, path);
    if (e != 0) {
        set_err(err, err_len, "cannot create", path, strerror(e));
        return TQ_ERR_IO;
    }
    return TQ_OK;
}

/* Renames the finished picture into place, or removes it if !ok. why: the writer's message
 * for a failure (NULL: errno's). */
static tq_status out_finish(tq_outfile *o, int ok, const char *path, const char *what,
                            const char *why, char *err, size_t err_len)
{
    int saved = errno;
    const char *step = NULL;
    int e = tq_outfile_close(o, path, ok, 0, &step);
    if (ok && e == 0)
        return TQ_OK;
    if (step != NULL) /* the write succeeded, closing or renaming failed */
        why = NULL, saved = e;
    set_err(err, err_len, what, path, why ? why : strerror(saved));
    return TQ_ERR_IO;
}

tq_status tq_image_write_ppm_err(const char *path, const uint8_t *rgb, int w, int h, char *err,
                                 size_t err_len)
{
    tq_outfile o;
    tq_status st = check_args(path, rgb, w, h, err, err_len);
    if (st == TQ_OK)
        st = out_open(&o, path, err, err_len);
    if (st != TQ_OK)
        return st;
    size_t n = (size_t)w * (size_t)h * 3u;
    int ok = fprintf(o.f, "P6\n%d %d\n255\n", w, h) > 0 && fwrite(rgb, 1, n, o.f) == n;
    return out_finish(&o, ok, path, "cannot write", NULL, err, err_len);
}

tq_status tq_image_write_ppm(const char *path, const uint8_t *rgb, int w, int h)
{
    return tq_image_write_ppm_err(path, rgb, w, h, NULL, 0);
}

tq_status tq_image_write_png_err(const char *path, const uint8_t *rgb, int w, int h, char *err,
                                 size_t err_len)
{
    /* libpng's own message for an unopenable file is a bare "fopen failed"; open it here to
     * report errno against the path, then let libpng write to the stream */
    tq_outfile o;
    tq_status st = check_args(path, rgb, w, h, err, err_len);
    if (st == TQ_OK)
        st = out_open(&o, path, err, err_len);
    if (st != TQ_OK)
        return st;
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    img.width = (png_uint_32)w;
    img.height = (png_uint_32)h;
    img.format = PNG_FORMAT_RGB;
    int ok = png_image_write_to_stdio(&img, o.f, 0, rgb, (png_int_32)(w * 3), NULL);
    st = out_finish(&o, ok, path, "cannot write PNG", img.message[0] != '\0' ? img.message : NULL,
                    err, err_len);
    png_image_free(&img);
    return st;
}

tq_status tq_image_write_png(const char *path, const uint8_t *rgb, int w, int h)
{
    return tq_image_write_png_err(path, rgb, w, h, NULL, 0);
}

/* Next header integer of a PPM, skipping whitespace and '#' comments; -1 if none. */
static long ppm_int(FILE *f)
{
    int c = fgetc(f);
    for (;;) {
        while (c == ' ' || c == '\t' || c == '\n' || c == '\r')
            c = fgetc(f);
        if (c != '#')
            break;
        while (c != '\n' && c != EOF)
            c = fgetc(f);
    }
    if (c < '0' || c > '9')
        return -1;
    long v = 0;
    while (c >= '0' && c <= '9') {
        v = v * 10 + (c - '0');
        if (v > 1000000)
            return -1;
        c = fgetc(f);
    }
    /* exactly one whitespace byte ends the header field (it separates maxval from pixels) */
    if (c != ' ' && c != '\t' && c != '\n' && c != '\r')
        return -1;
    return v;
}

tq_status tq_image_read_ppm(const char *path, uint8_t *rgb, size_t cap, int *w, int *h)
{
    if (path == NULL || rgb == NULL || w == NULL || h == NULL)
        return TQ_ERR_ARG;
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return TQ_ERR_IO;
    tq_status st = TQ_OK;
    if (fgetc(f) != 'P' || fgetc(f) != '6') {
        st = TQ_ERR_FORMAT;
        goto done;
    }
    long pw = ppm_int(f), ph = ppm_int(f), maxval = ppm_int(f);
    if (pw < 1 || ph < 1 || pw > TQ_IMAGE_MAX_SIDE || ph > TQ_IMAGE_MAX_SIDE || maxval != 255) {
        st = TQ_ERR_FORMAT;
        goto done;
    }
    size_t n = (size_t)pw * (size_t)ph * 3u;
    if (n > cap) {
        st = TQ_ERR_SIZE;
        goto done;
    }
    if (fread(rgb, 1, n, f) != n) {
        st = TQ_ERR_FORMAT;
        goto done;
    }
    *w = (int)pw;
    *h = (int)ph;
done:
    fclose(f);
    return st;
}
