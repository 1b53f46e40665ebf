/* tinyq tests — CarRacing-v3 environment: rewards, rules, errors, determinism, and agreement
 * with Gymnasium's trajectories (tests/data/conformance/seed_S/, Gymnasium 1.4.0 + pybox2d
 * 2.3.10). Physics only (render off) except the env.h adapter test; `tinyq track`/`rollout` exit
 * statuses and the rollout video after a failure. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tinyq/env.h"
#include "tinyq/rng.h"
#include "tinyq/sim/image.h"
#include "tinyq/sim/racing.h"
#include "util/tmpdir.h"
#include "util/program.h"
#include "util/pixels.h"

#define MAX_STEPS 1000

typedef struct ref_row {
    int action;
    double x, y, angle, vx, vy, reward;
    int tiles, terminated, truncated;
} ref_row;

static ref_row ref[MAX_STEPS];

/* trajectory.csv: step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated */
static size_t read_trajectory_file(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f)
        fail_msg("cannot open %s (run from the repository root)", path);
    char line[512];
    assert_non_null(fgets(line, sizeof line, f));
    size_t n = 0;
    int step;
    while (fgets(line, sizeof line, f)) {
        assert_true(n < MAX_STEPS);
        ref_row *r = &ref[n];
        int k = sscanf(line, "%d,%d,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%d", &step, &r->action, &r->x,
                       &r->y, &r->angle, &r->vx, &r->vy, &r->reward, &r->tiles, &r->terminated,
                       &r->truncated);
        assert_int_equal(k, 11);
        assert_int_equal(step, (int)n + 1);
        n++;
    }
    fclose(f);
    return n;
}

static size_t read_trajectory(unsigned seed)
{
    char path[256];
    snprintf(path, sizeof path, "tests/data/conformance/seed_%u/trajectory.csv", seed);
    return read_trajectory_file(path);
}

static tq_racing *make_env(int continuous, int fixed_lap_rule, int box2d23_limit)
{
    tq_racing_config c = tq_racing_default_config();
    c.render = 0;
    c.continuous = continuous;
    c.fixed_lap_rule = fixed_lap_rule;
    c.box2d23_limit = box2d23_limit;
    tq_racing *e = NULL;
    assert_int_equal(tq_racing_create(&e, &c, NULL, 0), TQ_OK);
    return e;
}

static const unsigned seeds[] = {0, 1, 2, 36};

/* The start tiles (rear wheels on tile 0, front on tile 1) are paid in the first step. */
static void test_first_step_reward(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    for (size_t s = 0; s < 4; s++) {
        read_trajectory(seeds[s]);
        assert_int_equal(tq_racing_reset(e, seeds[s], 1), TQ_OK);
        assert_int_equal(tq_racing_tiles_visited(e), 2);
        size_t n = tq_racing_get_track(e)->n;
        assert_true(tq_racing_total_reward(e) == 2000.0 / (double)n);
        tq_racing_outcome r;
        assert_int_equal(tq_racing_step_discrete(e, ref[0].action, &r), TQ_OK);
        assert_true(r.reward == 2000.0 / (double)n - 0.1);
        assert_true(r.reward == ref[0].reward); /* bit-equal to Gymnasium */
    }
    tq_racing_destroy(e);
}

/* Measured with Box2D 2.3's limit activation (box2d23_limit = 1), `python3
 * tools/conformance/compare.py`: hull position error vs Gymnasium <= 2.8e-5 m over all 300
 * steps of all four seeds (float32 rounding of ~220 m coordinates: 1 ulp = 1.5e-5 m), tile
 * counts and rewards equal at every step. Bounds assert that with a margin. */
static void test_trajectories_match_gymnasium(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    for (size_t s = 0; s < 4; s++) {
        size_t n = read_trajectory(seeds[s]);
        assert_int_equal(n, 300);
        assert_int_equal(tq_racing_reset(e, seeds[s], 1), TQ_OK);
        for (size_t i = 0; i < n; i++) {
            tq_racing_outcome r;
            tq_racing_hull h;
            assert_int_equal(tq_racing_step_discrete(e, ref[i].action, &r), TQ_OK);
            assert_int_equal(tq_racing_hull_state(e, &h), TQ_OK);
            double err = hypot(h.x - ref[i].x, h.y - ref[i].y);
            if (err > 2e-4)
                fail_msg("seed %u step %zu: position error %g m", seeds[s], i + 1, err);
            assert_float_equal(h.angle, ref[i].angle, 1e-5);
            assert_float_equal(h.vx, ref[i].vx, 2e-3);
            assert_float_equal(h.vy, ref[i].vy, 2e-3);
            assert_float_equal(r.reward, ref[i].reward, 1e-9);
            assert_int_equal(tq_racing_tiles_visited(e), ref[i].tiles);
            assert_int_equal(r.terminated, ref[i].terminated);
            assert_int_equal(r.truncated, ref[i].truncated);
        }
    }
    tq_racing_destroy(e);
}

/* A whole episode: 1000 random discrete actions (held 4 steps) on seed 0, Gymnasium run by
 * tools/conformance/gen_trajectory.py 0 1000 (numpy action seed 123), ending truncated by
 * TimeLimit. Measured: position error <= 1.3e-4 m, tiles and rewards equal at every step. */
