/* tinyq tests — still images (sim/image.h): PPM and PNG round trips, unwritable paths named
 * in the error, malformed PPMs rejected. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <signal.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tinyq/sim/image.h"

#include "util/slurp.h"
#include "util/tmpdir.h"

typedef struct fixture {
    char dir[TQT_TMPDIR_CAP];
    char path[320];
} fixture;

_Static_assert(offsetof(fixture, dir) == 0, "tqt_tmpdir_fixture_new writes dir first");

static int setup(void **state)
{
    return tqt_tmpdir_fixture_new(state, sizeof(fixture), "image");
}

static void pattern(uint8_t *rgb, int w, int h)
{
    for (int i = 0; i < w * h * 3; i++)
        rgb[i] = (uint8_t)(i * 7 + i / 5);
}

static void test_ppm_round_trip(void **state)
{
    fixture *f = *state;
    uint8_t a[5 * 3 * 3], b[5 * 3 * 3 + 8];
    pattern(a, 5, 3);
    snprintf(f->path, sizeof f->path, "%s/a.ppm", f->dir);
    assert_int_equal(tq_image_write_ppm(f->path, a, 5, 3), TQ_OK);
    int w = 0, h = 0;
    assert_int_equal(tq_image_read_ppm(f->path, b, sizeof b, &w, &h), TQ_OK);
    assert_int_equal(w, 5);
    assert_int_equal(h, 3);
    assert_memory_equal(a, b, sizeof a);
    /* header exactly "P6\n5 3\n255\n" (what Gymnasium's tooling and viewers expect) */
    FILE *fp = fopen(f->path, "rb");
    char head[12] = {0};
    assert_int_equal(fread(head, 1, 11, fp), 11);
    fclose(fp);
    assert_string_equal(head, "P6\n5 3\n255\n");
}

static void test_ppm_reader_rejects(void **state)
{
    fixture *f = *state;
    uint8_t buf[64];
    int w = 0, h = 0;
    snprintf(f->path, sizeof f->path, "%s/b.ppm", f->dir);
    tqt_spit_path(f->path, "P3\n1 1\n255\n1 2 3\n", 17);
    assert_int_equal(tq_image_read_ppm(f->path, buf, sizeof buf, &w, &h), TQ_ERR_FORMAT);
    tqt_spit_path(f->path, "P6\n2 2\n255\nabc", 14); /* truncated pixels */
    assert_int_equal(tq_image_read_ppm(f->path, buf, sizeof buf, &w, &h), TQ_ERR_FORMAT);
    tqt_spit_path(f->path, "P6\n1 1\n65535\nabcdef", 19); /* 16-bit */
    assert_int_equal(tq_image_read_ppm(f->path, buf, sizeof buf, &w, &h), TQ_ERR_FORMAT);
    tqt_spit_path(f->path, "P6\n# made by hand\n1 1\n255\nxyz", 29); /* comments are fine */
    assert_int_equal(tq_image_read_ppm(f->path, buf, sizeof buf, &w, &h), TQ_OK);
    assert_memory_equal(buf, "xyz", 3);
    tqt_spit_path(f->path, "P6\n4 4\n255\n", 11);
    assert_int_equal(tq_image_read_ppm(f->path, buf, 10, &w, &h), TQ_ERR_SIZE);
    snprintf(f->path, sizeof f->path, "%s/missing.ppm", f->dir);
    assert_int_equal(tq_image_read_ppm(f->path, buf, sizeof buf, &w, &h), TQ_ERR_IO);
    assert_int_equal(tq_image_read_ppm(NULL, buf, sizeof buf, &w, &h), TQ_ERR_ARG);
}

static void test_png_round_trip(void **state)
{
    fixture *f = *state;
    enum { W = 96, H = 96 };
    static uint8_t a[W * H * 3], b[W * H * 3];
    pattern(a, W, H);
    snprintf(f->path, sizeof f->path, "%s/a.png", f->dir);
    assert_int_equal(tq_image_write_png(f->path, a, W, H), TQ_OK);
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    assert_true(png_image_begin_read_from_file(&img, f->path));
    assert_int_equal(img.width, W);
    assert_int_equal(img.height, H);
    img.format = PNG_FORMAT_RGB;
    assert_true(png_image_finish_read(&img, NULL, b, W * 3, NULL));
    assert_memory_equal(a, b, sizeof a);
}

/* An unwritable output path is an error naming the path, for both formats. */
static void test_unwritable_path(void **state)
{
    (void)state;
    uint8_t px[3] = {1, 2, 3};
    char err[512];
    const char *bad = "/nonexistent-dir/frame.png";
    assert_int_equal(tq_image_write_png_err(bad, px, 1, 1, err, sizeof err), TQ_ERR_IO);
    assert_non_null(strstr(err, bad));
    assert_non_null(strstr(err, "No such file"));
    assert_int_equal(tq_image_write_ppm_err("/nonexistent-dir/f.ppm", px, 1, 1, err, sizeof err),
                     TQ_ERR_IO);
    assert_non_null(strstr(err, "/nonexistent-dir/f.ppm"));
    assert_int_equal(tq_image_write_ppm("/nonexistent-dir/f.ppm", px, 1, 1), TQ_ERR_IO);
}

