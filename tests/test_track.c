/* tinyq tests — CarRacing track generation against Gymnasium's reference data
 * (tests/data/conformance/seed_S/, copied from ../shared/conformance/carracing-v3/ and
 * kerbs.csv from tools/conformance/gen_kerbs.py). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/sim/track.h"

#define MAX_ROWS 400
#define MAX_COLS 10

/* Reads a CSV of numbers with one header line; returns the row count (fails the test on
 * a missing file or a malformed line). */
static size_t read_csv(const char *path, double rows[][MAX_COLS], size_t ncols)
{
    FILE *f = fopen(path, "r");
    if (!f)
        fail_msg("cannot open %s (run from the repository root)", path);
    char line[1024];
    assert_non_null(fgets(line, sizeof line, f)); /* header */
    size_t n = 0;
    while (fgets(line, sizeof line, f)) {
        assert_true(n < MAX_ROWS);
        char *s = line;
        for (size_t c = 0; c < ncols; c++) {
            char *end;
            rows[n][c] = strtod(s, &end);
            assert_true(end != s);
            s = (*end == ',') ? end + 1 : end;
        }
        n++;
    }
    fclose(f);
    return n;
}

static double rows[MAX_ROWS][MAX_COLS];
static tq_track trk;

typedef struct ref {
    unsigned seed;
    size_t n;
    size_t kerbs;
    int attempts;
} ref;

/* spec §14 table: seed -> N, kerb-flag count, attempts (seed 36's first attempt fails) */
static const ref refs[] = {{0, 319, 75, 1}, {1, 275, 55, 1}, {2, 335, 85, 1}, {36, 290, 61, 2}};

static void test_tracks_equal_gymnasium(void **state)
{
    (void)state;
    char path[256];
    for (size_t r = 0; r < sizeof refs / sizeof refs[0]; r++) {
        assert_int_equal(tq_track_generate_seed(&trk, refs[r].seed), TQ_OK);
        assert_int_equal(trk.n, refs[r].n);
        assert_int_equal(trk.n_kerbs, refs[r].kerbs);
        assert_int_equal(trk.attempts, refs[r].attempts);
        snprintf(path, sizeof path, "tests/data/conformance/seed_%u/track.csv", refs[r].seed);
        size_t n = read_csv(path, rows, 5);
        assert_int_equal(n, trk.n);
        for (size_t i = 0; i < n; i++) {
            /* float64 repr round-trips, so the same computation gives exactly these values */
            assert_true(rows[i][0] == (double)i);
            assert_true(rows[i][1] == trk.pts[i].alpha);
            assert_true(rows[i][2] == trk.pts[i].beta);
            assert_true(rows[i][3] == trk.pts[i].x);
            assert_true(rows[i][4] == trk.pts[i].y);
        }
    }
}

/* seeds without files: the spec §14 values (point 0 printed to 9 decimals) */
static void test_tracks_spec_table(void **state)
{
    (void)state;
    assert_int_equal(tq_track_generate_seed(&trk, 3), TQ_OK);
    assert_int_equal(trk.n, 271);
    assert_int_equal(trk.n_kerbs, 47);
    assert_float_equal(trk.pts[0].alpha, -0.247386651, 1e-9);
    assert_float_equal(trk.pts[0].beta, -0.129498589, 1e-9);
    assert_float_equal(trk.pts[0].x, 218.313814149, 1e-9);
    assert_float_equal(trk.pts[0].y, -51.552498613, 1e-9);
    assert_int_equal(tq_track_generate_seed(&trk, 42), TQ_OK);
    assert_int_equal(trk.n, 283);
    assert_int_equal(trk.n_kerbs, 63);
    assert_float_equal(trk.pts[0].beta, -1.313323598, 1e-9);
    assert_float_equal(trk.pts[0].x, 114.837428781, 1e-9);
}

/* reset() without a seed keeps consuming the stream: seed 0 then two more tracks */
static void test_unseeded_resets_continue_stream(void **state)
{
    (void)state;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 0);
    const size_t expect[3] = {319, 281, 323};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(tq_track_generate(&trk, &g), TQ_OK);
        assert_int_equal(trk.n, expect[k]);
    }
}

