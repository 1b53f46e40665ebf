/* tinyq simulator — the car's hull polygons (car_dynamics.py HULL_POLY1..4). */
#include "car_geometry.h"

const tq_car_poly tq_car_hull[TQ_CAR_HULL_PARTS] = {
    {4, {{-60, 130}, {60, 130}, {60, 110}, {-60, 110}}},
    {4, {{-15, 120}, {15, 120}, {20, 20}, {-20, 20}}},
    {8, {{25, 20}, {50, -10}, {50, -40}, {20, -90}, {-20, -90}, {-50, -40}, {-50, -10},
         {-25, 20}}},
    {4, {{-50, -120}, {50, -120}, {50, -90}, {-50, -90}}},
};
