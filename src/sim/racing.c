/* tinyq simulator — CarRacing-v3: car, tiles, contact rules, rewards (spec §5-§8).
 * Ports gymnasium/envs/box2d/car_racing.py and car_dynamics.py; every double expression keeps
 * Python's operand order; values going into Box2D are rounded to float32 as pybox2d does. */
#include "tinyq/sim/racing.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "box2d_shim.h"
#include "car_geometry.h"
#include "tinyq/sim/render.h"

/* car_dynamics.py constants, same expressions (left to right in double) */
#define SIZE TQ_CAR_SIZE
#define ENGINE_POWER (100000000 * SIZE * SIZE)
#define WHEEL_MOMENT_OF_INERTIA (4000 * SIZE * SIZE)
#define FRICTION_LIMIT (1000000 * SIZE * SIZE)
#define FORCE_GAIN (205000 * SIZE * SIZE)
#define WHEEL_R TQ_CAR_WHEEL_R
#define WHEEL_W TQ_CAR_WHEEL_W
#define MAX_MOTOR_TORQUE (180 * 900 * SIZE * SIZE)
#define BRAKE_FORCE 15
#define FPS 50
#define N_WHEELS 4
#define MAX_TRAILS TQ_SCENE_MAX_TRAILS
#define MAX_TRAIL_POINTS TQ_SCENE_MAX_TRAIL_POINTS

/* body tags for the contact listener: 0 untagged, hull, wheels, then one per tile */
#define TAG_HULL 1u
#define TAG_WHEEL0 2u
#define TAG_TILE0 16u

static const double wheel_pos[N_WHEELS][2] = {{-55, +80}, {+55, +80}, {-55, -82}, {+55, -82}};

typedef struct wheel {
    tq_b2_body *body;
    tq_b2_joint *joint;
    double gas, brake, steer, phase, omega;
    int tiles;               /* tiles touched (all have road_friction 1.0, so a count will do) */
    int skid_start_valid;    /* skid_start is not None */
    int skid_particle;       /* the wheel holds a trail (skid_particle is not None) */
    unsigned long skid_serial; /* which trail: serial number, may have left the deque */
    int skid_len;            /* len(skid_particle.poly), also once evicted */
    int skid_grass;
} wheel;

struct tq_racing {
    tq_racing_config cfg;
    tq_pcg64 rng;
    int seeded;
    int ready; /* reset completed */

    tq_track track;
    unsigned char visited[TQ_TRACK_MAX_POINTS];
    size_t tile_quad[TQ_TRACK_MAX_POINTS];    /* road[] entry of each tile (its colour) */
    tq_scene_quad road[2 * TQ_TRACK_MAX_POINTS]; /* draw list: tile, kerb, tile, ... */
    size_t n_road;
    double road_color[3], bg_color[3], grass_color[3];

    tq_b2_world *world;
    tq_b2_body *hull;
    wheel wheels[N_WHEELS];

    tq_scene_trail trails[MAX_TRAILS]; /* the deque(maxlen=30), oldest first */
    int n_trails;
    unsigned long trail_first_serial;  /* serial of trails[0] */
    unsigned long trail_next_serial;

    double reward, prev_reward, t;
    size_t visited_count;
    int new_lap;
    int elapsed;

    tq_renderer *renderer;
    uint8_t obs[TQ_RACING_OBS_BYTES];
};

static double sign0(double v)
{
    return (v > 0.0) ? 1.0 : ((v < 0.0) ? -1.0 : 0.0);
}

tq_racing_config tq_racing_default_config(void)
{
    tq_racing_config c;
    c.render = 1;
    c.continuous = 0;
    c.lap_complete_percent = 0.95;
    c.domain_randomize = 0;
    c.fixed_lap_rule = 0;
    c.max_episode_steps = 1000;
    c.box2d23_limit = 1;
    c.obs_osmesa = 0;
    return c;
}

static void set_default_colors(tq_racing *e)
{
    const double road[3] = {102, 102, 102}, bg[3] = {102, 204, 102}, grass[3] = {102, 230, 102};
    memcpy(e->road_color, road, sizeof road);
    memcpy(e->bg_color, bg, sizeof bg);
    memcpy(e->grass_color, grass, sizeof grass);
}

