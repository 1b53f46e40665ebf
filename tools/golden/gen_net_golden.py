#!/usr/bin/env python3
"""Golden vectors for tinyq's float32 network (development tool; needs torch + numpy).

Writes tests/data/net_golden.f32 (raw little-endian float32 arrays, concatenated) and
tests/data/net_golden.txt (manifest: "meta KEY VALUE", "value NAME %.9g" scalars and
"array NAME OFFSET COUNT", offsets and counts in floats).

Everything is reproducible in C without storing the 677,429 weights:
  * weights: Xavier-uniform from tinyq's PCG32 (tq_rng_seed(SEED, STREAM), one tq_rng_f32
    draw per weight in block order, w = (2u - 1) * sqrtf(6 / (fan_in + fan_out)), float32),
    exactly tq_net_init_f32; then biases b[j] = float(j*37 % 11 - 5) * 0.05f per bias
    tensor (nonzero so the forward's bias adds are tested);
  * inputs: x[i] = float(((i * 2654435761 + salt) mod 2^32) >> 24) / 255 over the flat
    (32, 4, 84, 84) index, salt 0 for s and SALT2 for s';
  * actions a[i] = (3 i + 1) % 5, rewards r[i] = (i % 7 - 3) * 0.25, done[i] = (i % 8 == 7).
Stored: Q(s), the TD targets (target network = initial weights, gamma 0.99), MSE and Huber
losses with dL/dQ, every parameter gradient of the MSE loss (fc1.weight as every 61st element
plus its L2 norm; all tensors' L2 norms), then three Adam steps (lr 1e-4, betas 0.9/0.999,
eps 1e-8, clip_grad_norm_ to MAX_NORM before each step): losses, pre-clip norms, Q(s) after
the steps and the parameter changes (fc1.weight sampled as above) -- the end-to-end check.
Exact Adam check (generator version 2): Adam is element-wise, so for a subset of elements per
tensor (every ADAM_STRIDE[name]-th element, all of the small tensors, plus the ADAM_SMALLEST
elements not already taken whose smallest |gradient| over the three steps is least and nonzero)
it stores the flat index within the tensor ("adam.idx.NAME", float32, exact below 2^24), the
initial value ("adam.p0.NAME"), and for each step k the clipped gradient Adam consumed
("adamK.grad.NAME") and the update it added to the parameter before rounding into it
("adamK.upd.NAME"), taken from a second torch.optim.Adam over zero-valued copies of the
parameters fed the same gradients and zeroed before each step (0 + update is exact). The
generator asserts that the copy's m and v equal the real optimizer's bit for bit and that
p_k = float(p_(k-1) + upd_k).
Usage: tools/golden/gen_net_golden.py [OUTDIR]   (default tests/data)
"""
import datetime
import os
import platform
import sys

import numpy as np
import torch
import torch.nn as nn

SEED, STREAM = 1234, 7
SALT2 = 0x9E3779B9
N = 32
GAMMA = 0.99
LR = 1e-4
MAX_NORM = 1.0
FC1_STRIDE = 61
VERSION = 2
ADAM_STRIDE = {"conv1.weight": 4, "conv2.weight": 8, "fc1.weight": 4 * FC1_STRIDE}  # others: 1
ADAM_SMALLEST = 32
M64 = (1 << 64) - 1
PCG_MULT = 6364136223846793005

TENSORS = [  # name, shape (PyTorch)
    ("conv1.weight", (16, 4, 8, 8)), ("conv1.bias", (16,)),
    ("conv2.weight", (32, 16, 4, 4)), ("conv2.bias", (32,)),
    ("fc1.weight", (256, 2592)), ("fc1.bias", (256,)),
    ("fc2.weight", (5, 256)), ("fc2.bias", (5,)),
]


