/* tinyq simulator — Gymnasium CarRacing-v3 in C (spec/carracing.md), host only.
 *
 * Track: bit-identical to Gymnasium for every seed (sim/track.h). Car, wheels, friction
 * model, tiles, contact rules, rewards, termination and the 1000-step truncation follow
 * car_racing.py / car_dynamics.py line by line, quirks included (spec §12). Physics is Box2D
 * 2.4 where Gymnasium runs pybox2d 2.3; 2.4 rewrote the revolute joint limit, and with 2.3's
 * limit activation (box2d23_limit, the default) trajectories agree to float32 rounding (hull
 * within ~3e-5 m over the conformance runs, tiles and rewards equal; without it 0.1-0.5 m
 * off within 200 steps); tests/test_racing.c holds the measured bounds.
 *
 * Box2D world: RECREATED at every reset (Gymnasium reuses one world and destroys/recreates
 * the bodies). Consequence: an episode depends only on (seed, actions) — the 5th episode of a
 * process reproduces the 1st bit for bit — while in Gymnasium Box2D's internal order (proxy
 * ids, contact lists) carries history from earlier episodes, so a Gymnasium env that has
 * already run episodes may differ slightly from a fresh one with the same seed.
 *
 * Memory: everything is allocated at create (env, track, draw list, observation, renderer;
 * OSMesa and its GL buffers only with obs_osmesa, else at the first tq_racing_render_view)
 * or at reset (the Box2D world and its bodies, ~40 mallocs). step allocates nothing in this
 * code, and Box2D serves contacts from the small-block pool it allocated with the world
 * (tests/test_render.c counts the calls of an interposed malloc over 600 steps: 0).
 *
 * Never-seeded env: reset with use_seed = 0 before any seeded reset is TQ_ERR_STATE
 * (Gymnasium would take OS entropy; we keep every run reproducible). */
#ifndef TINYQ_SIM_RACING_H
#define TINYQ_SIM_RACING_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/env.h"
#include "tinyq/sim/scene.h"
#include "tinyq/sim/track.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_RACING_N_ACTIONS 5  /* discrete: 0 nothing, 1 right, 2 left, 3 gas, 4 brake */
#define TQ_RACING_ACTION_DIM 3 /* continuous: steer (-1 left .. +1 right), gas, brake */
#define TQ_RACING_FPS 50
#define TQ_RACING_OBS_BYTES (96 * 96 * 3)

typedef struct tq_racing_config {
    int render;                  /* 1: own a renderer, build the 96x96 observation at reset and
                                    every step; 0: physics only, no observation (default 1) */
    int continuous;              /* 1: continuous actions (Gymnasium's default); 0: discrete
                                    Discrete(5) (default 0, what the DQN uses) */
    double lap_complete_percent; /* fraction of tiles for a lap, in [0, 1] (default 0.95) */
    int domain_randomize;        /* 1: random road/background/grass colours per reset (0) */
    int fixed_lap_rule;          /* 0: Gymnasium's lap rule, which in practice never fires
                                    (issue #1269); 1: PR #1670's rule, checked on every new
                                    wheel contact with tile 0 (default 0) */
    int max_episode_steps;       /* TimeLimit: truncated on this agent step, >= 0, 0 = none
                                    (default 1000) */
    int box2d23_limit;           /* 1: engage the steering-joint limits as Box2D 2.3 does
                                    (only when already at the limit at the start of a step,
                                    so the wheel may overshoot 0.4 rad for a step), which
                                    keeps trajectories much closer to Gymnasium's; 0: Box2D
                                    2.4's own speculative limit (default 1) */
    int obs_osmesa;              /* with render: 1 draws the observation through OSMesa
                                    (tq_render_obs_gl, ~0.7 ms a frame; OSMesa is loaded at
                                    create); 0: the software rasterizer, which needs no OSMesa
                                    (default) */
} tq_racing_config;

typedef struct tq_racing tq_racing; /* opaque */

/* Outcome of one agent step; the generic part is in tq_env_step. */
typedef struct tq_racing_outcome {
    double reward;    /* step reward: tile rewards - 0.1, or -100 when leaving the playfield */
    int terminated;   /* all tiles visited, lap rule, or off the playfield */
    int truncated;    /* max_episode_steps reached */
    int lap_finished; /* terminated by finishing (1) or by leaving the playfield (0) */
} tq_racing_outcome;

typedef struct tq_racing_hull {
    double x, y, angle; /* hull body origin (m), angle (rad, CCW) */
    double vx, vy;      /* linear velocity (m/s) */
    double omega;       /* angular velocity (rad/s) */
} tq_racing_hull;