tq_status tq_racing_create(tq_racing **out, const tq_racing_config *cfg, char *err,
                           size_t err_len)
{
    if (err && err_len > 0)
        err[0] = '\0';
    if (!out)
        return TQ_ERR_ARG;
    *out = NULL;
    tq_racing_config c = cfg ? *cfg : tq_racing_default_config();
    if (!isfinite(c.lap_complete_percent) || c.lap_complete_percent < 0.0 ||
        c.lap_complete_percent > 1.0 || c.max_episode_steps < 0) {
        if (err && err_len > 0)
            snprintf(err, err_len, "invalid racing config (lap_complete_percent in [0,1], "
                                   "max_episode_steps >= 0)");
        return TQ_ERR_ARG;
    }
    tq_racing *e = calloc(1, sizeof *e);
    if (!e)
        return TQ_ERR_NOMEM;
    e->cfg = c;
    set_default_colors(e);
    if (c.render) {
        tq_status st = tq_renderer_create(&e->renderer, err, err_len);
        if (st == TQ_OK && c.obs_osmesa) /* fail here, not at the first reset */
            st = tq_renderer_load_gl(e->renderer, err, err_len);
        if (st != TQ_OK) {
            tq_renderer_destroy(e->renderer);
            free(e);
            return st;
        }
    }
    *out = e;
    return TQ_OK;
}

void tq_racing_destroy(tq_racing *e)
{
    if (!e)
        return;
    tq_b2_world_destroy(e->world);
    tq_renderer_destroy(e->renderer);
    free(e);
}

/* ---- contact listener (spec §7) -------------------------------------------------------- */

static void on_contact(void *ctx, uintptr_t ua, uintptr_t ub, int begin)
{
    tq_racing *e = ctx;
    uintptr_t tile = 0, obj = 0;
    if (ua >= TAG_TILE0) {
        tile = ua;
        obj = ub;
    }
    if (ub >= TAG_TILE0) {
        tile = ub;
        obj = ua;
    }
    if (!tile)
        return;
    size_t idx = (size_t)(tile - TAG_TILE0);
    if (idx >= e->track.n)
        return;
    /* any partner, begin or end, hull included: the tile loses its shade (quirk kept) */
    memcpy(e->road[e->tile_quad[idx]].rgb, e->road_color, sizeof e->road_color);
    if (obj < TAG_WHEEL0 || obj >= TAG_WHEEL0 + N_WHEELS)
        return;
    wheel *w = &e->wheels[obj - TAG_WHEEL0];
    double n = (double)e->track.n;
    if (begin) {
        w->tiles++;
        if (!e->visited[idx]) {
            e->visited[idx] = 1;
            e->reward += 1000.0 / n;
            e->visited_count++;
            if (!e->cfg.fixed_lap_rule && idx == 0 &&
                (double)e->visited_count / n > e->cfg.lap_complete_percent)
                e->new_lap = 1;
        }
        /* PR #1670: judge the lap on every new contact with tile 0, not only its first */
        if (e->cfg.fixed_lap_rule && idx == 0 &&
            (double)e->visited_count / n > e->cfg.lap_complete_percent)
            e->new_lap = 1;
    } else if (w->tiles > 0) {
        w->tiles--;
    }
}

/* ---- world building --------------------------------------------------------------------- */

static tq_status add_scaled_polygon(tq_b2_body *b, const double *units, int n,
                                    const tq_b2_fixture_def *fd)
{
    double xy[16];
    for (int i = 0; i < 2 * n; i++)
        xy[i] = units[i] * SIZE;
    return tq_b2_body_add_polygon(b, xy, n, fd);
}