static void test_full_episode_matches_gymnasium(void **state)
{
    (void)state;
    size_t n = read_trajectory_file("tests/data/racing/gym_random_seed_0/trajectory.csv");
    assert_int_equal(n, 1000);
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    for (size_t i = 0; i < n; i++) {
        tq_racing_outcome r;
        tq_racing_hull h;
        assert_int_equal(tq_racing_step_discrete(e, ref[i].action, &r), TQ_OK);
        assert_int_equal(tq_racing_hull_state(e, &h), TQ_OK);
        double err = hypot(h.x - ref[i].x, h.y - ref[i].y);
        if (err > 1e-3)
            fail_msg("step %zu: position error %g m", i + 1, err);
        assert_float_equal(r.reward, ref[i].reward, 1e-9);
        assert_int_equal(tq_racing_tiles_visited(e), ref[i].tiles);
        assert_int_equal(r.terminated, ref[i].terminated);
        assert_int_equal(r.truncated, ref[i].truncated);
    }
    assert_int_equal(ref[n - 1].truncated, 1);
    tq_racing_destroy(e);
}

/* Box2D 2.4's own speculative joint limit (box2d23_limit = 0) drifts as soon as a steered
 * wheel reaches 0.4 rad (seed 0 step 27). Measured: 0.088 m at step 50, 0.56 m at step 200 for
 * seed 0; tiles within one through step 100. This pins that the option switches solvers. */
static void test_native_24_limit_drifts(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 0);
    read_trajectory(0);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    for (size_t i = 0; i < 200; i++) {
        tq_racing_outcome r;
        tq_racing_hull h;
        assert_int_equal(tq_racing_step_discrete(e, ref[i].action, &r), TQ_OK);
        assert_int_equal(tq_racing_hull_state(e, &h), TQ_OK);
        double err = hypot(h.x - ref[i].x, h.y - ref[i].y);
        if (i + 1 == 10)
            assert_true(err < 1e-4);
        if (i + 1 == 50)
            assert_true(err > 0.01 && err < 0.5);
        if (i + 1 == 200)
            assert_true(err > 0.1 && err < 2.0);
        if (i < 100)
            assert_true(labs((long)tq_racing_tiles_visited(e) - ref[i].tiles) <= 1);
    }
    tq_racing_destroy(e);
}

/* Spec §14, continuous (0,1,0) on seed 0 (Gymnasium's own run; the numbers are printed by
 * `tools/conformance/dump_scene.py --full-gas`). */
