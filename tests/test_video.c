/* tinyq tests — video files (sim/video.h): GIF decoded back with giflib, MP4 through ffmpeg
 * (when installed), the GIF fallback without ffmpeg, unwritable paths, a dying ffmpeg. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <gif_lib.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tinyq/sim/racing.h"
#include "tinyq/sim/render.h"
#include "tinyq/sim/video.h"

enum { W = 96, H = 64 };

#include "util/env.h"
#include "util/skip.h"
#include "util/tmpdir.h"

typedef struct fixture {
    char dir[TQT_TMPDIR_CAP];
    char path[320];
    uint8_t frame[W * H * 3];
} fixture;

_Static_assert(offsetof(fixture, dir) == 0, "tqt_tmpdir_fixture_new writes dir first");

static int setup(void **state)
{
    return tqt_tmpdir_fixture_new(state, sizeof(fixture), "video");
}

/* Left half background green, right half road grey, a red box moving with k (the colours as
 * the 600x400 view shows them). */
static void make_frame(uint8_t *rgb, int k)
{
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            uint8_t *p = rgb + (y * W + x) * 3;
            int car = x >= 10 + 4 * k && x < 16 + 4 * k && y >= 20 && y < 40;
            p[0] = car ? 203 : 101;
            p[1] = car ? 0 : (x < W / 2 ? 203 : 101);
            p[2] = car ? 0 : 101;
        }
}

static long file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

static void test_gif_round_trip(void **state)
{
    fixture *f = *state;
    snprintf(f->path, sizeof f->path, "%s/run.gif", f->dir);
    tq_video_config cfg = tq_video_default_config(W, H);
    tq_video *v = NULL;
    char err[512];
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_get_kind(v), TQ_VIDEO_GIF);
    for (int k = 0; k < 5; k++) {
        make_frame(f->frame, k);
        assert_int_equal(tq_video_write(v, f->frame), TQ_OK);
    }
    assert_int_equal(tq_video_frames(v), 5);
    assert_int_equal(tq_video_close(v, err, sizeof err), TQ_OK);

    int e = 0;
    GifFileType *g = DGifOpenFileName(f->path, &e);
    assert_non_null(g);
    assert_int_equal(DGifSlurp(g), GIF_OK);
    assert_int_equal(g->ImageCount, 5);
    assert_int_equal(g->SWidth, W);
    assert_int_equal(g->SHeight, H);
    GraphicsControlBlock gcb;
    assert_int_equal(DGifSavedExtensionToGCB(g, 0, &gcb), GIF_OK);
    assert_int_equal(gcb.DelayTime, 2); /* 50 fps */
    const ColorMapObject *map = g->SColorMap;
    assert_non_null(map);
    /* the flat colours come back exactly, and the car moved */
    for (int k = 0; k < 5; k++) {
        make_frame(f->frame, k);
        const GifByteType *px = g->SavedImages[k].RasterBits;
        for (int i = 0; i < W * H; i++) {
            const GifColorType *c = &map->Colors[px[i]];
            assert_int_equal(c->Red, f->frame[3 * i]);
            assert_int_equal(c->Green, f->frame[3 * i + 1]);
            assert_int_equal(c->Blue, f->frame[3 * i + 2]);
        }
    }
    DGifCloseFile(g, &e);
}

/* What --video records: the env's 600x400 view (seed 0 after 60 gas steps). Its flat areas
 * (background, grass, road, kerbs, car, black HUD) come back exactly, so nearly every pixel
 * does; anti-aliased edges and the road shade sharing a bin are off by a little. */
static void test_gif_of_the_view(void **state)
{
    fixture *f = *state;
    tq_racing_config rc = tq_racing_default_config();
    tq_racing *env = NULL;
    char err[512];
    assert_int_equal(tq_racing_create(&env, &rc, err, sizeof err), TQ_OK);
    assert_int_equal(tq_racing_reset(env, 0, 1), TQ_OK);
    for (int i = 0; i < 60; i++)
        assert_int_equal(tq_racing_step_discrete(env, 3, NULL), TQ_OK);
    static uint8_t view[TQ_VIEW_W * TQ_VIEW_H * 3];
    assert_int_equal(tq_racing_render_view(env, view), TQ_OK);
    tq_racing_destroy(env);
    snprintf(f->path, sizeof f->path, "%s/view.gif", f->dir);
    tq_video_config cfg = tq_video_default_config(TQ_VIEW_W, TQ_VIEW_H);
    tq_video *v = NULL;
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_write(v, view), TQ_OK);
    assert_int_equal(tq_video_close(v, err, sizeof err), TQ_OK);
    int e = 0;
    GifFileType *g = DGifOpenFileName(f->path, &e);
    assert_non_null(g);
    assert_int_equal(DGifSlurp(g), GIF_OK);
    const GifByteType *px = g->SavedImages[0].RasterBits;
    long exact = 0, n = (long)TQ_VIEW_W * TQ_VIEW_H, bg = 0;
    for (long i = 0; i < n; i++) {
        const GifColorType *c = &g->SColorMap->Colors[px[i]];
        const uint8_t *p = view + 3 * i;
        exact += c->Red == p[0] && c->Green == p[1] && c->Blue == p[2];
        bg += p[0] == 101 && p[1] == 203 && p[2] == 101; /* the view's background */
    }
    DGifCloseFile(g, &e);
    printf("GIF of the view: %.2f %% of the pixels exact\n", 100.0 * (double)exact / (double)n);
    assert_true(bg > n / 10);          /* the colours assumed above are the view's */
    assert_true(exact > n * 90 / 100); /* measured 93.5 % (the shade: ~5 %); 12 % with the
                                          observation's colours in the palette */
}