static tq_status build_tiles(tq_racing *e)
{
    tq_b2_fixture_def fd = tq_b2_default_fixture();
    fd.sensor = 1;
    e->n_road = 0;
    for (size_t i = 0; i < e->track.n; i++) {
        double q[4][2], k[4][2];
        int has = 0, red = 0;
        tq_status st = tq_track_tile(&e->track, i, q);
        if (st == TQ_OK)
            st = tq_track_kerb(&e->track, i, k, &has, &red);
        tq_b2_body *b = NULL;
        if (st == TQ_OK)
            st = tq_b2_body_create(e->world, 0, 0.0, 0.0, 0.0, TAG_TILE0 + i, &b);
        if (st == TQ_OK)
            st = tq_b2_body_add_polygon(b, &q[0][0], 4, &fd);
        if (st != TQ_OK)
            return st;
        tq_scene_quad *tq = &e->road[e->n_road];
        memcpy(tq->xy, q, sizeof q);
        double c = 0.01 * (double)(i % 3) * 255;
        for (int ch = 0; ch < 3; ch++)
            tq->rgb[ch] = e->road_color[ch] + c;
        e->tile_quad[i] = e->n_road++;
        e->visited[i] = 0;
        if (has) {
            tq_scene_quad *kq = &e->road[e->n_road++];
            memcpy(kq->xy, k, sizeof k);
            kq->rgb[0] = 255;
            kq->rgb[1] = red ? 0 : 255;
            kq->rgb[2] = red ? 0 : 255;
        }
    }
    return TQ_OK;
}

static tq_status build_car(tq_racing *e, double init_angle, double init_x, double init_y)
{
    tq_b2_fixture_def hf = tq_b2_default_fixture();
    hf.density = 1.0;
    tq_status st = tq_b2_body_create(e->world, 1, init_x, init_y, init_angle, TAG_HULL, &e->hull);
    for (int k = 0; k < TQ_CAR_HULL_PARTS && st == TQ_OK; k++) /* car_geometry.h */
        st = add_scaled_polygon(e->hull, &tq_car_hull[k].v[0][0], tq_car_hull[k].n, &hf);
    if (st != TQ_OK)
        return st;
    const double front_k = 1.0;
    const double wheel_poly[] = {-WHEEL_W, +WHEEL_R, +WHEEL_W, +WHEEL_R,
                                 +WHEEL_W, -WHEEL_R, -WHEEL_W, -WHEEL_R};
    tq_b2_fixture_def wf = tq_b2_default_fixture();
    wf.density = 0.1;
    wf.category = 0x0020;
    wf.mask = 0x001;
    wf.restitution = 0.0;
    for (int k = 0; k < N_WHEELS; k++) {
        double wx = wheel_pos[k][0], wy = wheel_pos[k][1];
        wheel *w = &e->wheels[k];
        memset(w, 0, sizeof *w);
        /* spawned at the unrotated offset; the joint snaps it into place (quirk kept) */
        st = tq_b2_body_create(e->world, 1, init_x + wx * SIZE, init_y + wy * SIZE, init_angle,
                               TAG_WHEEL0 + (uintptr_t)k, &w->body);
        double xy[8];
        for (int i = 0; i < 8; i++)
            xy[i] = wheel_poly[i] * front_k * SIZE;
        if (st == TQ_OK)
            st = tq_b2_body_add_polygon(w->body, xy, 4, &wf);
        tq_b2_revolute_def rj;
        rj.anchor_a[0] = wx * SIZE;
        rj.anchor_a[1] = wy * SIZE;
        rj.anchor_b[0] = 0.0;
        rj.anchor_b[1] = 0.0;
        rj.enable_motor = 1;
        rj.enable_limit = 1;
        rj.max_motor_torque = MAX_MOTOR_TORQUE;
        rj.motor_speed = 0.0;
        rj.lower = -0.4;
        rj.upper = +0.4;
        if (st == TQ_OK)
            st = tq_b2_revolute_create(e->world, e->hull, w->body, &rj, &w->joint);
        if (st != TQ_OK)
            return st;
    }
    return TQ_OK;
}

/* ---- car dynamics (spec §6) ------------------------------------------------------------ */

/* Car._create_particle into the deque(maxlen=30) */
static void create_particle(tq_racing *e, wheel *w, const double p1[2], const double p2[2],
                            int grass)
{
    if (e->n_trails == MAX_TRAILS) {
        memmove(&e->trails[0], &e->trails[1], (MAX_TRAILS - 1) * sizeof e->trails[0]);
        e->n_trails--;
        e->trail_first_serial++;
    }
    tq_scene_trail *tr = &e->trails[e->n_trails++];
    tr->n_points = 2;
    tr->xy[0][0] = p1[0];
    tr->xy[0][1] = p1[1];
    tr->xy[1][0] = p2[0];
    tr->xy[1][1] = p2[1];
    tr->rgb[0] = grass ? 102 : 0;
    tr->rgb[1] = grass ? 102 : 0;
    tr->rgb[2] = 0;
    w->skid_particle = 1;
    w->skid_serial = e->trail_next_serial++;
    w->skid_len = 2;
    w->skid_grass = grass;
}