static void test_continuous_full_gas_spec_values(void **state)
{
    (void)state;
    tq_racing *e = make_env(1, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    assert_float_equal(tq_racing_hull_mass(e), 7.06, 1e-3);
    const double a[3] = {0.0, 1.0, 0.0};
    double cum = 0.0;
    for (int i = 1; i <= 100; i++) {
        tq_racing_outcome r;
        tq_racing_hull h;
        tq_racing_wheel w0, w2;
        assert_int_equal(tq_racing_step_continuous(e, a, &r), TQ_OK);
        cum += r.reward;
        assert_int_equal(tq_racing_hull_state(e, &h), TQ_OK);
        assert_int_equal(tq_racing_wheel_state(e, 0, &w0), TQ_OK);
        assert_int_equal(tq_racing_wheel_state(e, 2, &w2), TQ_OK);
        if (i == 1) {
            assert_float_equal(r.reward, 6.169592, 1e-6);
            assert_float_equal(h.x, 220.38899, 1e-5);
            assert_float_equal(h.y, -52.11988, 1e-5);
            assert_float_equal(h.vx, 0.1948, 1e-4);
            assert_float_equal(h.vy, 2.1825, 1e-4);
            assert_float_equal(w2.omega, 7.30, 5e-3);
            assert_float_equal(w2.gas, 0.1, 1e-15); /* the gas ramp */
        }
        if (i == 10) {
            assert_float_equal(h.x, 220.4955, 1e-4);
            assert_float_equal(h.y, -50.8653, 1e-4);
            assert_float_equal(hypot(h.vx, h.vy), 10.51, 5e-3);
            assert_float_equal(w2.omega, 59.35, 5e-3);
            assert_float_equal(w0.omega, 14.04, 5e-3);
            assert_float_equal(w2.gas, 1.0, 1e-12);
        }
        if (i == 50) {
            assert_int_equal(tq_racing_tiles_visited(e), 9);
            assert_float_equal(cum, 23.213, 1e-3);
            assert_float_equal(h.vx, 3.83, 5e-3);
            assert_float_equal(h.vy, 45.37, 5e-3);
        }
        if (i == 100) {
            assert_int_equal(tq_racing_tiles_visited(e), 20);
            assert_float_equal(cum, 52.696, 1e-3);
        }
    }
    tq_racing_destroy(e);
}

/* Discrete actions are Gymnasium's mapping onto the continuous controls. */
static void test_discrete_equals_continuous_mapping(void **state)
{
    (void)state;
    const double cont[5][3] = {{0, 0, 0}, {0.6, 0, 0}, {-0.6, 0, 0}, {0, 0.2, 0}, {0, 0, 0.8}};
    tq_racing *d = make_env(0, 0, 1), *c = make_env(1, 0, 1);
    assert_int_equal(tq_racing_reset(d, 2, 1), TQ_OK);
    assert_int_equal(tq_racing_reset(c, 2, 1), TQ_OK);
    for (int i = 0; i < 120; i++) {
        int a = (i / 6 * 3 + 1) % 5; /* cycles through all actions, 6 steps each */
        tq_racing_outcome rd, rc;
        tq_racing_hull hd, hc;
        assert_int_equal(tq_racing_step_discrete(d, a, &rd), TQ_OK);
        assert_int_equal(tq_racing_step_continuous(c, cont[a], &rc), TQ_OK);
        tq_racing_hull_state(d, &hd);
        tq_racing_hull_state(c, &hc);
        assert_true(hd.x == hc.x && hd.y == hc.y && hd.angle == hc.angle);
        assert_true(rd.reward == rc.reward);
    }
    tq_racing_destroy(d);
    tq_racing_destroy(c);
}

/* Idle car: -0.1 per step after the first, truncated exactly at step 1000 (spec: -93.73). */
static void test_idle_rewards_and_truncation(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    double sum = 0.0;
    for (int i = 1; i <= 1000; i++) {
        tq_racing_outcome r;
        assert_int_equal(tq_racing_step_discrete(e, 0, &r), TQ_OK);
        sum += r.reward;
        if (i > 1)
            assert_float_equal(r.reward, -0.1, 1e-9);
        assert_int_equal(r.terminated, 0);
        assert_int_equal(r.truncated, i == 1000);
    }
    assert_float_equal(sum, -93.73, 5e-3);
    assert_int_equal(tq_racing_tiles_visited(e), 2);
    assert_int_equal(tq_racing_elapsed_steps(e), 1000);
    /* env.t accumulates 1/50 in double, reset step included */
    assert_float_equal(tq_racing_time(e), 1001 * 0.02, 1e-9);
    tq_racing_destroy(e);

    tq_racing_config c = tq_racing_default_config();
    c.render = 0;
    c.max_episode_steps = 7;
    assert_int_equal(tq_racing_create(&e, &c, NULL, 0), TQ_OK);
    assert_int_equal(tq_racing_reset(e, 1, 1), TQ_OK);
    tq_racing_outcome r;
    for (int i = 1; i <= 7; i++) {
        assert_int_equal(tq_racing_step_discrete(e, 3, &r), TQ_OK);
        assert_int_equal(r.truncated, i == 7);
    }
    tq_racing_destroy(e);
}

/* Full gas, no steering: the car leaves the playfield; that step is -100, terminated, not a
 * lap, and the running total keeps the -0.1 and the tiles. */
static void test_out_of_playfield(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    tq_racing_outcome r = {0};
    double sum = 0.0;
    int i;
    for (i = 1; i <= 1000; i++) {
        double before = tq_racing_total_reward(e);
        assert_int_equal(tq_racing_step_discrete(e, 3, &r), TQ_OK);
        sum += r.reward;
        if (r.terminated) {
            tq_racing_hull h;
            tq_racing_hull_state(e, &h);
            assert_true(fabs(h.x) > TQ_TRACK_PLAYFIELD || fabs(h.y) > TQ_TRACK_PLAYFIELD);
            assert_true(r.reward == -100.0);
            assert_int_equal(r.lap_finished, 0);
            assert_float_equal(tq_racing_total_reward(e), before - 0.1, 1e-9);
            break;
        }
        tq_racing_hull h;
        tq_racing_hull_state(e, &h);
        assert_true(fabs(h.x) <= TQ_TRACK_PLAYFIELD && fabs(h.y) <= TQ_TRACK_PLAYFIELD);
    }
    assert_true(i > 100 && i < 1000); /* measured: step 353 */
    assert_int_equal(r.truncated, 0);
    /* step rewards telescope to the total before the last step, then -100 */
    assert_float_equal(sum, tq_racing_total_reward(e) + 0.1 - 100.0, 1e-9);
    tq_racing_destroy(e);
}

/* Gymnasium's lap rule needs tile 0's first visit to come after 95 % of the tiles, which
 * never happens (the car starts on it). The corrected rule (PR #1670) fires when a wheel
 * comes back to tile 0: circle left right after the start with lap_complete_percent 0.01. */
static void test_lap_rules(void **state)
{
    (void)state;
    int ended_at[2] = {0, 0};
    for (int fixed = 0; fixed < 2; fixed++) {
        tq_racing_config c = tq_racing_default_config();
        c.render = 0;
        c.continuous = 1;
        c.fixed_lap_rule = fixed;
        c.lap_complete_percent = 0.01;
        c.max_episode_steps = 400;
        tq_racing *e = NULL;
        assert_int_equal(tq_racing_create(&e, &c, NULL, 0), TQ_OK);
        assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
        for (int i = 1; i <= 400; i++) {
            double a[3] = {0.0, 0.5, 0.0};
            if (i > 25) {
                a[0] = -1.0;
                a[1] = 0.1;
            }
            tq_racing_outcome r;
            assert_int_equal(tq_racing_step_continuous(e, a, &r), TQ_OK);
            if (r.terminated) {
                assert_int_equal(r.lap_finished, 1);
                ended_at[fixed] = i;
                break;
            }
        }
        tq_racing_destroy(e);
    }
    assert_int_equal(ended_at[0], 0);
    assert_true(ended_at[1] > 25 && ended_at[1] < 400);

    /* with lap_complete_percent 0, even the original rule fires on the reset-time visit */
    tq_racing_config c = tq_racing_default_config();
    c.render = 0;
    c.lap_complete_percent = 0.0;
    tq_racing *e = NULL;
    assert_int_equal(tq_racing_create(&e, &c, NULL, 0), TQ_OK);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    tq_racing_outcome r;
    assert_int_equal(tq_racing_step_discrete(e, 0, &r), TQ_OK);
    assert_int_equal(r.terminated, 1);
    assert_int_equal(r.lap_finished, 1);
    tq_racing_destroy(e);
}

/* Skid trails against Gymnasium's car.particles after a scripted brake/steer run (4 x gas 60,
 * brake 15, right 10, gas 30, brake 15, left 12 on seed 0): 30 trails kept, point counts,
 * all on grass (mud colour), and a trail starts with the current position twice (pybox2d's
 * live w.position). Numbers printed by `tools/conformance/dump_scene.py --trails`. */
static void test_skid_trails_match_gymnasium(void **state)
{
    (void)state;
    static const int npts[30] = {5, 5, 2, 30, 18, 2, 10, 10, 9,  9,  29, 29, 5,  5, 3,
                                 3, 30, 30, 7, 7, 10, 10, 9, 9, 29, 29, 5,  5,  3, 3};
    static const int seq[6][2] = {{3, 60}, {4, 15}, {1, 10}, {3, 30}, {4, 15}, {2, 12}};
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    for (int r = 0; r < 4; r++)
        for (int k = 0; k < 6; k++)
            for (int i = 0; i < seq[k][1]; i++)
                assert_int_equal(tq_racing_step_discrete(e, seq[k][0], NULL), TQ_OK);
    tq_scene s;
    assert_int_equal(tq_racing_scene(e, &s), TQ_OK);
    assert_int_equal(s.n_trails, 30);
    for (int t = 0; t < 30; t++) {
        assert_int_equal(s.trails[t].n_points, npts[t]);
        assert_true(s.trails[t].rgb[0] == 102 && s.trails[t].rgb[1] == 102 &&
                    s.trails[t].rgb[2] == 0);
        assert_true(s.trails[t].xy[0][0] == s.trails[t].xy[1][0]);
    }
    assert_float_equal(s.trails[29].xy[0][0], 236.3063, 1e-3);
    assert_float_equal(s.trails[29].xy[0][1], 76.8302, 1e-3);
    assert_float_equal(s.trails[29].xy[2][0], 236.3306, 1e-3);
    assert_float_equal(s.hull_x, 235.5187, 1e-3);
    assert_float_equal(s.hull_y, 78.9400, 1e-3);
    tq_racing_destroy(e);
}

/* Touched tiles lose their i%3 shade (wheels and hull, begin and end). */
static void test_tile_recolour(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    tq_scene s;
    assert_int_equal(tq_racing_scene(e, &s), TQ_OK);
    /* draw list: tile 0, (kerb 0), tile 1, ... ; seed 0 has no kerb on tiles 0..2 */
    assert_true(s.n_road > 3);
    assert_true(s.road[0].rgb[0] == 102.0 && s.road[1].rgb[0] == 102.0); /* touched */
    assert_float_equal(s.road[2].rgb[0], 102.0 + 0.01 * 2 * 255, 1e-12);  /* untouched */
    assert_float_equal(s.road[4].rgb[0], 102.0 + 0.01 * 1 * 255, 1e-12);
    assert_true(s.bg_rgb[1] == 204.0 && s.grass_rgb[1] == 230.0);
    tq_racing_destroy(e);
}

static void test_invalid_actions(void **state)
{
    (void)state;
    tq_racing *d = make_env(0, 0, 1), *c = make_env(1, 0, 1);
    tq_racing_outcome r;
    const double ok[3] = {0, 0, 0};
    assert_int_equal(tq_racing_step_discrete(d, 0, &r), TQ_ERR_STATE); /* before reset */
    assert_int_equal(tq_racing_step_continuous(c, ok, &r), TQ_ERR_STATE);
    assert_int_equal(tq_racing_reset(d, 0, 0), TQ_ERR_STATE); /* never seeded */
    assert_int_equal(tq_racing_reset(d, 0, 1), TQ_OK);
    assert_int_equal(tq_racing_reset(c, 0, 1), TQ_OK);
    tq_racing_hull h0, h1;
    tq_racing_hull_state(d, &h0);
    const int bad[] = {5, 7, -1, 1000000};
    for (size_t i = 0; i < 4; i++)
        assert_int_equal(tq_racing_step_discrete(d, bad[i], &r), TQ_ERR_ARG);
    assert_int_equal(tq_racing_step_continuous(d, ok, &r), TQ_ERR_UNSUPPORTED);
    assert_int_equal(tq_racing_step_discrete(c, 0, &r), TQ_ERR_UNSUPPORTED);
    const double nonfinite[3] = {NAN, INFINITY, -INFINITY};
    for (int k = 0; k < 3; k++)
        for (int v = 0; v < 3; v++) {
            double a[3] = {0, 0, 0};
            a[k] = nonfinite[v];
            assert_int_equal(tq_racing_step_continuous(c, a, &r), TQ_ERR_RANGE);
        }
    assert_int_equal(tq_racing_step_continuous(c, NULL, &r), TQ_ERR_ARG);
    /* nothing moved */
    tq_racing_hull_state(d, &h1);
    assert_true(memcmp(&h0, &h1, sizeof h0) == 0);
    assert_int_equal(tq_racing_elapsed_steps(d), 0);
    assert_int_equal(tq_racing_elapsed_steps(c), 0);
    assert_int_equal(tq_racing_wheel_state(d, 4, &(tq_racing_wheel){0}), TQ_ERR_ARG);
    tq_racing_destroy(d);
    tq_racing_destroy(c);

    tq_racing_config cfg = tq_racing_default_config();
    tq_racing *e = NULL;
    char err[128];
    cfg.lap_complete_percent = NAN;
    assert_int_equal(tq_racing_create(&e, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_null(e);
    assert_true(err[0] != '\0');
    cfg.lap_complete_percent = 1.5;
    assert_int_equal(tq_racing_create(&e, &cfg, err, sizeof err), TQ_ERR_ARG);
    cfg = tq_racing_default_config();
    cfg.max_episode_steps = -1;
    assert_int_equal(tq_racing_create(&e, &cfg, err, sizeof err), TQ_ERR_ARG);
    assert_int_equal(tq_racing_create(NULL, &cfg, err, sizeof err), TQ_ERR_ARG);
}

/* FNV-1a over the bytes of each step's hull state, reward and tile count */
static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++) {
        h ^= b[i];
        h *= 0x100000001b3ULL;
    }
    return h;
}

/* 400 steps of seeded random discrete actions on seed s */
static uint64_t run_hash(tq_racing *e, unsigned s)
{
    tq_rng rng;
    tq_rng_seed(&rng, 1234, 5);
    uint64_t h = 0xcbf29ce484222325ULL;
    assert_int_equal(tq_racing_reset(e, s, 1), TQ_OK);
    for (int i = 0; i < 400; i++) {
        tq_racing_outcome r;
        tq_racing_hull hs;
        assert_int_equal(tq_racing_step_discrete(e, (int)tq_rng_below(&rng, 5), &r), TQ_OK);
        tq_racing_hull_state(e, &hs);
        size_t tiles = tq_racing_tiles_visited(e);
        h = fnv(h, &hs, sizeof hs);
        h = fnv(h, &r.reward, sizeof r.reward);
        h = fnv(h, &tiles, sizeof tiles);
    }
    return h;
}

/* Same seed and actions -> identical run, also after other episodes in the same env (the
 * Box2D world is recreated at each reset), and pinned across builds by a hash. */
static void test_determinism(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    uint64_t first = run_hash(e, 3);
    run_hash(e, 5);
    run_hash(e, 36);
    for (int k = 0; k < 3; k++)
        assert_true(run_hash(e, 3) == first);
    tq_racing *f = make_env(0, 0, 1);
    assert_true(run_hash(f, 3) == first);
    tq_racing_destroy(f);
    tq_racing_destroy(e);
    /* pinned with Debian's libbox2d 2.4.1 on x86-64; a change here means the physics or
     * the rules changed */
    printf("determinism hash: 0x%016llx\n", (unsigned long long)first);
    assert_true(first == 0xd605148567802be3ULL);
}

/* reset() without a seed continues the stream: same tracks as Gymnasium (319, 281, 323;
 * `tools/conformance/dump_scene.py --unseeded`). */
static void test_unseeded_reset_continues_stream(void **state)
{
    (void)state;
    tq_racing *e = make_env(0, 0, 1);
    assert_int_equal(tq_racing_reset(e, 0, 1), TQ_OK);
    assert_int_equal(tq_racing_get_track(e)->n, 319);
    assert_int_equal(tq_racing_reset(e, 0, 0), TQ_OK);
    assert_int_equal(tq_racing_get_track(e)->n, 281);
    assert_int_equal(tq_racing_reset(e, 0, 0), TQ_OK);
    assert_int_equal(tq_racing_get_track(e)->n, 323);
    tq_racing_destroy(e);
}

/* domain_randomize: 3+3 uniforms and integers(3) before the track, values from Gymnasium
 * (make("CarRacing-v3", domain_randomize=True), reset(seed=0), then reset() twice; printed
 * by `tools/conformance/dump_scene.py --randomize`). */
static void test_domain_randomize(void **state)
{
    (void)state;
    tq_racing_config c = tq_racing_default_config();
    c.render = 0;
    c.domain_randomize = 1;
    tq_racing *e = NULL;
    assert_int_equal(tq_racing_create(&e, &c, NULL, 0), TQ_OK);
    const double road0[3] = {133.76195433750541, 56.65520989041276, 8.604440026600885};
    const double bg0[3] = {3.47080346099111, 170.78675023205722, 191.67867122832155};
    const size_t n[3] = {267, 273, 306};
    const double grass_b[3] = {84.95588636252093, 214.75902501115758, 0};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(tq_racing_reset(e, 0, k == 0), TQ_OK);
        assert_int_equal(tq_racing_get_track(e)->n, n[k]);
        tq_scene s;
        assert_int_equal(tq_racing_scene(e, &s), TQ_OK);
        if (k == 0) {
            for (int ch = 0; ch < 3; ch++) {
                assert_true(s.road[0].rgb[ch] == road0[ch]); /* tile 0: touched, road colour */
                assert_true(s.bg_rgb[ch] == bg0[ch]);
            }
            assert_true(s.grass_rgb[1] == bg0[1] + 20); /* integers(3) picked green */
        } else {
            assert_true(s.grass_rgb[2] == grass_b[k - 1]); /* k=1: none (+0), k=2: blue */
        }
    }
    /* options["randomize"] = False: colours kept, no draws, so seed 0's usual track */
    tq_racing_reset_options opt = tq_racing_reset_default_options();
    assert_int_equal(opt.randomize, 1);
    assert_int_equal(opt.use_seed, 0);
    opt.use_seed = 1;
    opt.seed = 0;
    opt.randomize = 0;
    assert_int_equal(tq_racing_reset_opt(e, &opt), TQ_OK);
    assert_int_equal(tq_racing_get_track(e)->n, 319);
    tq_scene s;
    assert_int_equal(tq_racing_scene(e, &s), TQ_OK);
    assert_true(s.grass_rgb[2] == grass_b[1]);
    assert_int_equal(tq_racing_reset_opt(e, NULL), TQ_ERR_ARG);
    tq_racing_destroy(e);
}

