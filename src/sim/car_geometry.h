/* tinyq simulator — the car's shape (car_dynamics.py), the one definition: the physics
 * (racing.c) builds its Box2D fixtures from it and the renderer (render_scene.c) draws it.
 * Private to src/sim. */
#ifndef TINYQ_SIM_CAR_GEOMETRY_H
#define TINYQ_SIM_CAR_GEOMETRY_H

#define TQ_CAR_SIZE 0.02    /* metres per unit of the polygons below */
#define TQ_CAR_WHEEL_R 27   /* wheel half length, units */
#define TQ_CAR_WHEEL_W 14   /* wheel half width, units */
#define TQ_CAR_HULL_PARTS 4

/* A convex polygon in car units (x right, y forward), vertices in Gymnasium's order. */
typedef struct tq_car_poly {
    int n;
    double v[8][2];
} tq_car_poly;

/* HULL_POLY1..4: front spoiler, nose, cabin, rear */
extern const tq_car_poly tq_car_hull[TQ_CAR_HULL_PARTS];

#endif /* TINYQ_SIM_CAR_GEOMETRY_H */
