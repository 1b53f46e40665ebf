#!/usr/bin/env python3
"""Explains a score difference between tinyq and Gymnasium for one model, track by track.

usage: /opt/tqvenv/bin/python tools/conformance/lockstep.py --model FILE --seed S
           [--episodes N] [--tinyq build/tinyq]

For each track (seed S+i) the model's greedy policy drives closed-loop twice: in Gymnasium's
own CarRacing-v3 (tools/eval_gymnasium.py's policy and preprocessing) and in tinyq
(`tinyq eval --actions`, the frame-level actions of the drive). Both drives see the same
physics and nearly the same pixels, so they take the same actions until one decision differs;
after that the two cars are on different paths and their scores are two samples of the same
policy. The tool prints per track

    seed S tinyq V gym V first_diff F qgap_tq G qgap_gym G pos_err E obs_disagree D/K

F: the first frame whose action differs (-1: none); qgap_*: the margin between the best and
second-best Q-value at that decision on each side's observation (a near tie means the flip is
rounding, not a different scene); pos_err: the largest hull-position difference (m) between
tinyq's and Gymnasium's physics over tinyq's whole action sequence replayed open-loop in both;
D/K: decisions (of K, every action_repeat frames along that open-loop replay) where the network
picks a different action on tinyq's observation than on Gymnasium's. Last line: the means.

Development tool (needs torch, gymnasium[box2d], safetensors, numpy); never used by make test.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import eval_gymnasium as eg  # noqa: E402  (the same network, preprocessing and policy)


def q_values(net, frames):
    with torch.no_grad():
        return net(torch.from_numpy(np.stack(frames)[None].copy()))[0].numpy()


def gap(q):
    s = np.sort(q)
    return float(s[-1] - s[-2])


def gym_closed_loop(net, seed, ar):
    """Gymnasium drive: (score, frame-level actions, decision Q-values by frame)."""
    env = gym.make("CarRacing-v3", continuous=False)
    obs, _ = env.reset(seed=seed)
    stack = [eg.gray_crop(obs)] * 4
    score, acts, qs, done = 0.0, [], {}, False
    while not done:
        q = q_values(net, stack)
        a = int(np.argmax(q))
        qs[len(acts)] = q
        for _ in range(ar):
            obs, r, term, trunc, _ = env.step(a)
            score += float(r)
            acts.append(a)
            if term or trunc:
                done = True
                break
        stack = stack[1:] + [eg.gray_crop(obs)]
    env.close()
    return score, acts, qs


def gym_open_loop(seed, acts):
    """Gymnasium replay of a fixed action list: (hull positions, frames; frame 0 = reset)."""
    env = gym.make("CarRacing-v3", continuous=False)
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    pos, frames = [], [eg.gray_crop(obs)]
    for a in acts:
        obs, _, term, trunc, _ = env.step(a)
        p = u.car.hull.position
        pos.append((float(p[0]), float(p[1])))
        frames.append(eg.gray_crop(obs))
        if term or trunc:
            break
    env.close()
    return np.array(pos), np.stack(frames)


def tinyq_drive(tinyq, model, seed, tmp):
    acts_path = os.path.join(tmp, "acts.txt")
    out = subprocess.run([tinyq, "eval", "--model", model, "--episodes", "1", "--seed",
                          str(seed), "--actions", acts_path], capture_output=True, text=True,
                         check=True).stdout
    score = float(out.split("score ")[1].split()[0])
    acts = [int(x) for x in open(acts_path).read().split()]
    stacks_path = os.path.join(tmp, "stacks.f32")
    out = subprocess.run([tinyq, "rollout", "--seed", str(seed), "--actions", acts_path,
                          "--stacks", stacks_path], capture_output=True, text=True,
                         check=True).stdout
    rows = [line.split(",") for line in out.splitlines() if line[:1].isdigit()]
    pos = np.array([(float(r[2]), float(r[3])) for r in rows])
    frames = np.fromfile(stacks_path, dtype="<f4").reshape(-1, 4, 84, 84)[:, 3]
    return score, acts, pos, frames


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--tinyq", default="build/tinyq")
    a = ap.parse_args()
    if a.episodes < 1 or a.seed < 0:
        ap.error("--episodes must be >= 1 and --seed >= 0")
    net, ar, _ = eg.load_model(a.model)
    torch.set_num_threads(1)
    tot = {"tq": 0.0, "gym": 0.0, "pos": 0.0, "dis": 0, "dec": 0}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.episodes):
            seed = a.seed + i
            g_score, g_acts, g_qs = gym_closed_loop(net, seed, ar)
            t_score, t_acts, t_pos, t_frames = tinyq_drive(a.tinyq, a.model, seed, tmp)
            n = min(len(g_acts), len(t_acts))
            diff = next((f for f in range(n) if g_acts[f] != t_acts[f]), -1)
            o_pos, o_frames = gym_open_loop(seed, t_acts)
            m = min(len(o_pos), len(t_pos))
            pos_err = float(np.max(np.hypot(*(o_pos[:m] - t_pos[:m]).T))) if m else 0.0
            k_frames = min(len(o_frames), len(t_frames))
            dis = dec = 0
            qgap_tq = qgap_gym = float("nan")
            for f in range(0, k_frames - 1, ar):
                idx = [max(0, f - ar * j) for j in (3, 2, 1, 0)]
                qg = q_values(net, o_frames[idx])
                qt = q_values(net, t_frames[idx])
                dec += 1
                dis += int(np.argmax(qg) != np.argmax(qt))
                if f == diff - diff % ar and diff >= 0:
                    qgap_tq, qgap_gym = gap(qt), gap(g_qs.get(f, qg))
            print(f"seed {seed} tinyq {t_score:.1f} gym {g_score:.1f} first_diff {diff} "
                  f"qgap_tq {qgap_tq:.4f} qgap_gym {qgap_gym:.4f} pos_err {pos_err:.2e} "
                  f"obs_disagree {dis}/{dec}", flush=True)
            tot["tq"] += t_score
            tot["gym"] += g_score
            tot["pos"] = max(tot["pos"], pos_err)
            tot["dis"] += dis
            tot["dec"] += dec
    n = a.episodes
    print(f"episodes {n} tinyq_mean {tot['tq'] / n:.1f} gym_mean {tot['gym'] / n:.1f} "
          f"pos_err_max {tot['pos']:.2e} obs_disagree {tot['dis']}/{tot['dec']} "
          f"({100.0 * tot['dis'] / max(tot['dec'], 1):.2f} %)")


if __name__ == "__main__":
    main()
