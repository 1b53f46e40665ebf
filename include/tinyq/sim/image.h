/* tinyq simulator — still images of frames: binary PPM (P6) read/write, PNG write (libpng).
 * Pixels are packed RGB uint8, row 0 at the top, rows w*3 bytes apart. Host only. */
#ifndef TINYQ_SIM_IMAGE_H
#define TINYQ_SIM_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest side accepted by the readers and writers; guards against absurd sizes. */
#define TQ_IMAGE_MAX_SIDE 16384

/* Writes a P6 PPM (maxval 255). TQ_ERR_ARG for a null pointer or a side outside
 * 1..TQ_IMAGE_MAX_SIDE, TQ_ERR_IO if the file cannot be created or written (err, if
 * err_len > 0, then names the path and the reason). The picture goes to a temporary file
 * next to path, renamed over path when complete: a failure leaves no partial file and keeps
 * an earlier file at path. */
tq_status tq_image_write_ppm(const char *path, const uint8_t *rgb, int w, int h);
tq_status tq_image_write_ppm_err(const char *path, const uint8_t *rgb, int w, int h, char *err,
                                 size_t err_len);

/* Writes an 8-bit RGB PNG through libpng; same errors as tq_image_write_ppm. */
tq_status tq_image_write_png(const char *path, const uint8_t *rgb, int w, int h);
tq_status tq_image_write_png_err(const char *path, const uint8_t *rgb, int w, int h, char *err,
                                 size_t err_len);

/* Reads a P6 PPM with maxval 255 (comments allowed in the header) into rgb, which holds
 * cap bytes. *w, *h receive the size. TQ_ERR_IO if unreadable, TQ_ERR_FORMAT if not such a
 * PPM or truncated, TQ_ERR_SIZE if w*h*3 > cap. */
tq_status tq_image_read_ppm(const char *path, uint8_t *rgb, size_t cap, int *w, int *h);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_IMAGE_H */
