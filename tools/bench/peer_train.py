#!/usr/bin/env python3
"""The paper's own training program, as its text describes it: the peer of `tinyq bench train`.

PyTorch + Gymnasium CarRacing-v3 (discrete, 5 actions), the seed paper's settings
(../shared/seed, section V-A and IV): gray = 0.299 R + 0.587 G + 0.114 B, rows 0..83,
columns 6..89, scaled to 0..1, 4 frames stacked; the CNN of section IV-A (conv 8x8/4 16,
conv 4x4/2 32, fc 2592-256, fc 256-5, ReLU, Xavier-uniform weights, zero biases); Adam lr 1e-4
(beta 0.9, 0.999, eps 1e-8); gamma 0.99; epsilon 1.0 -> 0.1 linearly over 100,000 steps;
replay 100,000 transitions; batch 32; target network copied every 1,000 steps; one gradient
step (MSE TD loss on the chosen action) per environment step as soon as the replay holds a
batch (tinyq's tq_dqn_default_config: learning_starts 0, action repeat 1). Frames are kept
once each as uint8 in a ring (the stacks are rebuilt from them), so 100,000 transitions take
about 0.7 GB.

After --warm environment steps (default 64, as `tinyq bench train`), --steps environment
steps (default 2000: two 1000-step episodes' worth; an episode that ends earlier is reset and
the count goes on) are timed; prints the same names as `tinyq bench train` plus the seconds of
one 1000-step episode, wall and process CPU time:
    env_steps_per_s V / grad_steps_per_s V / s_per_1000_steps V / cpu_s_per_1000_steps V
Development tool, not a runtime dependency:
    /opt/tqvenv/bin/python tools/bench/peer_train.py --steps 2000 --threads 1
"""
import argparse
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn


def make_net():
    net = nn.Sequential(
        nn.Conv2d(4, 16, 8, stride=4), nn.ReLU(),
        nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
        nn.Flatten(),
        nn.Linear(2592, 256), nn.ReLU(),
        nn.Linear(256, 5))
    for m in net:
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    return net


def preprocess(obs):
    """(96, 96, 3) uint8 -> (84, 84) uint8 gray (rounded), rows 0..83, columns 6..89"""
    rgb = obs[:84, 6:90].astype(np.float32)
    gray = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    return np.clip(np.rint(gray), 0, 255).astype(np.uint8)


class Replay:
    """Transitions over a ring of single frames: slot i holds frame i and the action, reward
    and done of the step that produced frame i + 1; a stack is the 4 frames up to a slot,
    the reset frame repeated at an episode's start."""

    def __init__(self, capacity):
        self.cap = capacity
        self.frames = np.zeros((capacity, 84, 84), np.uint8)  # untouched pages cost nothing
        self.first = np.zeros(capacity, np.int64)  # slot of the episode's first frame
        self.action = np.zeros(capacity, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.valid = np.zeros(capacity, bool)  # slot i has a successor frame
        self.n = 0  # frames written

    def add_frame(self, frame, episode_start):
        i = self.n % self.cap
        self.frames[i] = frame
        self.first[i] = self.n if episode_start else self.first[(self.n - 1) % self.cap]
        self.valid[i] = False
        self.n += 1
        return i

    def set_step(self, i, a, r, d):
        self.action[i], self.reward[i], self.done[i], self.valid[i] = a, r, d, True

    def stack(self, abs_i):
        lo = max(self.first[abs_i % self.cap], abs_i - 3, self.n - self.cap)
        idx = [max(j, lo) % self.cap for j in range(abs_i - 3, abs_i + 1)]
        return self.frames[idx]

    def size(self):
        return int(np.count_nonzero(self.valid[:min(self.n, self.cap)]))

    def sample(self, rng, batch):
        lo = max(0, self.n - self.cap)
        s, s2, a, r, d = [], [], [], [], []
        while len(s) < batch:
            i = int(rng.integers(lo, self.n - 1))
            if not self.valid[i % self.cap]:
                continue
            s.append(self.stack(i))
            s2.append(self.stack(i + 1))
            a.append(self.action[i % self.cap])
            r.append(self.reward[i % self.cap])
            d.append(self.done[i % self.cap])
        f = lambda x: torch.from_numpy(np.stack(x)).float().div_(255.0)
        return (f(s), f(s2), torch.tensor(a), torch.tensor(np.array(r)),
                torch.tensor(np.array(d)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warm", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    env = gym.make("CarRacing-v3", continuous=False)
    online, target = make_net(), make_net()
    target.load_state_dict(online.state_dict())
    opt = torch.optim.Adam(online.parameters(), lr=1e-4, betas=(0.9, 0.999), eps=1e-8)
    replay = Replay(100000)
    gamma, batch, sync, eps_steps = 0.99, 32, 1000, 100000

    obs, _ = env.reset(seed=args.seed)
    slot = replay.add_frame(preprocess(obs), True)
    steps = grads = 0
    t0 = c0 = None
    for k in range(args.warm + args.steps):
        if k == args.warm:
            t0, c0, g0 = time.perf_counter(), time.process_time(), grads
        eps = max(0.1, 1.0 - 0.9 * steps / eps_steps)
        if rng.random() < eps:
            a = int(rng.integers(5))
        else:
            with torch.no_grad():
                x = torch.from_numpy(replay.stack(replay.n - 1)[None]).float().div_(255.0)
                a = int(online(x).argmax(1))
        obs, r, term, trunc, _ = env.step(a)
        steps += 1
        replay.set_step(slot, a, r, float(term))
        slot = replay.add_frame(preprocess(obs), False)  # the step's successor frame
        if term or trunc:  # that frame starts no step; the reset frame starts an episode
            obs, _ = env.reset()
            slot = replay.add_frame(preprocess(obs), True)
        if replay.size() >= batch:
            s, s2, ab, rb, db = replay.sample(rng, batch)
            with torch.no_grad():
                y = rb + gamma * (1 - db) * target(s2).max(1).values
            q = online(s).gather(1, ab[:, None]).squeeze(1)
            loss = nn.functional.mse_loss(q, y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            grads += 1
        if steps % sync == 0:
            target.load_state_dict(online.state_dict())
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    print("threads %d" % args.threads)
    print("agent_steps %d" % args.steps)
    print("env_steps_per_s %.2f" % (args.steps / dt))
    print("grad_steps_per_s %.2f" % ((grads - g0) / dt))
    print("s_per_1000_steps %.3f" % (1000 * dt / args.steps))
    print("cpu_s_per_1000_steps %.3f" % (1000 * dc / args.steps))


if __name__ == "__main__":
    main()
