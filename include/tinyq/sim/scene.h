/* tinyq simulator — the scene: everything the renderer needs to draw one CarRacing frame.
 * The environment (sim/racing.h) fills it; the renderer (sim/render.h) only reads it.
 * World coordinates in metres, y up, angles in radians counter-clockwise (Box2D convention).
 * Pointers reference storage owned by the environment (valid until its next step/reset). */
#ifndef TINYQ_SIM_SCENE_H
#define TINYQ_SIM_SCENE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TQ_SCENE_MAX_TRAILS 30      /* skid trails kept by the car (spec §6 step 8) */
#define TQ_SCENE_MAX_TRAIL_POINTS 30

/* One road_poly entry (spec §4): a road tile or a kerb, a quad in draw order. */
typedef struct tq_scene_quad {
    double xy[4][2];   /* vertices in world metres, in the order Gymnasium stores them */
    double rgb[3];     /* colour as Gymnasium holds it (float 0..255); drawn truncated to int */
} tq_scene_quad;

typedef struct tq_scene_wheel {
    double x, y;       /* wheel body position (world) */
    double angle;      /* wheel body angle (world) */
    double phase;      /* rolling phase (rad), for the grey stripe */
    double omega;      /* angular speed (rad/s), for the HUD bars */
} tq_scene_wheel;

typedef struct tq_scene_trail {
    double xy[TQ_SCENE_MAX_TRAIL_POINTS][2];
    int n_points;      /* >= 2 when drawn */
    uint8_t rgb[3];    /* black on road, (102,102,0) on grass */
} tq_scene_trail;

typedef struct tq_scene {
    /* terrain */
    double bg_rgb[3];               /* background square colour (default 102,204,102) */
    double grass_rgb[3];            /* grass patch colour (default 102,230,102) */
    const tq_scene_quad *road;      /* road_poly draw list: tile 0, kerb 0 (if any), tile 1, ... */
    size_t n_road;

    /* car: hull body and the 4 wheels (0 FL, 1 FR, 2 RL, 3 RR) */
    double hull_x, hull_y, hull_angle;
    double hull_vx, hull_vy;        /* linear velocity (m/s), HUD speed bar */
    double hull_omega;              /* angular velocity (rad/s), HUD gyro bar */
    tq_scene_wheel wheels[4];
    double steer_joint_angle;       /* wheel 0 revolute joint angle (rad), HUD steering bar */
    const tq_scene_trail *trails;   /* skid marks (big view only, never the observation) */
    int n_trails;

    /* episode */
    double t;                       /* simulated time (s), drives the initial zoom */
    double reward;                  /* running total reward, the score digits */
} tq_scene;

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_SCENE_H */
