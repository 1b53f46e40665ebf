/* tinyq simulator — video files of rendered frames for people (host only).
 *
 * MP4 (H.264, yuv420p) through an ffmpeg child process fed raw RGB on its stdin, when ffmpeg
 * is installed: ffmpeg is Debian's, well kept, and H.264 is small and plays everywhere.
 * Otherwise an animated GIF through giflib (also Debian's): no external program, lossless
 * for the flat colours of CarRacing's 600x400 view (but for one road shade, 2 levels off),
 * readable by any browser, at the price of a fixed 256-colour palette (a 6x6x6 cube plus
 * those flat colours) and bigger files.
 * A path ending in ".gif" always gives a GIF. The file is written under a temporary name next
 * to the path and renamed to it when complete: a failure leaves no partial video and keeps an
 * earlier file at the path.
 *
 * Memory: all buffers are allocated at open; writing a frame allocates nothing in tinyq.
 * Broken pipes do not raise SIGPIPE (the frames go through a socket written with
 * MSG_NOSIGNAL), so an ffmpeg that dies is an error return, not a killed process. */
#ifndef TINYQ_SIM_VIDEO_H
#define TINYQ_SIM_VIDEO_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum tq_video_kind {
    TQ_VIDEO_MP4 = 1, /* ffmpeg; container chosen by ffmpeg from the extension */
    TQ_VIDEO_GIF = 2  /* giflib */
} tq_video_kind;

typedef struct tq_video_config {
    int width, height;  /* frame size in pixels, 2..4096 and even (H.264 4:2:0) */
    int fps;            /* frames per second, 1..100 (GIF: delay rounded to 1/100 s) */
    const char *ffmpeg; /* ffmpeg program, looked up in PATH unless it holds a '/' */
    int fallback_gif;   /* 1: without ffmpeg write a GIF instead, at the path with its
                           extension replaced by ".gif"; 0: missing ffmpeg is an error */
} tq_video_config;

typedef struct tq_video tq_video; /* opaque */

/* Defaults: the given size, 50 fps (CarRacing's FPS), "ffmpeg", fallback_gif = 1. */
tq_video_config tq_video_default_config(int width, int height);

/* 1 if the program can be run (an executable file in PATH or at the given path), else 0. */
int tq_video_have_program(const char *program);

/* Opens path for writing. TQ_ERR_ARG for a bad config or path (message in err), TQ_ERR_IO if
 * the file cannot be created (err names the path and the reason), TQ_ERR_UNSUPPORTED when
 * ffmpeg is missing and fallback_gif = 0, TQ_ERR_BACKEND if ffmpeg or giflib fails to start,
 * TQ_ERR_NOMEM. *out is NULL on failure. */
tq_status tq_video_open(tq_video **out, const char *path, const tq_video_config *cfg, char *err,
                        size_t err_len);

/* Appends one frame, (height, width, 3) RGB, row 0 = top. TQ_ERR_IO when the encoder has
 * gone (the message, with ffmpeg's last words, in tq_video_error). */
tq_status tq_video_write(tq_video *v, const uint8_t *rgb);

/* Finishes the file, waits for ffmpeg and frees v (NULL is fine). TQ_ERR_IO if the file could
 * not be completed, also after a failed tq_video_write (message in err, if err_len > 0); the
 * incomplete file is then removed. */
tq_status tq_video_close(tq_video *v, char *err, size_t err_len);

/* Stops the encoder and frees v without producing the file (path keeps what it held before),
 * e.g. after the run being recorded failed. NULL is fine. */
void tq_video_discard(tq_video *v);

tq_video_kind tq_video_get_kind(const tq_video *v);
const char *tq_video_path(const tq_video *v);  /* the file being written */
const char *tq_video_error(const tq_video *v); /* "" if none; never NULL */
long tq_video_frames(const tq_video *v);       /* frames written so far */

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_VIDEO_H */
