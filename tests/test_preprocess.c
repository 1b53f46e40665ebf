/* tinyq tests — preprocessing (eq. 13-15) on real CarRacing observations against an
 * independent computation of the paper's formula (double arithmetic, round half up), the crop
 * window, the stack and argument errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tinyq/preprocess.h"
#include "tinyq/sim/image.h"

/* the formula as the paper writes it, evaluated in double, rounded half up; an exact tie in
 * real arithmetic (299R+587G+114B = 1000k + 500) may come out a hair below .5 in binary
 * floating point, so values within 1e-9 of a tie count as the tie */
static int ref_gray(int r, int g, int b)
{
    double v = 0.299 * r + 0.587 * g + 0.114 * b;
    double f = floor(v);
    if (fabs(v - f - 0.5) < 1e-9)
        return (int)f + 1;
    return (int)floor(v + 0.5);
}

static void test_real_observations(void **state)
{
    (void)state;
    const char *seeds[] = {"0", "1", "2", "36"};
    const char *steps[] = {"0", "1", "50", "100"};
    static uint8_t rgb[96 * 96 * 3];
    uint8_t frame[TQ_PP_FRAME];
    long checked = 0, ties = 0;
    for (int s = 0; s < 4; s++)
        for (int k = 0; k < 4; k++) {
            char path[256];
            snprintf(path, sizeof path, "tests/data/conformance/seed_%s/obs_%s.ppm", seeds[s],
                     steps[k]);
            int w = 0, h = 0;
            assert_int_equal(tq_image_read_ppm(path, rgb, sizeof rgb, &w, &h), TQ_OK);
            assert_int_equal(w, 96);
            assert_int_equal(h, 96);
            assert_int_equal(tq_preprocess_frame(frame, rgb, 96, 96, 3), TQ_OK);
            for (int y = 0; y < 84; y++)
                for (int x = 0; x < 84; x++) {
                    const uint8_t *p = rgb + ((size_t)y * 96 + (size_t)x + 6) * 3;
                    int want = ref_gray(p[0], p[1], p[2]);
                    if ((299 * p[0] + 587 * p[1] + 114 * p[2]) % 1000 == 500)
                        ties++;
                    if (frame[y * 84 + x] != want)
                        fail_msg("%s: row %d col %d: %d, formula %d", path, y, x + 6,
                                 frame[y * 84 + x], want);
                    checked++;
                }
        }
    assert_int_equal(checked, 16L * 84 * 84);
    (void)ties;
}

/* every RGB triple of a coarse grid and the extremes */
static void test_gray_grid(void **state)
{
    (void)state;
    for (int r = 0; r < 256; r += 3)
        for (int g = 0; g < 256; g += 5)
            for (int b = 0; b < 256; b += 7)
                assert_int_equal(tq_gray_u8((uint8_t)r, (uint8_t)g, (uint8_t)b),
                                 ref_gray(r, g, b));
    assert_int_equal(tq_gray_u8(255, 255, 255), 255);
    assert_int_equal(tq_gray_u8(0, 0, 0), 0);
    /* a tie: 299*0 + 587*0 + 114*5 = 570 -> 0.57 -> 1; 587*... exact .5: r=0,g=0? use
     * 299*5 + 587*5 = 4430 + 114*... check a known tie by search */
    int found = 0;
    for (int r = 0; r < 256 && !found; r++)
        for (int g = 0; g < 256 && !found; g++)
            if ((299 * r + 587 * g) % 1000 == 500) {
                assert_int_equal(tq_gray_u8((uint8_t)r, (uint8_t)g, 0),
                                 (299 * r + 587 * g + 500) / 1000);
                assert_int_equal(tq_gray_u8((uint8_t)r, (uint8_t)g, 0),
                                 (int)((299 * r + 587 * g) / 1000) + 1); /* half goes up */
                found = 1;
            }
    assert_true(found);
}

/* the crop takes rows 0..83 and columns 6..89 (row 0 = top) */
static void test_crop_window(void **state)
{
    (void)state;
    static uint8_t rgb[96 * 96 * 3];
    for (int y = 0; y < 96; y++)
        for (int x = 0; x < 96; x++) {
            uint8_t v = (uint8_t)((y * 7 + x * 13) & 0xff);
            for (int c = 0; c < 3; c++)
                rgb[(y * 96 + x) * 3 + c] = v; /* gray pixel: gray == v */
        }
    uint8_t frame[TQ_PP_FRAME];
    assert_int_equal(tq_preprocess_frame(frame, rgb, 96, 96, 3), TQ_OK);
    for (int y = 0; y < 84; y++)
        for (int x = 0; x < 84; x++)
            assert_int_equal(frame[y * 84 + x], (uint8_t)((y * 7 + (x + 6) * 13) & 0xff));
}