/* seed 36: the first attempt fails (glue check), the second continues the same stream */
static void test_seed36_first_attempt_fails(void **state)
{
    (void)state;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 36);
    int ok = 1;
    assert_int_equal(tq_track_attempt(&trk, &g, &ok), TQ_OK);
    assert_int_equal(ok, 0);
    assert_int_equal(tq_track_attempt(&trk, &g, &ok), TQ_OK);
    assert_int_equal(ok, 1);
    assert_int_equal(trk.n, 290);
    assert_float_equal(trk.pts[0].x, 137.944576937, 1e-9);
}

/* road.csv holds Box2D's float32 polygon, vertex order rotated by the convex hull step:
 * each stored polygon must be a cyclic rotation (either winding) of our quad in float32. */
static int quad_matches(double q[4][2], const double *r)
{
    for (int dir = -1; dir <= 1; dir += 2)
        for (int k = 0; k < 4; k++) {
            int all = 1;
            for (int j = 0; j < 4 && all; j++) {
                int v = ((k + dir * j) % 4 + 4) % 4;
                all = (float)q[v][0] == (float)r[2 * j] && (float)q[v][1] == (float)r[2 * j + 1];
            }
            if (all)
                return 1;
        }
    return 0;
}

static void test_tiles_equal_box2d_polygons(void **state)
{
    (void)state;
    char path[256];
    double q[4][2];
    for (size_t r = 0; r < sizeof refs / sizeof refs[0]; r++) {
        assert_int_equal(tq_track_generate_seed(&trk, refs[r].seed), TQ_OK);
        snprintf(path, sizeof path, "tests/data/conformance/seed_%u/road.csv", refs[r].seed);
        size_t n = read_csv(path, rows, 9);
        assert_int_equal(n, trk.n);
        for (size_t i = 0; i < n; i++) {
            assert_int_equal(tq_track_tile(&trk, i, q), TQ_OK);
            if (!quad_matches(q, &rows[i][1]))
                fail_msg("seed %u tile %zu differs from road.csv", refs[r].seed, i);
        }
    }
}

/* kerb flags and quads equal Gymnasium's road_poly kerb entries (float64, exact) */
static void test_kerbs_equal_gymnasium(void **state)
{
    (void)state;
    char path[256];
    double q[4][2];
    for (size_t r = 0; r < sizeof refs / sizeof refs[0]; r++) {
        assert_int_equal(tq_track_generate_seed(&trk, refs[r].seed), TQ_OK);
        snprintf(path, sizeof path, "tests/data/conformance/seed_%u/kerbs.csv", refs[r].seed);
        size_t n = read_csv(path, rows, 10);
        assert_int_equal(n, trk.n_kerbs);
        size_t row = 0;
        for (size_t i = 0; i < trk.n; i++) {
            int has = 0, red = 0;
            assert_int_equal(tq_track_kerb(&trk, i, q, &has, &red), TQ_OK);
            if (!has)
                continue;
            assert_true(row < n);
            assert_true(rows[row][0] == (double)i);
            assert_int_equal(red, (int)rows[row][1]);
            for (int v = 0; v < 4; v++) {
                assert_true(q[v][0] == rows[row][2 + 2 * v]);
                assert_true(q[v][1] == rows[row][3 + 2 * v]);
            }
            row++;
        }
        assert_int_equal(row, n);
    }
}

static void test_bad_arguments(void **state)
{
    (void)state;
    double q[4][2];
    int has, red, ok;
    tq_pcg64 g;
    tq_pcg64_seed(&g, 0);
    assert_int_equal(tq_track_generate_seed(&trk, 0), TQ_OK);
    assert_int_equal(tq_track_tile(&trk, trk.n, q), TQ_ERR_ARG);
    assert_int_equal(tq_track_kerb(&trk, trk.n, q, &has, &red), TQ_ERR_ARG);
    assert_int_equal(tq_track_tile(NULL, 0, q), TQ_ERR_ARG);
    assert_int_equal(tq_track_attempt(NULL, &g, &ok), TQ_ERR_ARG);
    assert_int_equal(tq_track_attempt(&trk, NULL, &ok), TQ_ERR_ARG);
    assert_int_equal(tq_track_generate(&trk, NULL), TQ_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tracks_equal_gymnasium),
        cmocka_unit_test(test_tracks_spec_table),
        cmocka_unit_test(test_unseeded_resets_continue_stream),
        cmocka_unit_test(test_seed36_first_attempt_fails),
        cmocka_unit_test(test_tiles_equal_box2d_polygons),
        cmocka_unit_test(test_kerbs_equal_gymnasium),
        cmocka_unit_test(test_bad_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
