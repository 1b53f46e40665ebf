#!/usr/bin/env python3
"""Dump Gymnasium CarRacing-v3 scene states (what tinyq's tq_scene holds) at chosen steps.

Development helper for the renderer tests: replays a conformance seed's actions in Gymnasium
and writes, for each requested step, OUT/scene_<step>.txt (hull/wheel poses, phases, omegas,
joint angle, t, reward, colours, every road_poly colour) and OUT/gym_obs_<step>.ppm (the
observation Gymnasium returned, to check it equals the conformance frame) and
OUT/gym_view_<step>.ppm (env.render(), the big view); the scene files are
kept as tests/data/conformance/seed_S/render_scene_<step>.txt. Rendering tinyq's scene from
these states compares the renderer alone, without physics drift (steps 0,1,50,100,200,299 of
seeds 0, 1, 2, 36 are in tests/data). Gymnasium's observations come from pygame-ce in the
conformance data; plain pygame draws the car's outline a few pixels differently, so compare
gym_obs_*.ppm with the committed frames statistically (scene states are equal either way).

The other numbers the tests say come from Gymnasium are printed by:
  --trails     the skid trails (car.particles) after the scripted brake/steer run of
               tests/test_racing.c's test_skid_trails_match_gymnasium: number of trails,
               points per trail, colours, trail 29's points 0 and 2, the hull position
  --randomize  domain_randomize=True colours: reset(seed=0), reset(), reset() (track length,
               road, background and grass colours, road_poly[0]'s colour), then
               reset(seed=0, options={"randomize": False}), as test_domain_randomize holds
  --full-gas   continuous (0, 1, 0) on seed 0 (test_continuous_full_gas_spec_values, spec
               section 14): hull mass, then at steps 1, 10, 50, 100 the reward so far, tiles,
               hull pose and velocity, wheel 0 and 2 omega and wheel 2's gas
  --unseeded   track lengths of reset(seed=0), reset(), reset()
               (test_unseeded_reset_continues_stream)

usage: dump_scene.py --seed S --actions FILE --steps 0,1,50,100 --out DIR
       dump_scene.py --trails | --randomize | --full-gas | --unseeded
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


# (action, steps) repeated 4 times on seed 0: skids on grass (test_skid_trails_match_gymnasium)
TRAIL_SCRIPT = [(3, 60), (4, 15), (1, 10), (3, 30), (4, 15), (2, 12)]


def print_trails():
    env = gym.make("CarRacing-v3", continuous=False)
    env.reset(seed=0)
    for _ in range(4):
        for action, n in TRAIL_SCRIPT:
            for _ in range(n):
                env.step(action)
    car = env.unwrapped.car
    ps = car.particles
    print("trails %d" % len(ps))
    print("points", ", ".join(str(len(p.poly)) for p in ps))
    print("colours", sorted(set(tuple(int(c) for c in p.color) for p in ps)),
          "grass", sorted(set(bool(p.grass) for p in ps)))
    print("trail 29 point 0 %r %r, point 2 x %r" % (float(ps[29].poly[0][0]),
          float(ps[29].poly[0][1]), float(ps[29].poly[2][0])))
    print("hull %r %r" % (float(car.hull.position[0]), float(car.hull.position[1])))


def print_randomize():
    env = gym.make("CarRacing-v3", domain_randomize=True)
    for k in range(3):
        if k == 0:
            env.reset(seed=0)
        else:
            env.reset()
        u = env.unwrapped
        print("reset %d: tiles %d road %r bg %r grass %r road_poly[0] %r" % (
            k, len(u.track), [float(c) for c in u.road_color], [float(c) for c in u.bg_color],
            [float(c) for c in u.grass_color], [float(c) for c in u.road_poly[0][1]]))
    env.reset(seed=0, options={"randomize": False})
    u = env.unwrapped
    print("reset(seed=0, randomize=False): tiles %d grass %r" % (
        len(u.track), [float(c) for c in u.grass_color]))


def print_full_gas():
    env = gym.make("CarRacing-v3", continuous=True)
    env.reset(seed=0)
    u = env.unwrapped
    print("hull mass %r" % float(u.car.hull.mass))
    total = 0.0
    for i in range(1, 101):
        _, r, *_ = env.step(np.array([0.0, 1.0, 0.0]))
        total += r
        if i in (1, 10, 50, 100):
            h, w = u.car.hull, u.car.wheels
            print("step %d: reward %r sum %r tiles %d hull %r %r v %r %r |v| %r "
                  "omega0 %r omega2 %r gas2 %r" % (
                      i, float(r), total, u.tile_visited_count, float(h.position[0]),
                      float(h.position[1]), float(h.linearVelocity[0]),
                      float(h.linearVelocity[1]), float(np.hypot(*h.linearVelocity)),
                      float(w[0].omega), float(w[2].omega), float(w[2].gas)))


def print_unseeded():
    env = gym.make("CarRacing-v3", continuous=False)
    env.reset(seed=0)
    n = [len(env.unwrapped.track)]
    for _ in range(2):
        env.reset()
        n.append(len(env.unwrapped.track))
    print("tracks", n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trails", action="store_true", help="print the skid-trail reference")
    ap.add_argument("--randomize", action="store_true", help="print the colour reference")
    ap.add_argument("--full-gas", action="store_true", help="print the full-gas reference")
    ap.add_argument("--unseeded", action="store_true", help="print unseeded track lengths")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--actions")
    ap.add_argument("--steps", default="0,1,50,100")
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.trails:
        return print_trails()
    if a.randomize:
        return print_randomize()
    if a.full_gas:
        return print_full_gas()
    if a.unseeded:
        return print_unseeded()
    if a.seed is None or a.actions is None or a.out is None:
        ap.error("--seed, --actions and --out are required "
                 "(or --trails, --randomize, --full-gas, --unseeded)")
    steps = sorted(int(s) for s in a.steps.split(","))
    actions = [int(line) for line in open(a.actions) if line.strip()]
    os.makedirs(a.out, exist_ok=True)
    env = gym.make("CarRacing-v3", continuous=False, render_mode="rgb_array")
    obs, _ = env.reset(seed=a.seed)
    step = 0
    for s in steps:
        while step < s:
            obs, *_ = env.step(actions[step])
            step += 1
        dump(os.path.join(a.out, "scene_%d.txt" % s), env)
        write_ppm(os.path.join(a.out, "gym_obs_%d.ppm" % s), obs)
        # the 600x400 view with skid marks (seed 0 step 100 is tests/data's view_100.png)
        write_ppm(os.path.join(a.out, "gym_view_%d.ppm" % s), env.render())


if __name__ == "__main__":
    main()
