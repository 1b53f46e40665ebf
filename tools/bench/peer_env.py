#!/usr/bin/env python3
"""Peer benchmark for `tinyq bench env`: Gymnasium CarRacing-v3 on this machine.

Prints the same line names as tinyq: env_render (1 = the observation is rendered each step),
env_steps, env_steps_per_s. Random discrete actions (seeded), one thread, episodes reset when
they end (reset time excluded, as in tinyq). --no-render times only what tinyq's physics-only
mode does: the car update and world.Step (Gymnasium has no switch for this, so the step is
re-assembled from its parts: controls, car.step, world.Step, reward bookkeeping).

Development tool only (needs gymnasium[box2d] in a venv):
    /opt/tqvenv/bin/python tools/bench/peer_env.py --steps 2000
    /opt/tqvenv/bin/python tools/bench/peer_env.py --steps 20000 --no-render
"""
import argparse
import time

import gymnasium as gym
import numpy as np


def physics_step(env, action):
    """CarRacing.step without render: same controls and physics as Gymnasium's step."""
    u = env.unwrapped
    steer = -0.6 * (action == 1) + 0.6 * (action == 2)
    u.car.steer(steer)
    u.car.gas(0.2 * (action == 3))
    u.car.brake(0.8 * (action == 4))
    u.car.step(1.0 / 50)
    u.world.Step(1.0 / 50, 6 * 30, 2 * 30)
    u.t += 1.0 / 50
    u.reward -= 0.1
    x, y = u.car.hull.position
    return abs(x) > 2000 / 6 or abs(y) > 2000 / 6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-render", action="store_true")
    a = ap.parse_args()

    env = gym.make("CarRacing-v3", continuous=False)
    rng = np.random.default_rng(a.seed)
    env.reset(seed=a.seed)
    steps = 0
    elapsed = 0.0
    t_in_episode = 0
    while steps < a.steps:
        act = int(rng.integers(5))
        t0 = time.perf_counter()
        if a.no_render:
            done = physics_step(env, act)
        else:
            _, _, term, trunc, _ = env.step(act)
            done = term or trunc
        elapsed += time.perf_counter() - t0
        steps += 1
        t_in_episode += 1
        if done or t_in_episode >= 1000:
            env.reset()
            t_in_episode = 0
    print(f"env_render {0 if a.no_render else 1}")
    print(f"env_steps {steps}")
    print(f"env_steps_per_s {steps / elapsed:.1f}")


if __name__ == "__main__":
    main()