static void car_step(tq_racing *e, double dt)
{
    for (int k = 0; k < N_WHEELS; k++) {
        wheel *w = &e->wheels[k];
        double ja = tq_b2_joint_angle(w->joint);
        double dir = sign0(w->steer - ja);
        double val = fabs(w->steer - ja);
        tq_b2_joint_set_motor_speed(w->joint, dir * fmin(50.0 * val, 3.0));

        int grass = 1;
        double friction_limit = FRICTION_LIMIT * 0.6;
        if (w->tiles > 0) {
            friction_limit = fmax(friction_limit, FRICTION_LIMIT * 1.0);
            grass = 0;
        }

        double forw[2], side[2];
        tq_b2_body_world_vector(w->body, 0.0, 1.0, forw);
        tq_b2_body_world_vector(w->body, 1.0, 0.0, side);
        tq_b2_body_state bs;
        tq_b2_body_get(w->body, &bs);
        double vf = forw[0] * bs.vx + forw[1] * bs.vy;
        double vs = side[0] * bs.vx + side[1] * bs.vy;

        w->omega += dt * ENGINE_POWER * w->gas / WHEEL_MOMENT_OF_INERTIA / (fabs(w->omega) + 5.0);
        if (w->brake >= 0.9) {
            w->omega = 0.0;
        } else if (w->brake > 0.0) {
            double bdir = -sign0(w->omega);
            double bval = BRAKE_FORCE * w->brake;
            if (fabs(bval) > fabs(w->omega))
                bval = fabs(w->omega);
            w->omega += bdir * bval;
        }
        w->phase += w->omega * dt;

        const double wheel_rad = 1.0 * WHEEL_R * SIZE;
        double vr = w->omega * wheel_rad;
        double f_force = -vf + vr;
        double p_force = -vs;
        f_force *= FORCE_GAIN;
        p_force *= FORCE_GAIN;
        double force = sqrt(f_force * f_force + p_force * p_force);

        /* skid trails (drawing only) */
        if (fabs(force) > 2.0 * friction_limit) {
            if (w->skid_particle && w->skid_grass == grass && w->skid_len < MAX_TRAIL_POINTS) {
                /* the wheel may still extend a trail that already left the deque */
                if (w->skid_serial >= e->trail_first_serial) {
                    tq_scene_trail *tr = &e->trails[w->skid_serial - e->trail_first_serial];
                    tr->xy[tr->n_points][0] = bs.x;
                    tr->xy[tr->n_points][1] = bs.y;
                    tr->n_points++;
                }
                w->skid_len++;
            } else if (!w->skid_start_valid) {
                w->skid_start_valid = 1;
            } else {
                /* Gymnasium's skid_start = w.position holds pybox2d's live position, so a
                 * trail starts with the current position twice (quirk kept) */
                const double pos[2] = {bs.x, bs.y};
                create_particle(e, w, pos, pos, grass);
                w->skid_start_valid = 0;
            }
        } else {
            w->skid_start_valid = 0;
            w->skid_particle = 0;
        }

        if (fabs(force) > friction_limit) {
            f_force /= force;
            p_force /= force;
            force = friction_limit;
            f_force *= force;
            p_force *= force;
        }
        w->omega -= dt * f_force * wheel_rad / WHEEL_MOMENT_OF_INERTIA;
        tq_b2_body_apply_force(w->body, p_force * side[0] + f_force * forw[0],
                               p_force * side[1] + f_force * forw[1], 1);
    }
}

/* ---- observation ----------------------------------------------------------------------- */