/* End to end, env + renderer: observations along the conformance runs vs Gymnasium's frames
 * (obs_<step>.ppm, copied by the renderer's tests). Issue 4 asks for a mean absolute
 * difference of at most 4 levels per channel on the playfield rows 0..83; measured per
 * channel: R and B 0.05-0.17, G 0.19-0.87 (anti-aliased edges, largest in the zoomed-out
 * first frames). The bound of 1 leaves room for that, not for a misplaced car or road; and
 * per frame at most 4 playfield pixels may be more than 40 levels off (measured 0 to 3, on the
 * car's outline), which a missing object exceeds. */
static void test_observations_match_gymnasium(void **state)
{
    (void)state;
    tq_racing_config c = tq_racing_default_config();
    tq_racing *e = NULL;
    char err[256];
    tq_status st = tq_racing_create(&e, &c, err, sizeof err);
    if (st != TQ_OK)
        fail_msg("renderer unavailable: %s: %s", tq_status_str(st), err);
    static uint8_t frame[TQ_RACING_OBS_BYTES];
    tqt_obj_counts objs;
    memset(&objs, 0, sizeof objs);
    static const int car[4] = {42, 60, 55, 80}; /* the car's window once fully zoomed */
    char far_msg[160] = "";
    const int check[6] = {0, 1, 50, 100, 200, 299};
    for (size_t si = 0; si < 4; si++) {
        read_trajectory(seeds[si]);
        assert_int_equal(tq_racing_reset(e, seeds[si], 1), TQ_OK);
        int next = 0;
        for (int stp = 0; stp <= 299; stp++) {
            if (stp > 0)
                assert_int_equal(tq_racing_step_discrete(e, ref[stp - 1].action, NULL), TQ_OK);
            if (stp != check[next])
                continue;
            next++;
            char path[256];
            int w = 0, h = 0;
            snprintf(path, sizeof path, "tests/data/conformance/seed_%u/obs_%d.ppm", seeds[si],
                     stp);
            assert_int_equal(tq_image_read_ppm(path, frame, sizeof frame, &w, &h), TQ_OK);
            assert_int_equal(w, 96);
            assert_int_equal(h, 96);
            const uint8_t *obs = tq_racing_obs(e);
            double mad[3];
            tqt_mad_rows(mad, obs, frame, 96, 0, 84);
            for (int ch = 0; ch < 3; ch++) {
                if (mad[ch] > 1.0)
                    fail_msg("seed %u step %d channel %d: playfield MAD %.3f", seeds[si], stp,
                             ch, mad[ch]);
            }
            long far = tqt_far_pixels(obs, frame, 96, 0, 84, 40);
            tqt_obj_count(&objs, obs, frame, 96, 0, 84, tq_racing_time(e) >= 1.0 ? car : NULL);
            printf("seed %2u step %3d: playfield MAD R %.2f G %.2f B %.2f, %ld px > 40 off\n",
                   seeds[si], stp, mad[0], mad[1], mad[2], far);
            if (far > 4 && far_msg[0] == '\0')
                snprintf(far_msg, sizeof far_msg, "seed %u step %d: %ld playfield pixels more "
                         "than 40 levels off (bound 4)", seeds[si], stp, far);
        }
    }
    tq_racing_destroy(e);
    /* each kind of object where Gymnasium draws it (tests/test_render.c has the details;
     * measured 0.87 to 1.00) */
    static const long min_ref[TQT_OBJ_N] = {0, 10000, 10000, 10000, 20, 20, 50, 20};
    char msg[256];
    int bad_objs = tqt_obj_check(&objs, "rollout", min_ref, 0.8, msg, sizeof msg);
    if (far_msg[0] != '\0' || bad_objs)
        fail_msg("%s%s%s", far_msg, far_msg[0] && bad_objs ? "; " : "", bad_objs ? msg : "");
}

