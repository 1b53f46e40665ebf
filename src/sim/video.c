/* tinyq simulator — MP4 through an ffmpeg child process, animated GIF through giflib. */
#include "tinyq/sim/video.h"

#include <errno.h>
#include <fcntl.h>
#include <gif_lib.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#define VIDEO_MAX_SIDE 4096
#define LUT_BITS 5
#define LUT_SIZE (1u << (3 * LUT_BITS))
#define CUBE_COLOURS 216 /* 6x6x6, palette entries 0..215; the flat colours follow */

struct tq_video {
    tq_video_kind kind;
    int w, h, fps;
    long frames;
    char path[1024];
    char err[4096];
    char tmp[1024 + 48]; /* what is written: path's temporary sibling, renamed to path when
                            complete, removed when not (an earlier file at path is kept) */
    int created;   /* tmp exists */
    /* MP4 */
    pid_t pid;
    int sock;      /* our end of ffmpeg's stdin */
    int err_fd;    /* read end of ffmpeg's stderr */
    /* GIF */
    GifFileType *gif;
    uint8_t *lut;  /* 5-5-5 bit RGB -> palette index */
    GifPixelType *line;
};

tq_video_config tq_video_default_config(int width, int height)
{
    tq_video_config c;
    c.width = width;
    c.height = height;
    c.fps = 50;
    c.ffmpeg = "ffmpeg";
    c.fallback_gif = 1;
    return c;
}

static void put_err(char *err, size_t err_len, const char *fmt, const char *a, const char *b)
{
    if (err != NULL && err_len > 0)
        snprintf(err, err_len, fmt, a, b);
}

int tq_video_have_program(const char *program)
{
    if (program == NULL || program[0] == '\0')
        return 0;
    if (strchr(program, '/') != NULL)
        return access(program, X_OK) == 0;
    const char *path = getenv("PATH");
    if (path == NULL)
        return 0;
    char buf[4096];
    while (*path) {
        size_t n = strcspn(path, ":");
        if (n > 0 && n + strlen(program) + 2 < sizeof buf) {
            memcpy(buf, path, n);
            buf[n] = '/';
            strcpy(buf + n + 1, program);
            struct stat st;
            if (stat(buf, &st) == 0 && S_ISREG(st.st_mode) && access(buf, X_OK) == 0)
                return 1;
        }
        path += n;
        if (*path == ':')
            path++;
    }
    return 0;
}

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), k = strlen(suffix);
    if (n < k)
        return 0;
    for (size_t i = 0; i < k; i++) {
        char c = s[n - k + i];
        if (c >= 'A' && c <= 'Z')
            c = (char)(c - 'A' + 'a');
        if (c != suffix[i])
            return 0;
    }
    return 1;
}

/* ---- GIF ---------------------------------------------------------------------------------
 * Fixed palette so a frame needs no quantisation pass (and no allocation): a 6x6x6 cube, the
 * flat colours of the 600x400 view that `--video` records (drawn colours minus the 1 level
 * smoothscale loses from 1000x800 to 600x400; the 96x96 observation loses 2, and its flat
 * colours, sharing the bins, come back 1 level lighter), and a ramp of the greens between
 * background and grass. */
static const uint8_t flat_colours[][3] = {
    {0, 0, 0},       {101, 101, 101}, {103, 103, 103}, {106, 106, 106}, {101, 203, 101},
    {101, 229, 101}, {254, 254, 254}, {254, 0, 0},     {203, 0, 0},     {76, 76, 76},
    {0, 0, 254},     {50, 0, 254},    {0, 254, 0},     {101, 101, 0},
};

static int build_palette(GifColorType *pal)
{
    int n = 0;
    for (int r = 0; r < 6; r++)
        for (int g = 0; g < 6; g++)
            for (int b = 0; b < 6; b++, n++) {
                pal[n].Red = (GifByteType)(r * 51);
                pal[n].Green = (GifByteType)(g * 51);
                pal[n].Blue = (GifByteType)(b * 51);
            }
    for (size_t i = 0; i < sizeof flat_colours / sizeof flat_colours[0]; i++, n++) {
        pal[n].Red = flat_colours[i][0];
        pal[n].Green = flat_colours[i][1];
        pal[n].Blue = flat_colours[i][2];
    }
    for (int g = 106; g <= 226 && n < 256; g += 6, n++) {
        pal[n].Red = 101;
        pal[n].Green = (GifByteType)g;
        pal[n].Blue = 101;
    }
    while (n < 256) { /* pad: giflib wants a power-of-two map */
        pal[n] = pal[0];
        n++;
    }
    return 256;
}

