/* tinyq simulator — the C interface to Box2D 2.4 (implemented in box2d_shim.cpp, the only
 * C++ in the project). Wraps exactly what the CarRacing environment needs: a world with a
 * contact listener, static/dynamic bodies with polygon fixtures, revolute joints with motor
 * and limit, forces and state queries. Values cross the interface as double and are rounded
 * to Box2D's float32 inside, as pybox2d does. Private to src/sim. */
#ifndef TINYQ_SIM_BOX2D_SHIM_H
#define TINYQ_SIM_BOX2D_SHIM_H

#include <stdint.h>

#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct tq_b2_world tq_b2_world; /* opaque: b2World + listener */
typedef struct tq_b2_body tq_b2_body;   /* opaque: b2Body */
typedef struct tq_b2_joint tq_b2_joint; /* opaque: b2RevoluteJoint */

/* Called from inside tq_b2_world_step (Begin/EndContact) with the user tags of the two
 * fixtures' bodies (0 = untagged) and begin = 1 for BeginContact, 0 for EndContact. */
typedef void (*tq_b2_contact_fn)(void *ctx, uintptr_t user_a, uintptr_t user_b, int begin);

typedef struct tq_b2_fixture_def {
    double density;     /* kg/m^2 */
    double friction;    /* Box2D default 0.2 */
    double restitution; /* 0 */
    int sensor;         /* 1: sensor (contacts reported, no response) */
    uint16_t category;  /* collision category bits (default 0x0001) */
    uint16_t mask;      /* collision mask bits (default 0xFFFF) */
} tq_b2_fixture_def;

typedef struct tq_b2_revolute_def {
    double anchor_a[2], anchor_b[2]; /* local anchors on body A and B (m) */
    int enable_motor, enable_limit;
    double max_motor_torque;         /* N m */
    double motor_speed;              /* rad/s */
    double lower, upper;             /* limit angles (rad) */
} tq_b2_revolute_def;

typedef struct tq_b2_body_state {
    double x, y, angle; /* body origin (m) and angle (rad) */
    double vx, vy;      /* linear velocity of the centre of mass (m/s) */
    double omega;       /* angular velocity (rad/s) */
} tq_b2_body_state;

/* A fixture def with Box2D's defaults (density 0, friction 0.2, category 1, mask 0xFFFF). */
tq_b2_fixture_def tq_b2_default_fixture(void);

/* World with gravity (0,0), sleeping allowed, the listener forwarding to fn(ctx, ...).
 * TQ_ERR_NOMEM if allocation fails. */
tq_status tq_b2_world_create(tq_b2_world **out, tq_b2_contact_fn fn, void *ctx);
/* Destroys the world and everything in it; reports no contact events. NULL is a no-op. */
void tq_b2_world_destroy(tq_b2_world *w);
/* b2World::Step(dt, velocity_iterations, position_iterations). */
tq_status tq_b2_world_step(tq_b2_world *w, double dt, int vel_iters, int pos_iters);

/* Body at (x, y) with angle; dynamic = 0 for a static body. user tags it for the listener. */
tq_status tq_b2_body_create(tq_b2_world *w, int dynamic, double x, double y, double angle,
                            uintptr_t user, tq_b2_body **out);
/* Adds a convex polygon fixture of n (3..8) vertices xy[2n] (body-local, m). Box2D computes
 * the convex hull (reorders vertices). TQ_ERR_ARG for a bad count, non-finite or degenerate
 * vertices. */
tq_status tq_b2_body_add_polygon(tq_b2_body *b, const double *xy, int n,
                                 const tq_b2_fixture_def *def);
/* Reads a fixture's stored polygon (float32 values as double) by fixture index in creation
 * order; *n gets the vertex count (<= 8), xy must hold 16 doubles. */
tq_status tq_b2_body_polygon(const tq_b2_body *b, int fixture, double *xy, int *n);
void tq_b2_body_get(const tq_b2_body *b, tq_b2_body_state *s);
double tq_b2_body_mass(const tq_b2_body *b);
/* GetWorldVector(local): the body's rotation applied to (lx, ly), in float32. */
void tq_b2_body_world_vector(const tq_b2_body *b, double lx, double ly, double out[2]);
/* ApplyForceToCenter((fx, fy), wake). */
void tq_b2_body_apply_force(tq_b2_body *b, double fx, double fy, int wake);

tq_status tq_b2_revolute_create(tq_b2_world *w, tq_b2_body *a, tq_b2_body *b,
                                const tq_b2_revolute_def *def, tq_b2_joint **out);
/* GetJointAngle() (float32 as double). */
double tq_b2_joint_angle(const tq_b2_joint *j);
/* SetMotorSpeed(speed) (Box2D wakes both bodies when the speed changes). */
void tq_b2_joint_set_motor_speed(tq_b2_joint *j, double speed);
/* Box2D 2.3's limit activation on a 2.4 joint, called before each Step: 2.3 enforces the
 * limit only when the angle at the start of the step is at or beyond it (then without
 * speculation); 2.4 always enforces it speculatively, stopping the wheel exactly at the
 * limit where 2.3 lets it overshoot and corrects it the next step. Enabling the 2.4 limit
 * exactly in 2.3's "at limit" states reproduces that (EnableLimit also resets the limit
 * impulses, as 2.3 does on entering a limit state). `use` = 0 keeps the limit always on. */
void tq_b2_joint_limit_like_23(tq_b2_joint *j, int use);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SIM_BOX2D_SHIM_H */
