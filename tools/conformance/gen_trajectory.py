#!/usr/bin/env python3
"""Writes a Gymnasium CarRacing-v3 reference run for `tinyq rollout`: OUT/actions.txt (random
discrete actions, each held 4 steps, numpy seed ASEED) and OUT/trajectory.csv in the
conformance format. Development tool only (/opt/tqvenv/bin/python).
usage: gen_trajectory.py SEED STEPS OUT_DIR [ASEED]"""
import os
import sys

import numpy as np

import gymnasium as gym

seed, steps, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
aseed = int(sys.argv[4]) if len(sys.argv) > 4 else 123
os.makedirs(out, exist_ok=True)
rng = np.random.default_rng(aseed)
env = gym.make("CarRacing-v3", continuous=False)
env.reset(seed=seed)
u = env.unwrapped
with open(os.path.join(out, "actions.txt"), "w") as fa, \
        open(os.path.join(out, "trajectory.csv"), "w") as ft:
    ft.write("step,action,x,y,angle,vx,vy,reward,tiles_visited,terminated,truncated\n")
    a = 0
    for i in range(1, steps + 1):
        if (i - 1) % 4 == 0:
            a = int(rng.integers(5))
        fa.write(f"{a}\n")
        _, r, term, trunc, _ = env.step(a)
        h = u.car.hull
        ft.write(f"{i},{a},{h.position[0]!r},{h.position[1]!r},{h.angle!r},"
                 f"{h.linearVelocity[0]!r},{h.linearVelocity[1]!r},{float(r)!r},"
                 f"{u.tile_visited_count},{int(term)},{int(trunc)}\n")
        if term or trunc:
            break
env.close()