static void build_lut(uint8_t *lut, const GifColorType *pal, int n)
{
    for (unsigned i = 0; i < LUT_SIZE; i++) {
        int r = (int)((i >> (2 * LUT_BITS)) << (8 - LUT_BITS)) + 4;
        int g = (int)(((i >> LUT_BITS) & 31u) << (8 - LUT_BITS)) + 4;
        int b = (int)((i & 31u) << (8 - LUT_BITS)) + 4;
        int best = 0;
        long bd = -1;
        for (int k = 0; k < n; k++) {
            long dr = r - pal[k].Red, dg = g - pal[k].Green, db = b - pal[k].Blue;
            long d = 3 * dr * dr + 4 * dg * dg + 2 * db * db; /* rough perceptual weights */
            if (bd < 0 || d < bd) {
                bd = d;
                best = k;
            }
        }
        lut[i] = (uint8_t)best;
    }
}

/* Creates v->tmp next to v->path, keeping the extension (ffmpeg picks the container by it):
 * "dir/run.mp4" -> "dir/run.tmp-<pid>-<v>.mp4". Returns the open descriptor or -1 (err set). */
static int create_tmp(tq_video *v, char *err, size_t err_len)
{
    const char *dot = strrchr(v->path, '.'), *slash = strrchr(v->path, '/');
    size_t stem = (dot != NULL && (slash == NULL || dot > slash)) ? (size_t)(dot - v->path)
                                                                  : strlen(v->path);
    snprintf(v->tmp, sizeof v->tmp, "%.*s.tmp-%ld-%lx%s", (int)stem, v->path, (long)getpid(),
             (unsigned long)(uintptr_t)v, v->path + stem);
    int fd = open(v->tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) {
        put_err(err, err_len, "cannot create '%s': %s", v->path, strerror(errno));
        return -1;
    }
    v->created = 1;
    return fd;
}

static tq_status gif_open(tq_video *v, char *err, size_t err_len)
{
    int fd = create_tmp(v, err, err_len);
    if (fd < 0)
        return TQ_ERR_IO;
    v->lut = malloc(LUT_SIZE);
    v->line = malloc((size_t)v->w);
    GifColorType pal[256];
    int n = build_palette(pal);
    ColorMapObject *map = GifMakeMapObject(n, pal);
    if (v->lut == NULL || v->line == NULL || map == NULL) {
        GifFreeMapObject(map);
        close(fd);
        put_err(err, err_len, "video '%s': %s", v->path, "out of memory");
        return TQ_ERR_NOMEM;
    }
    build_lut(v->lut, pal, n);
    /* a flat colour owns its bin, so the view's flat areas come back exact (the first listed
     * wins where two share a bin: road shade 103 comes back as the road's 101) */
    for (size_t i = sizeof flat_colours / sizeof flat_colours[0]; i-- > 0;)
        v->lut[((unsigned)(flat_colours[i][0] >> 3) << 10) |
               ((unsigned)(flat_colours[i][1] >> 3) << 5) | (unsigned)(flat_colours[i][2] >> 3)] =
            (uint8_t)(CUBE_COLOURS + i);
    int e = 0;
    v->gif = EGifOpenFileHandle(fd, &e);
    if (v->gif == NULL) {
        GifFreeMapObject(map);
        close(fd);
        put_err(err, err_len, "giflib cannot write '%s': %s", v->path, GifErrorString(e));
        return TQ_ERR_BACKEND;
    }
    EGifSetGifVersion(v->gif, true);
    static const GifByteType loop[3] = {1, 0, 0}; /* NETSCAPE2.0: loop forever */
    int ok = EGifPutScreenDesc(v->gif, v->w, v->h, 8, 0, map) == GIF_OK &&
             EGifPutExtensionLeader(v->gif, APPLICATION_EXT_FUNC_CODE) == GIF_OK &&
             EGifPutExtensionBlock(v->gif, 11, "NETSCAPE2.0") == GIF_OK &&
             EGifPutExtensionBlock(v->gif, 3, loop) == GIF_OK &&
             EGifPutExtensionTrailer(v->gif) == GIF_OK;
    GifFreeMapObject(map); /* giflib keeps its own copy */
    if (!ok) {
        put_err(err, err_len, "giflib cannot write '%s': %s", v->path,
                GifErrorString(v->gif->Error));
        return TQ_ERR_IO;
    }
    return TQ_OK;
}