static void test_stack(void **state)
{
    (void)state;
    static tq_frame_stack s;
    static uint8_t f[6][TQ_PP_FRAME];
    for (int k = 0; k < 6; k++)
        memset(f[k], 10 * (k + 1), TQ_PP_FRAME);
    f[0][5] = 255;
    tq_stack_reset(&s, f[0]);
    for (int k = 0; k < 4; k++)
        assert_memory_equal(s.frames[k], f[0], TQ_PP_FRAME);
    tq_stack_push(&s, f[1]);
    tq_stack_push(&s, f[2]);
    assert_memory_equal(s.frames[0], f[0], TQ_PP_FRAME);
    assert_memory_equal(s.frames[1], f[0], TQ_PP_FRAME);
    assert_memory_equal(s.frames[2], f[1], TQ_PP_FRAME);
    assert_memory_equal(s.frames[3], f[2], TQ_PP_FRAME);
    tq_stack_push(&s, f[3]);
    tq_stack_push(&s, f[4]);
    assert_memory_equal(s.frames[0], f[1], TQ_PP_FRAME); /* oldest first */
    assert_memory_equal(s.frames[3], f[4], TQ_PP_FRAME);
    static float x[4 * TQ_PP_FRAME];
    tq_stack_to_f32(x, &s);
    assert_true(x[0] == 20.0f / 255.0f);
    assert_true(x[3 * TQ_PP_FRAME + 7] == 50.0f / 255.0f);
    tq_stack_reset(&s, f[0]);
    tq_stack_to_f32(x, &s);
    assert_true(x[5] == 1.0f && x[TQ_PP_FRAME + 5] == 1.0f);
}

/* tq_frames_to_f32_reuse: every plane as tq_frames_to_f32 gives it, whether its frame is
 * copied from the previous input (s' after s: three shared, shifted by one; the same frame
 * twice, as at an episode's start) or converted (none shared) */
static void test_reuse(void **state)
{
    (void)state;
    static uint8_t f[6][TQ_PP_FRAME];
    static float prev[4 * TQ_PP_FRAME], got[4 * TQ_PP_FRAME], want[4 * TQ_PP_FRAME];
    for (int k = 0; k < 6; k++)
        for (size_t i = 0; i < TQ_PP_FRAME; i++)
            f[k][i] = (uint8_t)((i * 7 + (size_t)k * 61) % 256); /* every level, per frame */
    const uint8_t *cases[][2][4] = {
        {{f[0], f[1], f[2], f[3]}, {f[1], f[2], f[3], f[4]}},
        {{f[0], f[0], f[0], f[1]}, {f[0], f[0], f[1], f[2]}},
        {{f[0], f[1], f[2], f[3]}, {f[4], f[5], f[4], f[5]}},
        {{f[3], f[2], f[1], f[0]}, {f[0], f[1], f[2], f[3]}},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        tq_frames_to_f32(prev, cases[c][0]);
        tq_frames_to_f32(want, cases[c][1]);
        memset(got, 0xff, sizeof got);
        tq_frames_to_f32_reuse(got, cases[c][1], prev, cases[c][0]);
        assert_memory_equal(got, want, sizeof want);
    }
}

static void test_bad_args(void **state)
{
    (void)state;
    static uint8_t rgb[96 * 96 * 4];
    uint8_t frame[TQ_PP_FRAME];
    assert_int_equal(tq_preprocess_frame(frame, rgb, 96, 96, 4), TQ_ERR_ARG);
    assert_int_equal(tq_preprocess_frame(frame, rgb, 83, 96, 3), TQ_ERR_ARG);
    assert_int_equal(tq_preprocess_frame(frame, rgb, 96, 89, 3), TQ_ERR_ARG);
    assert_int_equal(tq_preprocess_frame(NULL, rgb, 96, 96, 3), TQ_ERR_ARG);
    assert_int_equal(tq_preprocess_frame(frame, rgb, 84, 90, 3), TQ_OK); /* smallest fit */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_real_observations),
        cmocka_unit_test(test_gray_grid),
        cmocka_unit_test(test_crop_window),
        cmocka_unit_test(test_stack),
        cmocka_unit_test(test_reuse),
        cmocka_unit_test(test_bad_args),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
