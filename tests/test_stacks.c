/* tinyq tests — `tinyq rollout --stacks FILE`: the network's observation stacks written by a
 * rollout, checked against the PPM observations of the same rollout (--frames) put through an
 * independent float version of the preprocessing (round half up of 0.299R+0.587G+0.114B in
 * double, crop rows 0..83, columns 6..89, /255), and the stack layout (step 0 repeats the reset
 * frame, every later stack shifts by one frame, oldest first). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include "tinyq/sim/image.h"
#include "util/program.h"
#include "util/slurp.h"
#include "util/tmpdir.h"

#define FRAME (84 * 84)
#define STACK (4 * FRAME)

/* `tinyq ARGS >/dev/null`, stderr into err (cap bytes) */
static int run_tinyq(const char *dir, const char *args, char *err, size_t cap)
{
    char *e = NULL;
    int rc = tqt_run_tinyq(dir, "", args, ">/dev/null", NULL, &e);
    snprintf(err, cap, "%s", e ? e : "");
    free(e);
    return rc;
}

static float *read_f32(const char *path, size_t *n)
{
    char *raw;
    long len = tqt_slurp_path(path, &raw);
    assert_true(len > 0 && len % 4 == 0);
    const uint8_t *b = (const uint8_t *)raw;
    float *v = malloc((size_t)len);
    assert_non_null(v);
    for (long i = 0; i < len / 4; i++) {
        uint32_t u = (uint32_t)b[4 * i] | (uint32_t)b[4 * i + 1] << 8 |
                     (uint32_t)b[4 * i + 2] << 16 | (uint32_t)b[4 * i + 3] << 24;
        memcpy(&v[i], &u, 4);
    }
    free(raw);
    *n = (size_t)len / 4;
    return v;
}

static void test_stacks_match_frames(void **state)
{
    (void)state;
    char dir[64], args[1024], err[4096], path[700];
    assert_int_equal(tqt_tmpdir_make(dir, sizeof dir, "stacks"), 0);
    /* 12 steps of the conformance actions of seed 0 */
    snprintf(path, sizeof path, "%s/actions.txt", dir);
    FILE *in = fopen("tests/data/conformance/seed_0/actions.txt", "r"), *out = fopen(path, "w");
    assert_non_null(in);
    assert_non_null(out);
    char line[64];
    for (int i = 0; i < 12 && fgets(line, sizeof line, in); i++)
        fputs(line, out);
    fclose(in);
    fclose(out);
    snprintf(args, sizeof args, "rollout --seed 0 --actions '%s/actions.txt' --frames '%s/f' "
             "--stacks '%s/s.f32'", dir, dir, dir);
    assert_int_equal(run_tinyq(dir, args, err, sizeof err), 0);
    snprintf(path, sizeof path, "%s/s.f32", dir);
    size_t n;
    float *s = read_f32(path, &n);
    assert_int_equal(n, (size_t)13 * STACK); /* the reset stack + one per step */
    static uint8_t rgb[96 * 96 * 3];
    static float frames[13][FRAME];
    for (int t = 0; t <= 12; t++) {
        int w, h;
        snprintf(path, sizeof path, "%s/f/obs_%d.ppm", dir, t);
        assert_int_equal(tq_image_read_ppm(path, rgb, sizeof rgb, &w, &h), 0);
        for (int r = 0; r < 84; r++)
            for (int c = 0; c < 84; c++) {
                const uint8_t *p = rgb + (r * 96 + c + 6) * 3;
                double g = floor(0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2] + 0.5 + 1e-9);
                frames[t][r * 84 + c] = (float)g / 255.0f;
            }
    }
    for (int t = 0; t <= 12; t++)
        for (int k = 0; k < 4; k++) {
            int src = t - 3 + k; /* oldest first; before the reset: the reset frame */
            if (src < 0)
                src = 0;
            if (memcmp(&s[(size_t)t * STACK + (size_t)k * FRAME], frames[src],
                       sizeof frames[src]) != 0)
                fail_msg("stack %d frame %d differs from observation %d", t, k, src);
        }
    free(s);
    /* an unwritable path: an error naming it, exit 1, nothing left behind */
    snprintf(args, sizeof args, "rollout --seed 0 --actions '%s/actions.txt' "
             "--stacks '%s/nodir/s.f32'", dir, dir);
    assert_int_equal(run_tinyq(dir, args, err, sizeof err), 1);
    assert_non_null(strstr(err, "tinyq rollout: "));
    assert_non_null(strstr(err, "nodir/s.f32"));
    /* a rollout that fails part-way (obs_3.ppm is a directory) leaves no stacks file and
     * keeps an earlier one as it was */
    snprintf(path, sizeof path, "%s/g/obs_3.ppm", dir);
    snprintf(args, sizeof args, "%s/g", dir);
    assert_int_equal(mkdir(args, 0777), 0);
    assert_int_equal(mkdir(path, 0777), 0);
    snprintf(path, sizeof path, "%s/old.f32", dir);
    out = fopen(path, "w");
    assert_non_null(out);
    fputs("old", out);
    fclose(out);
    snprintf(args, sizeof args, "rollout --seed 0 --actions '%s/actions.txt' --frames '%s/g' "
             "--stacks '%s'", dir, dir, path);
    assert_int_equal(run_tinyq(dir, args, err, sizeof err), 1);
    struct stat sb;
    assert_int_equal(stat(path, &sb), 0);
    assert_int_equal(sb.st_size, 3);
    tqt_tmpdir_remove(dir);
}

int main(int argc, char **argv)
{
    (void)argc;
    tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stacks_match_frames),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
