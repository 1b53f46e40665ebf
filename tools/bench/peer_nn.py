#!/usr/bin/env python3
"""PyTorch peer of `tinyq bench nn` (development tool, not a runtime dependency).

Same network (paper §IV-A), same train step as tinyq's benchmark: batch 32, online forward +
MSE TD loss on the chosen action + backward, target forward on the next states (no grad),
gradient-norm clipping, Adam. Single thread. Prints the same line names as `tinyq bench nn`:
    train_step_ms V / train_step_cpu_ms V / train_gflops V / forward_ms V / forward_cpu_ms V /
    forward_gflops V
Usage: tools/bench/peer_nn.py [--iters N] [--threads T] [--batch B]
"""
import argparse
import time

import torch
import torch.nn as nn

# multiply-adds counted as 2 FLOPs; must match tools/tinyq/bench_nn.c
FWD_FLOPS = 2 * (16 * 400 * 256 + 32 * 81 * 256 + 256 * 2592 + 5 * 256)
# backward: dW of all layers, dX of every layer but conv1 (the input needs no gradient)
BWD_FLOPS = 2 * (16 * 400 * 256 + 2 * 32 * 81 * 256 + 2 * 256 * 2592 + 2 * 5 * 256)


def make_net():
    return nn.Sequential(
        nn.Conv2d(4, 16, 8, stride=4), nn.ReLU(),
        nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
        nn.Flatten(),
        nn.Linear(2592, 256), nn.ReLU(),
        nn.Linear(256, 5))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=32)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    online, target = make_net(), make_net()
    target.load_state_dict(online.state_dict())
    opt = torch.optim.Adam(online.parameters(), lr=1e-4, betas=(0.9, 0.999), eps=1e-8)
    n = args.batch
    s = torch.randint(0, 256, (n, 4, 84, 84)).float() / 255
    s2 = torch.randint(0, 256, (n, 4, 84, 84)).float() / 255
    a = torch.randint(0, 5, (n,))
    r = torch.rand(n)
    done = torch.zeros(n)

    def train_step():
        with torch.no_grad():
            tgt = r + 0.99 * (1 - done) * target(s2).max(1).values
        q = online(s).gather(1, a[:, None]).squeeze(1)
        loss = nn.functional.mse_loss(q, tgt)
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(online.parameters(), 10.0)
        opt.step()

    def best_ms(fn, iters, clock=time.perf_counter):
        for _ in range(3):
            fn()
        ts = []
        for _ in range(iters):
            t0 = clock()
            fn()
            ts.append(clock() - t0)
        ts.sort()
        return 1e3 * ts[len(ts) // 2]  # median

    ms = best_ms(train_step, args.iters)
    print("train_step_ms %.3f" % ms)
    # process CPU time, all threads (as tinyq's train_step_cpu_ms)
    print("train_step_cpu_ms %.3f" % best_ms(train_step, args.iters, time.process_time))
    print("train_gflops %.2f" % (n * (2 * FWD_FLOPS + BWD_FLOPS) / (ms * 1e6)))
    x1 = s[:1].clone()
    with torch.no_grad():
        ms1 = best_ms(lambda: online(x1), args.iters * 10)
    print("forward_ms %.4f" % ms1)
    with torch.no_grad():
        print("forward_cpu_ms %.4f" % best_ms(lambda: online(x1), args.iters * 10,
                                              time.process_time))
    print("forward_gflops %.2f" % (FWD_FLOPS / (ms1 * 1e6)))


if __name__ == "__main__":
    main()