static void test_mp4_through_ffmpeg(void **state)
{
    fixture *f = *state;
    if (!tq_video_have_program("ffmpeg"))
        tqt_skip("ffmpeg is not installed (tools/install-deps.sh demo)");
    snprintf(f->path, sizeof f->path, "%s/run.mp4", f->dir);
    tq_video_config cfg = tq_video_default_config(W, H);
    tq_video *v = NULL;
    char err[512];
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_get_kind(v), TQ_VIDEO_MP4);
    for (int k = 0; k < 10; k++) {
        make_frame(f->frame, k);
        assert_int_equal(tq_video_write(v, f->frame), TQ_OK);
    }
    assert_int_equal(tq_video_close(v, err, sizeof err), TQ_OK);
    assert_true(file_size(f->path) > 500);
    FILE *fp = fopen(f->path, "rb");
    char box[8];
    assert_int_equal(fread(box, 1, 8, fp), 8);
    fclose(fp);
    assert_memory_equal(box + 4, "ftyp", 4); /* an ISO media file */
}

/* Without ffmpeg the video becomes a GIF next to the requested path, or an error if asked. */
static void test_fallback_without_ffmpeg(void **state)
{
    fixture *f = *state;
    snprintf(f->path, sizeof f->path, "%s/run.mp4", f->dir);
    tq_video_config cfg = tq_video_default_config(W, H);
    cfg.ffmpeg = "/nonexistent/ffmpeg";
    tq_video *v = NULL;
    char err[512];
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_get_kind(v), TQ_VIDEO_GIF);
    char want[320];
    snprintf(want, sizeof want, "%s/run.gif", f->dir);
    assert_string_equal(tq_video_path(v), want);
    make_frame(f->frame, 0);
    assert_int_equal(tq_video_write(v, f->frame), TQ_OK);
    assert_int_equal(tq_video_close(v, err, sizeof err), TQ_OK);
    FILE *fp = fopen(want, "rb");
    assert_non_null(fp);
    char magic[6];
    assert_int_equal(fread(magic, 1, 6, fp), 6);
    fclose(fp);
    assert_memory_equal(magic, "GIF89a", 6);

    cfg.fallback_gif = 0;
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_ERR_UNSUPPORTED);
    assert_null(v);
    assert_non_null(strstr(err, "/nonexistent/ffmpeg"));
}

static void test_unwritable_path(void **state)
{
    fixture *f = *state;
    (void)f;
    tq_video_config cfg = tq_video_default_config(W, H);
    tq_video *v = NULL;
    char err[512];
    const char *paths[2] = {"/nonexistent-dir/run.gif", "/nonexistent-dir/run.mp4"};
    for (int i = 0; i < 2; i++) {
        assert_int_equal(tq_video_open(&v, paths[i], &cfg, err, sizeof err), TQ_ERR_IO);
        assert_null(v);
        assert_non_null(strstr(err, "/nonexistent-dir/run."));
    }
}

/* An encoder that exits at once: writes fail with an error, no SIGPIPE kills the test. */
static void test_encoder_dies(void **state)
{
    fixture *f = *state;
    if (!tq_video_have_program("false"))
        tqt_skip("no `false` program in PATH to stand in for a dying encoder");
    snprintf(f->path, sizeof f->path, "%s/dead.mp4", f->dir);
    tq_video_config cfg = tq_video_default_config(W, H);
    cfg.ffmpeg = "false";
    tq_video *v = NULL;
    char err[512];
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_OK);
    make_frame(f->frame, 0);
    tq_status st = TQ_OK;
    for (int k = 0; k < 200 && st == TQ_OK; k++) /* the socket buffer takes a few frames */
        st = tq_video_write(v, f->frame);
    tq_status cl = tq_video_close(v, err, sizeof err);
    assert_true(st == TQ_ERR_IO || cl == TQ_ERR_IO);
    assert_int_equal(cl, TQ_ERR_IO);
    assert_non_null(strstr(err, "dead.mp4"));
    assert_int_equal(access(f->path, F_OK), -1); /* no incomplete file left */
}

/* A GIF whose writing fails part-way (a 4 KB file size limit: EFBIG) is an error naming the
 * path at the write or at close, later writes fail too, the incomplete file is removed and
 * an earlier file at the path is kept. */