/* obs_osmesa: the env's observations through OSMesa's GL pass are the software rasterizer's
 * up to edge sampling (the renderer's test_gl_matches_software: within 0.25 levels per
 * channel). */
static void test_observations_through_gl(void **state)
{
    (void)state;
    tq_racing_config c = tq_racing_default_config();
    tq_racing *sw = NULL, *gl = NULL;
    char err[256];
    assert_int_equal(tq_racing_create(&sw, &c, err, sizeof err), TQ_OK);
    c.obs_osmesa = 1;
    assert_int_equal(tq_racing_create(&gl, &c, err, sizeof err), TQ_OK);
    assert_int_equal(tq_racing_reset(sw, 1, 1), TQ_OK);
    assert_int_equal(tq_racing_reset(gl, 1, 1), TQ_OK);
    int differ = 0;
    for (int i = 0; i < 60; i++) {
        assert_int_equal(tq_racing_step_discrete(sw, 3, NULL), TQ_OK);
        assert_int_equal(tq_racing_step_discrete(gl, 3, NULL), TQ_OK);
        double d[3];
        tqt_mad_rows(d, tq_racing_obs(sw), tq_racing_obs(gl), 96, 0, 96);
        for (int ch = 0; ch < 3; ch++)
            assert_true(d[ch] <= 0.25);
        differ |= memcmp(tq_racing_obs(sw), tq_racing_obs(gl), TQ_RACING_OBS_BYTES) != 0;
    }
    assert_true(differ); /* really the other rasterizer */
    tq_racing_destroy(sw);
    tq_racing_destroy(gl);
}

