#!/usr/bin/env python3
"""Dump Gymnasium CarRacing-v3 scene states (what tinyq's tq_scene holds) at chosen steps.

Development helper for the renderer tests: replays a conformance seed's actions in Gymnasium
and writes, for each requested step, OUT/scene_<step>.txt (hull/wheel poses, phases, omegas,
joint angle, t, reward, colours, every road_poly colour) and OUT/gym_obs_<step>.ppm (the
observation Gymnasium returned, to check it equals the conformance frame); the scene files are
kept as tests/data/conformance/seed_S/render_scene_<step>.txt. Rendering tinyq's scene from
these states compares the renderer alone, without physics drift. Skid trails are not dumped.

usage: dump_scene.py --seed S --actions FILE --steps 0,1,50,100 --out DIR
"""
import argparse
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402


def write_ppm(path, obs):
    h, w, _ = obs.shape
    with open(path, "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (w, h))
        f.write(np.ascontiguousarray(obs, dtype=np.uint8).tobytes())


def dump(path, env):
    u = env.unwrapped
    car = u.car
    h = car.hull
    r = repr
    with open(path, "w") as f:
        f.write("t %s\n" % r(float(u.t)))
        f.write("reward %s\n" % r(float(u.reward)))
        f.write("hull %s %s %s %s %s %s\n" % tuple(r(float(v)) for v in (
            h.position[0], h.position[1], h.angle, h.linearVelocity[0], h.linearVelocity[1],
            h.angularVelocity)))
        for i, w in enumerate(car.wheels):
            f.write("wheel %d %s %s %s %s %s\n" % ((i,) + tuple(r(float(v)) for v in (
                w.position[0], w.position[1], w.angle, w.phase, w.omega))))
        f.write("joint %s\n" % r(float(car.wheels[0].joint.angle)))
        f.write("bg %s %s %s\n" % tuple(r(float(c)) for c in u.bg_color))
        f.write("grass %s %s %s\n" % tuple(r(float(c)) for c in u.grass_color))
        f.write("road %d\n" % len(u.road_poly))
        for _, color in u.road_poly:
            f.write("%s %s %s\n" % tuple(r(float(c)) for c in color))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--actions", required=True)
    ap.add_argument("--steps", default="0,1,50,100")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    steps = sorted(int(s) for s in a.steps.split(","))
    actions = [int(line) for line in open(a.actions) if line.strip()]
    os.makedirs(a.out, exist_ok=True)
    env = gym.make("CarRacing-v3", continuous=False)
    obs, _ = env.reset(seed=a.seed)
    step = 0
    for s in steps:
        while step < s:
            obs, *_ = env.step(actions[step])
            step += 1
        dump(os.path.join(a.out, "scene_%d.txt" % s), env)
        write_ppm(os.path.join(a.out, "gym_obs_%d.ppm" % s), obs)


if __name__ == "__main__":
    main()
