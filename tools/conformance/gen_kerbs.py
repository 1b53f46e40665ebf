#!/usr/bin/env python3
"""Writes tests/data/conformance/seed_S/kerbs.csv from Gymnasium CarRacing-v3: for every tile
index i that has a kerb, its quad from env.unwrapped.road_poly (float64, repr) and colour.
Development tool only (run with /opt/tqvenv/bin/python from the repository root)."""
import sys

import gymnasium as gym

seeds = [int(s) for s in sys.argv[1:]] or [0, 1, 2, 36]
for seed in seeds:
    env = gym.make("CarRacing-v3", continuous=False)
    env.reset(seed=seed)
    u = env.unwrapped
    rows = []
    tile = -1
    for poly, color in u.road_poly:
        c = tuple(int(v) for v in color)
        if c in ((255, 255, 255), (255, 0, 0)):
            rows.append((tile, 1 if c == (255, 0, 0) else 0, poly))
        else:
            tile += 1
    with open(f"tests/data/conformance/seed_{seed}/kerbs.csv", "w") as f:
        f.write("index,red,x0,y0,x1,y1,x2,y2,x3,y3\n")
        for i, red, poly in rows:
            f.write(f"{i},{red}," + ",".join(repr(float(v)) for p in poly for v in p) + "\n")
    env.close()