/* A write that fails part-way (here: a 1 KB file size limit, EFBIG) is an error naming the
 * path, and leaves no truncated file behind: an earlier picture at the path is kept, no
 * temporary file remains. */
static void test_failed_write_leaves_no_file(void **state)
{
    fixture *f = *state;
    static uint8_t px[96 * 96 * 3];
    uint32_t x = 2463534242u; /* xorshift noise: the PNG cannot compress below the limit */
    for (size_t i = 0; i < sizeof px; i++) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        px[i] = (uint8_t)x;
    }
    struct rlimit old;
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
    struct rlimit lim = old;
    lim.rlim_cur = 1024;
    void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
    char err[512];
    snprintf(f->path, sizeof f->path, "%s/big.ppm", f->dir);
    assert_int_equal(tq_image_write_ppm(f->path, px, 1, 1), TQ_OK); /* the earlier picture */
    tq_status a = tq_image_write_ppm_err(f->path, px, 96, 96, err, sizeof err);
    uint8_t back[3];
    int bw = 0, bh = 0;
    tq_status a_kept = tq_image_read_ppm(f->path, back, sizeof back, &bw, &bh);
    char err2[512];
    char path2[sizeof f->path];
    snprintf(path2, sizeof path2, "%s/big.png", f->dir);
    tq_status b = tq_image_write_png_err(path2, px, 96, 96, err2, sizeof err2);
    int b_left = access(path2, F_OK) == 0;
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, old_handler);
    assert_int_equal(a, TQ_ERR_IO);
    assert_non_null(strstr(err, "big.ppm"));
    assert_int_equal(a_kept, TQ_OK);
    assert_int_equal(bw, 1);
    assert_int_equal(bh, 1);
    assert_memory_equal(back, px, 3);
    assert_int_equal(b, TQ_ERR_IO);
    assert_non_null(strstr(err2, "big.png"));
    assert_false(b_left);
    DIR *d = opendir(f->dir);
    assert_non_null(d);
    for (struct dirent *de; (de = readdir(d)) != NULL;)
        if (strstr(de->d_name, ".tmp") != NULL)
            fail_msg("temporary file left: %s", de->d_name);
    closedir(d);
}

/* Pictures get fopen's permissions (0666 less the umask) and the umask is left as it was:
 * the temporary file is created with O_EXCL and a mode, the umask never read by changing it. */
static void test_permissions_follow_umask(void **state)
{
    fixture *f = *state;
    const uint8_t px[3] = {1, 2, 3};
    mode_t old = umask(027);
    tq_status st = tq_image_write_png(f->path, px, 1, 1);
    mode_t now = umask(old);
    assert_int_equal(st, TQ_OK);
    assert_int_equal(now, 027);
    struct stat sb;
    assert_int_equal(stat(f->path, &sb), 0);
    assert_int_equal(sb.st_mode & 0777, 0640);
    umask(0);
    st = tq_image_write_ppm(f->path, px, 1, 1);
    umask(old);
    assert_int_equal(st, TQ_OK);
    assert_int_equal(stat(f->path, &sb), 0);
    assert_int_equal(sb.st_mode & 0777, 0666);
}

static void test_bad_arguments(void **state)
{
    fixture *f = *state;
    uint8_t px[3] = {0, 0, 0};
    char err[256];
    snprintf(f->path, sizeof f->path, "%s/c.ppm", f->dir);
    assert_int_equal(tq_image_write_ppm(f->path, NULL, 1, 1), TQ_ERR_ARG);
    assert_int_equal(tq_image_write_ppm(NULL, px, 1, 1), TQ_ERR_ARG);
    assert_int_equal(tq_image_write_png_err(f->path, px, 0, 1, err, sizeof err), TQ_ERR_ARG);
    assert_non_null(strstr(err, "size"));
    assert_int_equal(tq_image_write_png(f->path, px, 1, TQ_IMAGE_MAX_SIDE + 1), TQ_ERR_ARG);
    assert_int_equal(access(f->path, F_OK), -1); /* nothing created on bad arguments */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ppm_round_trip),
        cmocka_unit_test(test_ppm_reader_rejects),
        cmocka_unit_test(test_png_round_trip),
        cmocka_unit_test(test_unwritable_path),
        cmocka_unit_test(test_bad_arguments),
        cmocka_unit_test(test_failed_write_leaves_no_file),
        cmocka_unit_test(test_permissions_follow_umask),
    };
    return cmocka_run_group_tests(tests, setup, tqt_tmpdir_fixture_free);
}