/* The generic env.h view with the renderer: same rewards as the direct API, observation. */
static void test_env_adapter_with_render(void **state)
{
    (void)state;
    tq_racing_config c = tq_racing_default_config();
    tq_racing *e = NULL;
    char err[256];
    tq_status st = tq_racing_create(&e, &c, err, sizeof err);
    if (st != TQ_OK)
        fail_msg("renderer unavailable: %s: %s", tq_status_str(st), err);
    tq_env env;
    tq_racing_as_env(e, &env);
    assert_int_equal(env.n_actions, 5);
    assert_int_equal(env.action_dim, 0);
    assert_int_equal(env.obs_h * env.obs_w * env.obs_c, TQ_RACING_OBS_BYTES);
    static uint8_t obs[TQ_RACING_OBS_BYTES];
    assert_int_equal(env.reset(env.self, 0, 1, obs), TQ_OK);
    assert_ptr_equal(env.observation(env.self), tq_racing_obs(e));
    assert_memory_equal(obs, tq_racing_obs(e), sizeof obs);
    unsigned long sum = 0;
    for (size_t i = 0; i < sizeof obs; i++)
        sum += obs[i];
    assert_true(sum > 0); /* drawn; pixel fidelity is the renderer's test */
    tq_env_step r;
    const double cont[3] = {0, 0, 0};
    assert_int_equal(env.step_continuous(env.self, cont, obs, &r), TQ_ERR_UNSUPPORTED);
    assert_int_equal(env.step_discrete(env.self, 9, obs, &r), TQ_ERR_ARG);
    assert_int_equal(env.step_discrete(env.self, 3, obs, &r), TQ_OK);
    assert_true(r.reward == 2000.0 / 319.0 - 0.1);
    assert_int_equal(r.terminated, 0);
    assert_int_equal(r.truncated, 0);
    assert_string_equal(tq_racing_error(e), ""); /* no renderer failure */
    assert_string_equal(tq_racing_error(NULL), "");
    tq_racing_destroy(e);

    /* physics-only env: no observation to hand out */
    tq_racing *p = make_env(0, 0, 1);
    tq_racing_as_env(p, &env);
    assert_int_equal(env.obs_h, 0);
    assert_int_equal(env.reset(env.self, 0, 1, obs), TQ_ERR_UNSUPPORTED);
    assert_int_equal(env.reset(env.self, 0, 1, NULL), TQ_OK);
    assert_null(env.observation(env.self));
    tq_racing_destroy(p);
}

