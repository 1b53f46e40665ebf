#!/usr/bin/env python3
"""Runs a tinyq model (safetensors) in Gymnasium's own CarRacing-v3 (discrete actions), so a
model trained on tinyq's simulator can be checked in the original environment.

usage: /opt/tqvenv/bin/python tools/eval_gymnasium.py --model FILE --episodes N --seed S
           [--action-repeat K] [--max-steps N] [--stacks FILE]

As `tinyq eval` (../shared contracts): the greedy policy (first largest Q-value), episode i on
reset(seed=S+i), full episodes (until terminated or truncated; Gymnasium's limit is 1000 frames),
the model's own action repeat (its __metadata__ "action_repeat"; a file without metadata, e.g.
one saved by PyTorch, has 1): the agent chooses every K frames, the action is repeated K times
and the frame stack holds the last frame of each block. Preprocessing as DESIGN.md:
gray = (299 R + 587 G + 114 B + 500) // 1000 (round half up of 0.299R+0.587G+0.114B), rows
0..83, columns 6..89, / 255, a stack of 4 (oldest first) with the reset frame repeated 4 times.
Each episode gets a fresh environment, as tinyq recreates its Box2D world at every reset.
Prints per episode (I = 0, 1, ..., with tinyq eval's number formats)
    episode I seed S score V tiles T steps K
(score = sum of rewards, tiles = tiles visited, steps = environment frames) and last
    episodes N score_mean V score_std V tiles_mean V steps_mean V
(score_std is the population standard deviation). --stacks FILE writes the network input of every
decision of the first episode in the format of `tinyq infer --input` (raw little-endian float32,
(N, 4, 84, 84)) and the greedy actions chosen, one a line, to FILE.actions, so the same
decisions can be checked with `tinyq infer --model MODEL --input FILE`. Development tool: needs torch, safetensors,
numpy and gymnasium[box2d]; never used by `make test`."""
import argparse
import math
import sys

import gymnasium as gym
import numpy as np
import torch
from safetensors import safe_open

NAMES = {"conv1.weight": (16, 4, 8, 8), "conv1.bias": (16,), "conv2.weight": (32, 16, 4, 4),
         "conv2.bias": (32,), "fc1.weight": (256, 2592), "fc1.bias": (256,),
         "fc2.weight": (5, 256), "fc2.bias": (5,)}


class Net(torch.nn.Module):
    """The paper's network with DESIGN.md's tensor names."""

    def __init__(self):
        super().__init__()
        self.conv1 = torch.nn.Conv2d(4, 16, 8, stride=4)
        self.conv2 = torch.nn.Conv2d(16, 32, 4, stride=2)
        self.fc1 = torch.nn.Linear(2592, 256)
        self.fc2 = torch.nn.Linear(256, 5)

    def forward(self, x):
        x = torch.relu(self.conv1(x))
        x = torch.relu(self.conv2(x))
        x = torch.relu(self.fc1(x.flatten(1)))  # (C, H, W) order, as tinyq
        return self.fc2(x)


def load_model(path):
    """(network, action_repeat) from a tinyq / PyTorch safetensors file."""
    try:
        with safe_open(path, framework="pt") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as e:  # OSError, SafetensorError
        sys.exit(f"eval_gymnasium: {path}: {e}")
    if set(tensors) != set(NAMES):
        sys.exit(f"eval_gymnasium: {path}: tensors {sorted(tensors)}, expected {sorted(NAMES)}")
    for k, shape in NAMES.items():
        if tuple(tensors[k].shape) != shape or tensors[k].dtype != torch.float32:
            sys.exit(f"eval_gymnasium: {path}: tensor '{k}': {tensors[k].dtype} "
                     f"{list(tensors[k].shape)}, expected float32 {list(shape)}")
    ar = meta.get("action_repeat", "1")
    if not ar.isdigit() or not 1 <= int(ar) <= 1000:
        sys.exit(f"eval_gymnasium: {path}: metadata action_repeat '{ar}' is not 1..1000")
    net = Net()
    net.load_state_dict(tensors, strict=True)
    net.eval()
    return net, int(ar), meta


def gray_crop(obs):
    """(96, 96, 3) uint8 -> (84, 84) float32 gray / 255, DESIGN.md's preprocessing."""
    o = obs.astype(np.int32)
    g = (299 * o[..., 0] + 587 * o[..., 1] + 114 * o[..., 2] + 500) // 1000
    return g[0:84, 6:90].astype(np.float32) / np.float32(255.0)


def run_episode(net, seed, action_repeat, max_steps, record=None):
    kwargs = {"continuous": False}
    if max_steps is not None:
        kwargs["max_episode_steps"] = max_steps
    env = gym.make("CarRacing-v3", **kwargs)
    obs, _ = env.reset(seed=seed)
    frame = gray_crop(obs)
    stack = [frame] * 4
    score, steps, done = 0.0, 0, False
    while not done:
        x = torch.from_numpy(np.stack(stack)[None])
        with torch.no_grad():
            q = net(x)[0].numpy()
        action = int(np.argmax(q))  # the first largest, as tinyq
        if record is not None:
            record.append((x.numpy().astype("<f4").tobytes(), action))
        for _ in range(action_repeat):
            obs, reward, terminated, truncated, _ = env.step(action)
            score += float(reward)
            steps += 1
            if terminated or truncated:
                done = True
                break
        stack = stack[1:] + [gray_crop(obs)]
    tiles = int(env.unwrapped.tile_visited_count)
    env.close()
    return score, tiles, steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--action-repeat", type=int, default=None,
                    help="override the model's metadata action_repeat")
    ap.add_argument("--max-steps", type=int, default=None,
                    help="episode frame limit (default: Gymnasium's 1000)")
    ap.add_argument("--stacks", default=None,
                    help="write episode 1's network inputs here (and the actions to FILE.actions)")
    a = ap.parse_args()
    if a.episodes < 1 or a.seed < 0:
        ap.error("--episodes must be >= 1 and --seed >= 0")
    net, ar, _ = load_model(a.model)
    if a.action_repeat is not None:
        if a.action_repeat < 1:
            ap.error("--action-repeat must be >= 1")
        ar = a.action_repeat
    torch.set_num_threads(1)
    scores, tiles, steps = [], [], []
    for i in range(a.episodes):
        record = [] if a.stacks and i == 0 else None
        s, t, k = run_episode(net, a.seed + i, ar, a.max_steps, record)
        if record is not None:
            with open(a.stacks, "wb") as f:
                f.write(b"".join(r[0] for r in record))
            with open(a.stacks + ".actions", "w") as f:
                f.write("".join(f"{r[1]}\n" for r in record))
        scores.append(s)
        tiles.append(t)
        steps.append(k)
        print(f"episode {i} seed {a.seed + i} score {s:.4f} tiles {t} steps {k}", flush=True)
    n = len(scores)
    mean = sum(scores) / n
    std = math.sqrt(sum((s - mean) ** 2 for s in scores) / n)
    print(f"episodes {n} score_mean {mean:.4f} score_std {std:.4f} "
          f"tiles_mean {sum(tiles) / n:.2f} steps_mean {sum(steps) / n:.1f}")


if __name__ == "__main__":
    main()