static tq_status gif_write(tq_video *v, const uint8_t *rgb)
{
    GraphicsControlBlock gcb;
    memset(&gcb, 0, sizeof gcb);
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.DelayTime = (100 + v->fps / 2) / v->fps;
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    EGifGCBToExtension(&gcb, ext);
    if (EGifPutExtension(v->gif, GRAPHICS_EXT_FUNC_CODE, 4, ext) != GIF_OK ||
        EGifPutImageDesc(v->gif, 0, 0, v->w, v->h, false, NULL) != GIF_OK)
        goto fail;
    for (int y = 0; y < v->h; y++) {
        const uint8_t *p = rgb + (size_t)y * (size_t)v->w * 3;
        for (int x = 0; x < v->w; x++, p += 3)
            v->line[x] = v->lut[((unsigned)(p[0] >> 3) << 10) | ((unsigned)(p[1] >> 3) << 5) |
                                (unsigned)(p[2] >> 3)];
        if (EGifPutLine(v->gif, v->line, v->w) != GIF_OK)
            goto fail;
    }
    return TQ_OK;
fail:
    snprintf(v->err, sizeof v->err, "giflib cannot write '%s': %s", v->path,
             GifErrorString(v->gif->Error));
    return TQ_ERR_IO;
}

/* ---- MP4 through ffmpeg ----------------------------------------------------------------- */

static tq_status ffmpeg_open(tq_video *v, const char *program, char *err, size_t err_len)
{
    /* create the file ourselves first: an unwritable path is reported against the path, not
     * as an ffmpeg exit status */
    int fd = create_tmp(v, err, err_len);
    if (fd < 0)
        return TQ_ERR_IO;
    close(fd);
    int sv[2] = {-1, -1}, ep[2] = {-1, -1};
    /* close-on-exec: a later child (a second video's ffmpeg) must not inherit our end of this
     * ffmpeg's stdin, or closing it would never give this ffmpeg EOF; dup2 onto the child's
     * 0 and 2 clears the flag there */
    if (socketpair(AF_UNIX, SOCK_STREAM, 0, sv) != 0 || pipe(ep) != 0 ||
        fcntl(sv[0], F_SETFD, FD_CLOEXEC) != 0 || fcntl(sv[1], F_SETFD, FD_CLOEXEC) != 0 ||
        fcntl(ep[0], F_SETFD, FD_CLOEXEC) != 0 || fcntl(ep[1], F_SETFD, FD_CLOEXEC) != 0) {
        put_err(err, err_len, "video '%s': cannot create pipes: %s", v->path, strerror(errno));
        for (int i = 0; i < 2; i++) {
            if (sv[i] >= 0)
                close(sv[i]);
            if (ep[i] >= 0)
                close(ep[i]);
        }
        return TQ_ERR_BACKEND;
    }
    char size[32], fps[16];
    snprintf(size, sizeof size, "%dx%d", v->w, v->h);
    snprintf(fps, sizeof fps, "%d", v->fps);
    char *const argv[] = {(char *)program, "-hide_banner", "-nostats", "-loglevel", "error",
                          "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", size, "-r", fps,
                          "-i", "pipe:0", "-an", "-c:v", "libx264", "-preset", "veryfast",
                          "-crf", "18", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
                          v->tmp, NULL};
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, sv[1], 0);
    posix_spawn_file_actions_adddup2(&fa, ep[1], 2);
    posix_spawn_file_actions_addclose(&fa, sv[0]);
    posix_spawn_file_actions_addclose(&fa, ep[0]);
    /* SIGXFSZ back to its default in ffmpeg: a program that ignores it (tinyq does, to report
     * writes past a file-size limit) passes SIG_IGN on, and ffmpeg then exits 0 with a
     * truncated file; killed by the signal, it is seen as a failed write */
    posix_spawnattr_t at;
    sigset_t def;
    posix_spawnattr_init(&at);
    sigemptyset(&def);
    sigaddset(&def, SIGXFSZ);
    posix_spawnattr_setsigdefault(&at, &def);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGDEF);
    int rc = posix_spawnp(&v->pid, program, &fa, &at, argv, environ);
    posix_spawnattr_destroy(&at);
    posix_spawn_file_actions_destroy(&fa);
    close(sv[1]);
    close(ep[1]);
    if (rc != 0) {
        close(sv[0]);
        close(ep[0]);
        v->pid = 0;
        put_err(err, err_len, "cannot start '%s': %s", program, strerror(rc));
        return TQ_ERR_BACKEND;
    }
    v->sock = sv[0];
    v->err_fd = ep[0];
    return TQ_OK;
}