/* ---- the `tinyq track` and `tinyq rollout` commands ------------------------------------ */

/* Runs `tinyq ARGS >out` (out: a path, quoted if needed); returns the exit status, stderr in
 * err (tests/util/program.h). */
static int run_tinyq(const char *dir, const char *args, const char *out, char *err, size_t cap)
{
    char to[700];
    snprintf(to, sizeof to, ">%s", out);
    char *e = NULL;
    int rc = tqt_run_tinyq(dir, "", args, to, NULL, &e);
    assert_non_null(e);
    snprintf(err, cap, "%s", e);
    free(e);
    assert_true(rc >= 0);
    return rc;
}

static void test_commands(void **state)
{
    (void)state;
    char dir[256], args[1024], err[4096], path[600];
    assert_int_equal(tqt_tmpdir_make(dir, sizeof dir, "racing_cli"), 0);
    assert_int_equal(run_tinyq(dir, "track --help", "/dev/null", err, sizeof err), 0);
    assert_int_equal(run_tinyq(dir, "rollout --help", "/dev/null", err, sizeof err), 0);
    assert_int_equal(run_tinyq(dir, "track --seed 1 --bogus", "/dev/null", err, sizeof err), 2);
    assert_non_null(strstr(err, "bogus"));
    assert_int_equal(run_tinyq(dir, "rollout --bogus", "/dev/null", err, sizeof err), 2);
    assert_non_null(strstr(err, "bogus"));
    /* every message starts with "tinyq <command>: " and names what is wrong */
    static const struct {
        const char *args, *want;
    } bad[] = {
        {"track --seed 1 --bogus", "tinyq track: unrecognized option '--bogus'"},
        {"track", "tinyq track: missing --seed S"},
        {"track --seed 1 extra", "tinyq track: unexpected argument 'extra'"},
        {"rollout --bogus", "tinyq rollout: unrecognized option '--bogus'"},
        {"rollout --seed 1", "tinyq rollout: missing --actions FILE"},
        {"rollout --actions x", "tinyq rollout: missing --seed S"},
        {"rollout --seed 1 --actions x extra", "tinyq rollout: unexpected argument 'extra'"},
        {"rollout --seed 1 --actions", "tinyq rollout: option '--actions' requires an argument"},
        {"rollout --seed 1 --actions x --renderer gl",
         "tinyq rollout: invalid value for --renderer: 'gl' (expected soft or osmesa)"},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        assert_int_equal(run_tinyq(dir, bad[k].args, "/dev/null", err, sizeof err), 2);
        if (strncmp(err, bad[k].want, strlen(bad[k].want)) != 0)
            fail_msg("tinyq %s: stderr begins \"%.80s\", expected \"%s\"", bad[k].args, err,
                     bad[k].want);
    }
    /* `tinyq track` prints Gymnasium's track: same header, same numbers (ours %.17g, theirs
     * repr, so compared as doubles), seed 36 (first attempt fails) */
    snprintf(path, sizeof path, "'%s/track.csv'", dir);
    assert_int_equal(run_tinyq(dir, "track --seed 36", path, err, sizeof err), 0);
    snprintf(path, sizeof path, "%s/track.csv", dir);
    FILE *ours = fopen(path, "r");
    FILE *theirs = fopen("tests/data/conformance/seed_36/track.csv", "r");
    assert_non_null(ours);
    assert_non_null(theirs);
    char la[512], lb[512];
    size_t lines = 0;
    while (fgets(lb, sizeof lb, theirs)) {
        assert_non_null(fgets(la, sizeof la, ours));
        if (lines++ == 0) {
            assert_string_equal(la, lb);
            continue;
        }
        char *pa = la, *pb = lb;
        for (int k = 0; k < 5; k++) {
            char *ea, *eb;
            double va = strtod(pa, &ea), vb = strtod(pb, &eb);
            assert_true(ea != pa && eb != pb);
            if (va != vb)
                fail_msg("track line %zu field %d: %.17g, Gymnasium %.17g", lines, k, va, vb);
            pa = ea + (*ea == ',');
            pb = eb + (*eb == ',');
        }
    }
    assert_null(fgets(la, sizeof la, ours));
    assert_int_equal(lines, 291); /* header + N = 290 */
    fclose(ours);
    fclose(theirs);
    /* results that cannot be written are a failure, not a silent success */
    if (access("/dev/full", W_OK) == 0) {
        assert_int_equal(run_tinyq(dir, "track --seed 1", "/dev/full", err, sizeof err), 1);
        assert_non_null(strstr(err, "stdout"));
    }
    /* a rollout that fails part-way (obs_3.ppm is a directory) does not claim a video and
     * leaves none behind: an earlier file at the video's path is kept */
    snprintf(path, sizeof path, "%s/run.gif", dir);
    FILE *old = fopen(path, "w");
    assert_non_null(old);
    fputs("earlier", old);
    fclose(old);
    snprintf(path, sizeof path, "%s/obs_3.ppm", dir);
    assert_int_equal(system((snprintf(args, sizeof args, "mkdir '%s'", path), args)), 0);
    snprintf(args, sizeof args,
             "rollout --seed 0 --actions tests/data/conformance/seed_0/actions.txt "
             "--frames '%s' --video '%s/run.gif'",
             dir, dir);
    assert_int_equal(run_tinyq(dir, args, "/dev/null", err, sizeof err), 1);
    assert_non_null(strstr(err, "obs_3.ppm"));
    assert_null(strstr(err, "wrote"));
    assert_non_null(strstr(err, "not written"));
    snprintf(path, sizeof path, "%s/run.gif", dir);
    char back[16] = "";
    old = fopen(path, "r");
    assert_non_null(old);
    assert_non_null(fgets(back, sizeof back, old));
    fclose(old);
    assert_string_equal(back, "earlier");
    /* stdout closed early (`| head`): no SIGPIPE death mid-video, the video is discarded */
    snprintf(args, sizeof args,
             "rollout --seed 0 --actions tests/data/conformance/seed_0/actions.txt --video "
             "'%s/piped.gif'", dir);
    char *perr = NULL;
    assert_int_equal(tqt_run_tinyq(dir, "", args, "| head -c 10 >/dev/null", NULL, &perr), 0);
    snprintf(path, sizeof path, "%s/piped.gif", dir);
    assert_int_equal(access(path, F_OK), -1);
    assert_non_null(perr);
    snprintf(err, sizeof err, "%s", perr);
    free(perr);
    assert_non_null(strstr(err, "stdout"));
    assert_non_null(strstr(err, "not written"));
    /* the same without the obstacle: the video is written and reported */
    snprintf(path, sizeof path, "%s/run.gif", dir);
    snprintf(args, sizeof args,
             "rollout --seed 0 --actions tests/data/conformance/seed_0/actions.txt "
             "--max-steps 5 --video '%s/run.gif'",
             dir);
    assert_int_equal(run_tinyq(dir, args, "/dev/null", err, sizeof err), 0);
    assert_non_null(strstr(err, "wrote"));
    FILE *gif = fopen(path, "rb");
    assert_non_null(gif);
    assert_non_null(fgets(back, 4, gif));
    fclose(gif);
    assert_string_equal(back, "GIF");
    tqt_tmpdir_remove(dir);
}

int main(int argc, char **argv)
{
    (void)argc;
    tqt_program_init(argv[0]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_step_reward),
        cmocka_unit_test(test_trajectories_match_gymnasium),
        cmocka_unit_test(test_full_episode_matches_gymnasium),
        cmocka_unit_test(test_native_24_limit_drifts),
        cmocka_unit_test(test_continuous_full_gas_spec_values),
        cmocka_unit_test(test_discrete_equals_continuous_mapping),
        cmocka_unit_test(test_idle_rewards_and_truncation),
        cmocka_unit_test(test_out_of_playfield),
        cmocka_unit_test(test_lap_rules),
        cmocka_unit_test(test_tile_recolour),
        cmocka_unit_test(test_skid_trails_match_gymnasium),
        cmocka_unit_test(test_invalid_actions),
        cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_unseeded_reset_continues_stream),
        cmocka_unit_test(test_domain_randomize),
        cmocka_unit_test(test_observations_match_gymnasium),
        cmocka_unit_test(test_observations_through_gl),
        cmocka_unit_test(test_env_adapter_with_render),
        cmocka_unit_test(test_commands),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