tq_status tq_racing_scene(const tq_racing *e, tq_scene *s)
{
    if (!e || !s)
        return TQ_ERR_ARG;
    if (!e->ready && !e->hull)
        return TQ_ERR_STATE;
    memset(s, 0, sizeof *s);
    memcpy(s->bg_rgb, e->bg_color, sizeof s->bg_rgb);
    memcpy(s->grass_rgb, e->grass_color, sizeof s->grass_rgb);
    s->road = e->road;
    s->n_road = e->n_road;
    tq_b2_body_state h;
    tq_b2_body_get(e->hull, &h);
    s->hull_x = h.x;
    s->hull_y = h.y;
    s->hull_angle = h.angle;
    s->hull_vx = h.vx;
    s->hull_vy = h.vy;
    s->hull_omega = h.omega;
    for (int k = 0; k < N_WHEELS; k++) {
        tq_b2_body_state ws;
        tq_b2_body_get(e->wheels[k].body, &ws);
        s->wheels[k].x = ws.x;
        s->wheels[k].y = ws.y;
        s->wheels[k].angle = ws.angle;
        s->wheels[k].phase = e->wheels[k].phase;
        s->wheels[k].omega = e->wheels[k].omega;
    }
    s->steer_joint_angle = tq_b2_joint_angle(e->wheels[0].joint);
    s->trails = e->trails;
    s->n_trails = e->n_trails;
    s->t = e->t;
    s->reward = e->reward;
    return TQ_OK;
}

static tq_status render_obs(tq_racing *e)
{
    if (!e->renderer)
        return TQ_OK;
    tq_scene s;
    tq_status st = tq_racing_scene(e, &s);
    if (st == TQ_OK)
        st = e->cfg.obs_osmesa ? tq_render_obs_gl(e->renderer, &s, e->obs)
                               : tq_render_obs(e->renderer, &s, e->obs);
    return st;
}

tq_status tq_racing_render_view(tq_racing *e, uint8_t *rgb)
{
    if (!e || !rgb)
        return TQ_ERR_ARG;
    if (!e->renderer || !e->ready)
        return TQ_ERR_STATE;
    tq_scene s;
    tq_status st = tq_racing_scene(e, &s);
    if (st == TQ_OK)
        st = tq_render_view(e->renderer, &s, rgb);
    return st;
}

/* ---- reset / step (spec §8) ------------------------------------------------------------ */

/* car.step + world.Step + t += 1/FPS, then the observation */
static tq_status physics_step(tq_racing *e)
{
    car_step(e, 1.0 / FPS);
    for (int k = 0; k < N_WHEELS; k++)
        tq_b2_joint_limit_like_23(e->wheels[k].joint, e->cfg.box2d23_limit);
    tq_status st = tq_b2_world_step(e->world, 1.0 / FPS, 6 * 30, 2 * 30);
    if (st != TQ_OK)
        return st;
    e->t += 1.0 / FPS;
    return render_obs(e);
}

tq_racing_reset_options tq_racing_reset_default_options(void)
{
    tq_racing_reset_options o = {0, 0, 1};
    return o;
}

tq_status tq_racing_reset_opt(tq_racing *e, const tq_racing_reset_options *opt)
{
    if (!e || !opt)
        return TQ_ERR_ARG;
    const uint64_t seed = opt->seed;
    const int use_seed = opt->use_seed != 0, randomize = opt->randomize != 0;
    if (!use_seed && !e->seeded)
        return TQ_ERR_STATE;
    if (use_seed) {
        tq_pcg64_seed(&e->rng, seed);
        e->seeded = 1;
    }
    e->ready = 0;
    tq_b2_world_destroy(e->world);
    e->world = NULL;
    e->hull = NULL;
    e->reward = 0.0;
    e->prev_reward = 0.0;
    e->visited_count = 0;
    e->t = 0.0;
    e->new_lap = 0;
    e->elapsed = 0;
    e->n_road = 0;
    e->n_trails = 0;
    e->trail_first_serial = 0;
    e->trail_next_serial = 0;

    if (e->cfg.domain_randomize && randomize) {
        for (int c = 0; c < 3; c++)
            e->road_color[c] = tq_pcg64_uniform(&e->rng, 0.0, 210.0);
        for (int c = 0; c < 3; c++)
            e->bg_color[c] = tq_pcg64_uniform(&e->rng, 0.0, 210.0);
        memcpy(e->grass_color, e->bg_color, sizeof e->grass_color);
        e->grass_color[tq_pcg64_integers(&e->rng, 3)] += 20;
    }
    tq_status st = tq_track_generate(&e->track, &e->rng);
    if (st == TQ_OK)
        st = tq_b2_world_create(&e->world, on_contact, e);
    if (st == TQ_OK)
        st = build_tiles(e);
    if (st == TQ_OK)
        st = build_car(e, e->track.pts[0].beta, e->track.pts[0].x, e->track.pts[0].y);
    /* the internal first step: no controls, no reward bookkeeping */
    if (st == TQ_OK)
        st = physics_step(e);
    if (st != TQ_OK) {
        tq_b2_world_destroy(e->world);
        e->world = NULL;
        e->hull = NULL;
        return st;
    }
    e->ready = 1;
    return TQ_OK;
}