/* Collects what ffmpeg said (its last line) into v->err after prefix. */
static void ffmpeg_last_words(tq_video *v, const char *prefix)
{
    char buf[1024];
    size_t n = 0;
    if (v->err_fd >= 0) {
        ssize_t k;
        while (n + 1 < sizeof buf && (k = read(v->err_fd, buf + n, sizeof buf - 1 - n)) > 0)
            n += (size_t)k;
    }
    buf[n] = '\0';
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r'))
        buf[--n] = '\0';
    const char *last = strrchr(buf, '\n');
    last = last ? last + 1 : buf;
    snprintf(v->err, sizeof v->err, "%s '%s'%s%s", prefix, v->path, last[0] ? ": ffmpeg: " : "",
             last);
}

static tq_status ffmpeg_write(tq_video *v, const uint8_t *rgb)
{
    size_t n = (size_t)v->w * (size_t)v->h * 3, off = 0;
    while (off < n) {
        ssize_t k = send(v->sock, rgb + off, n - off, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0) {
            close(v->sock);
            v->sock = -1;
            ffmpeg_last_words(v, "ffmpeg stopped while writing");
            return TQ_ERR_IO;
        }
        off += (size_t)k;
    }
    return TQ_OK;
}

/* ---- common ----------------------------------------------------------------------------- */

tq_status tq_video_open(tq_video **out, const char *path, const tq_video_config *cfg, char *err,
                        size_t err_len)
{
    if (err != NULL && err_len > 0)
        err[0] = '\0';
    if (out == NULL || path == NULL || cfg == NULL || path[0] == '\0') {
        put_err(err, err_len, "video: %s%s", "null or empty argument (out, path, cfg)", "");
        return TQ_ERR_ARG;
    }
    *out = NULL;
    if (cfg->width < 2 || cfg->height < 2 || cfg->width > VIDEO_MAX_SIDE ||
        cfg->height > VIDEO_MAX_SIDE || cfg->width % 2 || cfg->height % 2) {
        put_err(err, err_len, "video '%s': %s", path, "frame size must be even, 2..4096");
        return TQ_ERR_ARG;
    }
    if (cfg->fps < 1 || cfg->fps > 100) {
        put_err(err, err_len, "video '%s': %s", path, "fps must be 1..100");
        return TQ_ERR_ARG;
    }
    if (strlen(path) + 5 >= sizeof((tq_video *)0)->path) {
        put_err(err, err_len, "video: path too long: '%s'%s", path, "");
        return TQ_ERR_ARG;
    }
    tq_video *v = calloc(1, sizeof *v);
    if (v == NULL) {
        put_err(err, err_len, "video '%s': %s", path, "out of memory");
        return TQ_ERR_NOMEM;
    }
    v->w = cfg->width;
    v->h = cfg->height;
    v->fps = cfg->fps;
    v->sock = v->err_fd = -1;
    strcpy(v->path, path);
    const char *program = cfg->ffmpeg ? cfg->ffmpeg : "ffmpeg";
    tq_status st;
    if (ends_with(path, ".gif")) {
        v->kind = TQ_VIDEO_GIF;
    } else if (tq_video_have_program(program)) {
        v->kind = TQ_VIDEO_MP4;
    } else if (cfg->fallback_gif) {
        v->kind = TQ_VIDEO_GIF;
        char *dot = strrchr(v->path, '.'), *slash = strrchr(v->path, '/');
        if (dot != NULL && (slash == NULL || dot > slash))
            *dot = '\0';
        strcat(v->path, ".gif");
    } else {
        put_err(err, err_len, "cannot write '%s': %s not found (install ffmpeg, or write a .gif)",
                path, program);
        free(v);
        return TQ_ERR_UNSUPPORTED;
    }
    st = v->kind == TQ_VIDEO_GIF ? gif_open(v, err, err_len)
                                 : ffmpeg_open(v, program, err, err_len);
    if (st != TQ_OK) {
        if (v->err[0] == '\0')
            snprintf(v->err, sizeof v->err, "video '%s': could not be opened", v->path);
        tq_video_close(v, NULL, 0); /* removes the file it created */
        return st;
    }
    *out = v;
    return TQ_OK;
}