typedef struct tq_racing_wheel {
    double x, y, angle;  /* body position and angle */
    double omega, phase; /* wheel spin (rad/s) and rolling phase (rad) */
    double gas, brake, steer;
    double joint_angle;  /* revolute joint angle (rad), limited to +-0.4 */
    int tiles;           /* number of road tiles the wheel touches (0 = grass) */
} tq_racing_wheel;

tq_racing_config tq_racing_default_config(void);

/* TQ_ERR_ARG for an invalid config (lap_complete_percent outside [0,1] or non-finite,
 * negative max_episode_steps), TQ_ERR_NOMEM, or TQ_ERR_BACKEND when the renderer cannot be
 * created (its message in err, if err_len > 0). */
tq_status tq_racing_create(tq_racing **out, const tq_racing_config *cfg, char *err,
                           size_t err_len);
void tq_racing_destroy(tq_racing *env);

/* Gymnasium reset(seed=seed if use_seed else None): new track (with retries), new world and
 * car, one internal step without action (its 2000/N start-tile reward is paid with the first
 * agent step). */
tq_status tq_racing_reset(tq_racing *env, uint64_t seed, int use_seed);

/* Gymnasium's reset(seed=..., options=...) spelled out; start from
 * tq_racing_reset_default_options() and set what differs. */
typedef struct tq_racing_reset_options {
    int use_seed;  /* 1: reseed the track RNG with seed (reset(seed=seed)); 0: continue its
                      stream (reset(); TQ_ERR_STATE before any seeded reset). Default 0 */
    uint64_t seed; /* the seed, used when use_seed is 1. Default 0 */
    int randomize; /* options["randomize"]: with domain_randomize, 1 draws new road, background
                      and grass colours, 0 keeps the current ones (and draws nothing from the
                      RNG); no effect without domain_randomize. Default 1 */
} tq_racing_reset_options;

tq_racing_reset_options tq_racing_reset_default_options(void);
/* tq_racing_reset with options (TQ_ERR_ARG for a NULL env or opt). */
tq_status tq_racing_reset_opt(tq_racing *env, const tq_racing_reset_options *opt);

/* Discrete action 0..4 (TQ_ERR_ARG otherwise) in a discrete env; continuous (steer, gas,
 * brake), each finite (TQ_ERR_RANGE otherwise; not clipped beyond what Gymnasium clips: gas
 * to [0,1]) in a continuous env. The other kind returns TQ_ERR_UNSUPPORTED; before reset
 * TQ_ERR_STATE. Stepping on after terminated/truncated is allowed, as in Gymnasium. On an
 * invalid action nothing changes; a renderer failure during the step (TQ_ERR_BACKEND) leaves
 * the env needing a reset. out may be NULL. */
tq_status tq_racing_step_discrete(tq_racing *env, int action, tq_racing_outcome *out);
tq_status tq_racing_step_continuous(tq_racing *env, const double action[3],
                                    tq_racing_outcome *out);

/* Detail of the last renderer failure of a reset or step (TQ_ERR_BACKEND, TQ_ERR_SIZE), ""
 * if none; never NULL. */
const char *tq_racing_error(const tq_racing *env);

/* The last observation, (96, 96, 3) RGB row 0 = top, or NULL when render is off. */
const uint8_t *tq_racing_obs(const tq_racing *env);
tq_status tq_racing_hull_state(const tq_racing *env, tq_racing_hull *out);
tq_status tq_racing_wheel_state(const tq_racing *env, int wheel, tq_racing_wheel *out);
size_t tq_racing_tiles_visited(const tq_racing *env);
const tq_track *tq_racing_get_track(const tq_racing *env); /* NULL before reset */
double tq_racing_total_reward(const tq_racing *env);       /* Gymnasium's env.reward */
int tq_racing_elapsed_steps(const tq_racing *env);         /* agent steps since reset */
double tq_racing_time(const tq_racing *env);               /* env.t (s), incl. reset step */
double tq_racing_hull_mass(const tq_racing *env);          /* kg, 0 before reset */

/* Fills scene from the current state (pointers into env storage, valid until the next
 * reset/step). TQ_ERR_STATE before reset. */
tq_status tq_racing_scene(const tq_racing *env, tq_scene *scene);
/* Big 600x400 view (skid marks included) through the env's renderer: TQ_ERR_STATE when
 * render is off or before reset. */
tq_status tq_racing_render_view(tq_racing *env, uint8_t *rgb);

/* The generic interface over this env (self = env). */
void tq_racing_as_env(tq_racing *env, tq_env *out);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_RACING_H */