tq_status tq_racing_reset(tq_racing *e, uint64_t seed, int use_seed)
{
    tq_racing_reset_options o = tq_racing_reset_default_options();
    o.use_seed = use_seed;
    o.seed = seed;
    return tq_racing_reset_opt(e, &o);
}

static tq_status agent_step(tq_racing *e, double steer, double gas, double brake,
                            tq_racing_outcome *out)
{
    /* controls: steer(s), gas(g), brake(b) */
    e->wheels[0].steer = steer;
    e->wheels[1].steer = steer;
    double g = gas < 0.0 ? 0.0 : (gas > 1.0 ? 1.0 : gas); /* np.clip(gas, 0, 1), as Gymnasium */
    for (int k = 2; k < 4; k++) {
        double diff = g - e->wheels[k].gas;
        if (diff > 0.1)
            diff = 0.1; /* rises gradually, drops at once */
        e->wheels[k].gas += diff;
    }
    for (int k = 0; k < N_WHEELS; k++)
        e->wheels[k].brake = brake;

    tq_status st = physics_step(e);
    if (st != TQ_OK) {
        e->ready = 0; /* a half-done step cannot be continued: reset needed */
        return st;
    }
    e->reward -= 0.1;
    double step_reward = e->reward - e->prev_reward;
    e->prev_reward = e->reward;
    int terminated = 0, lap_finished = 0;
    if (e->visited_count == e->track.n || e->new_lap) {
        terminated = 1;
        lap_finished = 1;
    }
    tq_b2_body_state h;
    tq_b2_body_get(e->hull, &h);
    if (fabs(h.x) > TQ_TRACK_PLAYFIELD || fabs(h.y) > TQ_TRACK_PLAYFIELD) {
        terminated = 1;
        lap_finished = 0;
        step_reward = -100; /* replaces the step's value; the running total keeps it */
    }
    e->elapsed++;
    if (out) {
        out->reward = step_reward;
        out->terminated = terminated;
        out->truncated = e->cfg.max_episode_steps > 0 && e->elapsed >= e->cfg.max_episode_steps;
        out->lap_finished = lap_finished;
    }
    return TQ_OK;
}

tq_status tq_racing_step_discrete(tq_racing *e, int a, tq_racing_outcome *out)
{
    if (!e)
        return TQ_ERR_ARG;
    if (!e->ready)
        return TQ_ERR_STATE;
    if (e->cfg.continuous)
        return TQ_ERR_UNSUPPORTED;
    if (a < 0 || a >= TQ_RACING_N_ACTIONS)
        return TQ_ERR_ARG;
    /* Gymnasium: steer(-0.6*(a==1) + 0.6*(a==2)), gas(0.2*(a==3)), brake(0.8*(a==4)) */
    double steer = -0.6 * (a == 1) + 0.6 * (a == 2);
    return agent_step(e, steer, 0.2 * (a == 3), 0.8 * (a == 4), out);
}

tq_status tq_racing_step_continuous(tq_racing *e, const double action[3], tq_racing_outcome *out)
{
    if (!e || !action)
        return TQ_ERR_ARG;
    if (!e->ready)
        return TQ_ERR_STATE;
    if (!e->cfg.continuous)
        return TQ_ERR_UNSUPPORTED;
    for (int i = 0; i < 3; i++)
        if (!isfinite(action[i]))
            return TQ_ERR_RANGE;
    return agent_step(e, -action[0], action[1], action[2], out);
}

/* ---- accessors ------------------------------------------------------------------------- */

const uint8_t *tq_racing_obs(const tq_racing *e)
{
    return (e && e->renderer) ? e->obs : NULL;
}

tq_status tq_racing_hull_state(const tq_racing *e, tq_racing_hull *out)
{
    if (!e || !out)
        return TQ_ERR_ARG;
    if (!e->ready)
        return TQ_ERR_STATE;
    tq_b2_body_state h;
    tq_b2_body_get(e->hull, &h);
    out->x = h.x;
    out->y = h.y;
    out->angle = h.angle;
    out->vx = h.vx;
    out->vy = h.vy;
    out->omega = h.omega;
    return TQ_OK;
}