static void test_gif_write_fails(void **state)
{
    fixture *f = *state;
    snprintf(f->path, sizeof f->path, "%s/big.gif", f->dir);
    FILE *old_file = fopen(f->path, "w");
    assert_non_null(old_file);
    fputs("earlier", old_file);
    fclose(old_file);
    tq_video_config cfg = tq_video_default_config(W, H);
    tq_video *v = NULL;
    char err[512];
    struct rlimit old;
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
    struct rlimit lim = old;
    lim.rlim_cur = 4096;
    void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
    tq_status op = tq_video_open(&v, f->path, &cfg, err, sizeof err);
    tq_status st = TQ_OK, after = TQ_OK, cl = TQ_OK;
    if (op == TQ_OK) {
        for (int k = 0; k < 100 && st == TQ_OK; k++) {
            make_frame(f->frame, k);
            st = tq_video_write(v, f->frame);
        }
        if (st != TQ_OK)
            after = tq_video_write(v, f->frame);
        cl = tq_video_close(v, err, sizeof err);
    }
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, old_handler);
    assert_int_equal(op, TQ_OK);
    assert_true(st == TQ_ERR_IO || cl == TQ_ERR_IO);
    if (st != TQ_OK)
        assert_int_equal(after, TQ_ERR_IO);
    assert_int_equal(cl, TQ_ERR_IO);
    assert_non_null(strstr(err, "big.gif"));
    assert_int_equal(file_size(f->path), 7); /* "earlier" */
    DIR *d = opendir(f->dir);
    assert_non_null(d);
    for (struct dirent *de; (de = readdir(d)) != NULL;)
        if (strstr(de->d_name, ".tmp") != NULL)
            fail_msg("temporary file left: %s", de->d_name);
    closedir(d);
    unlink(f->path);
}

/* Two encoders at once (e.g. two environments recorded): the second must not inherit our end
 * of the first one's stdin, or closing the first never gives it EOF and close hangs. The
 * "encoder" is a script that reads its stdin to the end. */
static void test_two_encoders(void **state)
{
    fixture *f = *state;
    char prog[320], p1[320], p2[320];
    snprintf(prog, sizeof prog, "%s/enc.sh", f->dir);
    FILE *fp = fopen(prog, "w");
    assert_non_null(fp);
    fputs("#!/bin/sh\ncat >/dev/null\n", fp);
    fclose(fp);
    assert_int_equal(chmod(prog, 0755), 0);
    if (!tq_video_have_program("cat") || !tq_video_have_program("/bin/sh"))
        tqt_skip("no `cat` or /bin/sh to stand in for an encoder");
    snprintf(p1, sizeof p1, "%s/one.mp4", f->dir);
    snprintf(p2, sizeof p2, "%s/two.mp4", f->dir);
    tq_video_config cfg = tq_video_default_config(W, H);
    cfg.ffmpeg = prog;
    tq_video *a = NULL, *b = NULL;
    char err[512];
    assert_int_equal(tq_video_open(&a, p1, &cfg, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_open(&b, p2, &cfg, err, sizeof err), TQ_OK);
    make_frame(f->frame, 0);
    assert_int_equal(tq_video_write(a, f->frame), TQ_OK);
    assert_int_equal(tq_video_write(b, f->frame), TQ_OK);
    /* a hang here is the failure: SIGALRM ends the test binary (20 s, x TQ_TEST_SLOW) */
    alarm((unsigned)(20 * tqt_slow_factor()));
    assert_int_equal(tq_video_close(a, err, sizeof err), TQ_OK);
    assert_int_equal(tq_video_close(b, err, sizeof err), TQ_OK);
    alarm(0);
}

static void test_bad_config(void **state)
{
    fixture *f = *state;
    snprintf(f->path, sizeof f->path, "%s/bad.gif", f->dir);
    tq_video *v = NULL;
    char err[512];
    tq_video_config cfg = tq_video_default_config(95, 64); /* odd width */
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_non_null(strstr(err, "even"));
    cfg = tq_video_default_config(W, H);
    cfg.fps = 0;
    assert_int_equal(tq_video_open(&v, f->path, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_int_equal(tq_video_open(&v, NULL, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_int_equal(tq_video_open(NULL, f->path, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_int_equal(access(f->path, F_OK), -1);
    assert_int_equal(tq_video_write(NULL, f->frame), TQ_ERR_ARG);
    assert_int_equal(tq_video_close(NULL, err, sizeof err), TQ_OK);
    assert_string_equal(tq_video_error(NULL), "");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gif_round_trip),
        cmocka_unit_test(test_gif_of_the_view),
        cmocka_unit_test(test_mp4_through_ffmpeg),
        cmocka_unit_test(test_fallback_without_ffmpeg),
        cmocka_unit_test(test_unwritable_path),
        cmocka_unit_test(test_encoder_dies),
        cmocka_unit_test(test_bad_config),
        cmocka_unit_test(test_gif_write_fails),
        cmocka_unit_test(test_two_encoders),
    };
    return cmocka_run_group_tests(tests, setup, tqt_tmpdir_fixture_free);
}