class Pcg32:
    """tinyq's tq_rng (PCG32 XSH-RR) bit for bit."""

    def __init__(self, seed, stream):
        self.state, self.inc = 0, ((stream << 1) | 1) & M64
        self.u32()
        self.state = (self.state + seed) & M64
        self.u32()

    def u32(self):
        old = self.state
        self.state = (old * PCG_MULT + self.inc) & M64
        xs = (((old >> 18) ^ old) >> 27) & 0xFFFFFFFF
        rot = old >> 59
        return ((xs >> rot) | (xs << ((32 - rot) & 31))) & 0xFFFFFFFF

    def f32_array(self, count):
        u = np.fromiter((self.u32() >> 8 for _ in range(count)), dtype=np.uint32, count=count)
        return u.astype(np.float32) * np.float32(1.0 / 16777216.0)


def init_params():
    rng = Pcg32(SEED, STREAM)
    out = []
    for name, shape in TENSORS:
        count = int(np.prod(shape))
        if len(shape) == 1:
            j = np.arange(count)
            out.append(((j * 37 % 11) - 5).astype(np.float32) * np.float32(0.05))
            continue
        receptive = shape[2] * shape[3] if len(shape) == 4 else 1
        fan_in, fan_out = shape[1] * receptive, shape[0] * receptive
        a = np.sqrt(np.float32(6.0) / np.float32(fan_in + fan_out), dtype=np.float32)
        u = rng.f32_array(count)
        out.append((np.float32(2.0) * u - np.float32(1.0)) * a)
    return out


def make_inputs(salt):
    i = np.arange(N * 4 * 84 * 84, dtype=np.uint64)
    h = (i * np.uint64(2654435761) + np.uint64(salt)) & np.uint64(0xFFFFFFFF)
    x = (h >> np.uint64(24)).astype(np.float32) / np.float32(255.0)
    return torch.from_numpy(x.reshape(N, 4, 84, 84))


def make_net(params):
    net = nn.Sequential(nn.Conv2d(4, 16, 8, stride=4), nn.ReLU(),
                        nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(), nn.Flatten(),
                        nn.Linear(2592, 256), nn.ReLU(), nn.Linear(256, 5))
    with torch.no_grad():
        for p, (name, shape), v in zip(net.parameters(), TENSORS, params):
            assert tuple(p.shape) == shape, name
            p.copy_(torch.from_numpy(v.reshape(shape)))
    return net


def sampled(name, arr):
    """full tensor, or every FC1_STRIDE-th element of fc1.weight"""
    flat = np.asarray(arr, dtype=np.float32).reshape(-1)
    return flat[::FC1_STRIDE] if name == "fc1.weight" else flat