tq_status tq_racing_wheel_state(const tq_racing *e, int k, tq_racing_wheel *out)
{
    if (!e || !out || k < 0 || k >= N_WHEELS)
        return TQ_ERR_ARG;
    if (!e->ready)
        return TQ_ERR_STATE;
    const wheel *w = &e->wheels[k];
    tq_b2_body_state s;
    tq_b2_body_get(w->body, &s);
    out->x = s.x;
    out->y = s.y;
    out->angle = s.angle;
    out->omega = w->omega;
    out->phase = w->phase;
    out->gas = w->gas;
    out->brake = w->brake;
    out->steer = w->steer;
    out->joint_angle = tq_b2_joint_angle(w->joint);
    out->tiles = w->tiles;
    return TQ_OK;
}

const char *tq_racing_error(const tq_racing *e)
{
    return tq_renderer_error(e ? e->renderer : NULL);
}

size_t tq_racing_tiles_visited(const tq_racing *e)
{
    return e ? e->visited_count : 0;
}

const tq_track *tq_racing_get_track(const tq_racing *e)
{
    return (e && e->ready) ? &e->track : NULL;
}

double tq_racing_total_reward(const tq_racing *e)
{
    return e ? e->reward : 0.0;
}

int tq_racing_elapsed_steps(const tq_racing *e)
{
    return e ? e->elapsed : 0;
}

double tq_racing_time(const tq_racing *e)
{
    return e ? e->t : 0.0;
}

double tq_racing_hull_mass(const tq_racing *e)
{
    return (e && e->ready) ? tq_b2_body_mass(e->hull) : 0.0;
}

/* ---- tq_env adapter -------------------------------------------------------------------- */

static tq_status env_reset(void *self, uint64_t seed, int use_seed, uint8_t *obs)
{
    tq_racing *e = self;
    if (obs && !e->renderer)
        return TQ_ERR_UNSUPPORTED;
    tq_status st = tq_racing_reset(e, seed, use_seed);
    if (st == TQ_OK && obs)
        memcpy(obs, e->obs, sizeof e->obs);
    return st;
}

static void env_fill(const tq_racing_outcome *r, tq_env_step *out)
{
    if (!out)
        return;
    out->reward = r->reward;
    out->terminated = r->terminated;
    out->truncated = r->truncated;
}

/* One step through the generic interface: the discrete action, or (continuous = 1) the
 * continuous values in cont. */
static tq_status env_step(tq_racing *e, int action, const double *cont, int continuous,
                          uint8_t *obs, tq_env_step *out)
{
    if (obs && !e->renderer)
        return TQ_ERR_UNSUPPORTED;
    tq_racing_outcome r;
    tq_status st = continuous ? tq_racing_step_continuous(e, cont, &r)
                              : tq_racing_step_discrete(e, action, &r);
    if (st != TQ_OK)
        return st;
    env_fill(&r, out);
    if (obs)
        memcpy(obs, e->obs, sizeof e->obs);
    return TQ_OK;
}

static tq_status env_step_discrete(void *self, int action, uint8_t *obs, tq_env_step *out)
{
    return env_step(self, action, NULL, 0, obs, out);
}

static tq_status env_step_continuous(void *self, const double *action, uint8_t *obs,
                                     tq_env_step *out)
{
    return env_step(self, 0, action, 1, obs, out);
}

static const uint8_t *env_observation(const void *self)
{
    return tq_racing_obs(self);
}

void tq_racing_as_env(tq_racing *e, tq_env *out)
{
    if (!out)
        return;
    memset(out, 0, sizeof *out);
    out->self = e;
    if (e && e->renderer) {
        out->obs_h = 96;
        out->obs_w = 96;
        out->obs_c = 3;
    }
    out->n_actions = (e && !e->cfg.continuous) ? TQ_RACING_N_ACTIONS : 0;
    out->action_dim = (e && e->cfg.continuous) ? TQ_RACING_ACTION_DIM : 0;
    out->reset = env_reset;
    out->step_discrete = env_step_discrete;
    out->step_continuous = env_step_continuous;
    out->observation = env_observation;
}