tq_status tq_video_write(tq_video *v, const uint8_t *rgb)
{
    if (v == NULL || rgb == NULL) {
        if (v != NULL)
            snprintf(v->err, sizeof v->err, "video: null frame");
        return TQ_ERR_ARG;
    }
    if (v->err[0] != '\0' || (v->kind == TQ_VIDEO_MP4 && v->sock < 0))
        return TQ_ERR_IO; /* already failed; v->err says why */
    tq_status st = v->kind == TQ_VIDEO_GIF ? gif_write(v, rgb) : ffmpeg_write(v, rgb);
    if (st == TQ_OK)
        v->frames++;
    return st;
}

tq_status tq_video_close(tq_video *v, char *err, size_t err_len)
{
    if (v == NULL)
        return TQ_OK;
    tq_status st = TQ_OK;
    if (v->kind == TQ_VIDEO_GIF) {
        if (v->gif != NULL) {
            int e = 0;
            if (EGifCloseFile(v->gif, &e) != GIF_OK) {
                snprintf(v->err, sizeof v->err, "giflib cannot finish '%s': %s", v->path,
                         GifErrorString(e));
                st = TQ_ERR_IO;
            }
        }
    } else if (v->pid > 0) {
        if (v->sock >= 0)
            close(v->sock); /* EOF: ffmpeg finishes the file and exits */
        v->sock = -1;
        int status = 0;
        pid_t w;
        do
            w = waitpid(v->pid, &status, 0);
        while (w < 0 && errno == EINTR);
        if (w < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
            if (v->err[0] == '\0')
                ffmpeg_last_words(v, "ffmpeg failed to write");
            st = TQ_ERR_IO;
        }
    }
    if (v->err[0] != '\0')
        st = TQ_ERR_IO; /* a write (or the open) failed earlier */
    if (v->err_fd >= 0)
        close(v->err_fd);
    if (st == TQ_OK && v->created && rename(v->tmp, v->path) != 0) {
        snprintf(v->err, sizeof v->err, "cannot write '%s': %s", v->path, strerror(errno));
        st = TQ_ERR_IO;
    }
    if (st != TQ_OK && v->created)
        unlink(v->tmp); /* an incomplete video is not left behind */
    if (st != TQ_OK && err != NULL && err_len > 0)
        snprintf(err, err_len, "%s", v->err);
    free(v->lut);
    free(v->line);
    free(v);
    return st;
}

void tq_video_discard(tq_video *v)
{
    if (v == NULL)
        return;
    if (v->err[0] == '\0')
        snprintf(v->err, sizeof v->err, "video '%s': discarded", v->path);
    tq_video_close(v, NULL, 0); /* an error state: the temporary file is removed */
}

tq_video_kind tq_video_get_kind(const tq_video *v)
{
    return v ? v->kind : (tq_video_kind)0;
}

const char *tq_video_path(const tq_video *v)
{
    return v ? v->path : "";
}

const char *tq_video_error(const tq_video *v)
{
    return v ? v->err : "";
}

long tq_video_frames(const tq_video *v)
{
    return v ? v->frames : 0;
}