def main():
    outdir = sys.argv[1] if len(sys.argv) > 1 else "tests/data"
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    arrays, values = [], []

    def add(name, arr):
        arrays.append((name, np.ascontiguousarray(np.asarray(arr, dtype=np.float32).reshape(-1))))

    params0 = init_params()
    online, target = make_net(params0), make_net(params0)
    s, s2 = make_inputs(0), make_inputs(SALT2)
    idx = np.arange(N)
    a = torch.from_numpy((3 * idx + 1) % 5)
    r = torch.from_numpy(((idx % 7) - 3).astype(np.float32) * np.float32(0.25))
    done = torch.from_numpy((idx % 8 == 7).astype(np.float32))

    with torch.no_grad():
        q_next = target(s2)
        y = r + GAMMA * (1 - done) * q_next.max(1).values
    add("q_next", q_next.numpy())
    add("target", y.numpy())

    # losses and dL/dQ for MSE and Huber
    for kind, fn in (("mse", nn.functional.mse_loss), ("huber", nn.functional.huber_loss)):
        q = online(s)
        q.retain_grad()
        loss = fn(q.gather(1, a[:, None]).squeeze(1), y)
        online.zero_grad()
        loss.backward()
        values.append(("loss_" + kind, loss.item()))
        add("dq_" + kind, q.grad.numpy())
        if kind == "mse":
            add("q", q.detach().numpy())
            for (name, _), p in zip(TENSORS, online.parameters()):
                g = p.grad.detach().numpy()
                add("grad." + name, sampled(name, g))
                values.append(("gradnorm." + name, float(np.linalg.norm(g.astype(np.float64)))))

    # three Adam steps with clipping; a shadow Adam over zeros gives each step's exact update
    params = list(online.parameters())
    shadow = [torch.zeros_like(p, requires_grad=True) for p in params]
    opt = torch.optim.Adam(params, lr=LR, betas=(0.9, 0.999), eps=1e-8)
    sopt = torch.optim.Adam(shadow, lr=LR, betas=(0.9, 0.999), eps=1e-8)
    grads, upds = [], []  # per step: per tensor, flat float32 arrays
    for step in range(1, 4):
        q = online(s)
        loss = nn.functional.mse_loss(q.gather(1, a[:, None]).squeeze(1), y)
        opt.zero_grad()
        loss.backward()
        norm = nn.utils.clip_grad_norm_(params, MAX_NORM)
        before = [p.detach().numpy().reshape(-1).copy() for p in params]
        with torch.no_grad():
            for p, z in zip(params, shadow):
                z.zero_()
                z.grad = p.grad.detach().clone()
        opt.step()
        sopt.step()
        g_k = [p.grad.detach().numpy().reshape(-1).copy() for p in params]
        u_k = [z.detach().numpy().reshape(-1).copy() for z in shadow]
        for p, z, b, u in zip(params, shadow, before, u_k):
            st, sst = opt.state[p], sopt.state[z]
            assert torch.equal(st["exp_avg"], sst["exp_avg"])
            assert torch.equal(st["exp_avg_sq"], sst["exp_avg_sq"])
            assert np.array_equal(p.detach().numpy().reshape(-1), b + u)  # float32 add
        grads.append(g_k)
        upds.append(u_k)
        values.append(("adam%d.loss" % step, loss.item()))
        values.append(("adam%d.gradnorm" % step, norm.item()))
    with torch.no_grad():
        add("adam3.q", online(s).numpy())
        for (name, _), p, p0 in zip(TENSORS, online.parameters(), params0):
            delta = p.detach().numpy().reshape(-1) - p0  # float32 - float32, exact here
            add("adam3.delta." + name, sampled(name, delta))
    for t, ((name, _), p0) in enumerate(zip(TENSORS, params0)):
        count = p0.size
        idx = np.arange(0, count, ADAM_STRIDE.get(name, 1))
        if idx.size < count:  # the smallest nonzero gradients, where end to end is hardest
            gmin = np.min(np.abs(np.stack([grads[k][t] for k in range(3)])), axis=0)
            cand = np.setdiff1d(np.nonzero(gmin > 0)[0], idx)
            pick = cand[np.argsort(gmin[cand], kind="stable")[:ADAM_SMALLEST]]
            idx = np.sort(np.concatenate([idx, pick]))
        assert count < (1 << 24)
        add("adam.idx." + name, idx.astype(np.float32))
        add("adam.p0." + name, p0[idx])
        for k in range(3):
            add("adam%d.grad.%s" % (k + 1, name), grads[k][t][idx])
            add("adam%d.upd.%s" % (k + 1, name), upds[k][t][idx])

    os.makedirs(outdir, exist_ok=True)
    with open(os.path.join(outdir, "net_golden.f32"), "wb") as f:
        for _, arr in arrays:
            f.write(arr.astype("<f4").tobytes())
    with open(os.path.join(outdir, "net_golden.txt"), "w") as f:
        f.write("# tinyq network golden vectors; regenerate with tools/golden/gen_net_golden.py\n")
        meta = [("generator", "tools/golden/gen_net_golden.py"), ("version", VERSION),
                ("torch", torch.__version__), ("numpy", np.__version__),
                ("python", platform.python_version()),
                ("date", datetime.date.today().isoformat()), ("seed", SEED), ("stream", STREAM),
                ("salt2", SALT2), ("batch", N), ("gamma", GAMMA), ("lr", LR),
                ("max_norm", MAX_NORM), ("fc1_stride", FC1_STRIDE),
                ("adam_smallest", ADAM_SMALLEST)]
        for k, v in meta:
            f.write("meta %s %s\n" % (k, v))
        for k, v in values:
            f.write("value %s %.9g\n" % (k, v))
        off = 0
        for name, arr in arrays:
            f.write("array %s %d %d\n" % (name, off, arr.size))
            off += arr.size
    print("wrote %d floats, %d scalars to %s" % (off, len(values), outdir))


if __name__ == "__main__":
    main()
