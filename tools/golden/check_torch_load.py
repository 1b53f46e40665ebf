#!/usr/bin/env python3
"""PyTorch interop check for tinyq's safetensors files (PyTorch is a development tool only).

  check_torch_load.py FILE [FILE...]
      Loads each file with safetensors.torch.load_file (FILE may be .gz) into the network as
      PyTorch defines it (conv1, conv2, fc1, fc2; load_state_dict(strict=True)) and checks
      that the tensors, taken in tinyq's block order, are the file's data section byte for
      byte. Use it on files tinyq wrote, e.g. tests/data/st_net_block.safetensors.gz (what
      tinyq's writer produces, pinned by tests/test_safetensors.c).
  check_torch_load.py --tinyq BUILD/tinyq [--samples N] [--seed S] [FILE...]
      Also saves a PyTorch-initialised network with safetensors.torch.save_file, runs
      `tinyq infer` on it and on every FILE with random inputs, and compares the Q-values with
      PyTorch's forward (float32) and the greedy actions.
Exit status 0 when every check passes.
"""
import argparse
import gzip
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from safetensors.torch import load_file, save_file

BLOCK_ORDER = ["conv1.weight", "conv1.bias", "conv2.weight", "conv2.bias",
               "fc1.weight", "fc1.bias", "fc2.weight", "fc2.bias"]


class Net(nn.Module):
    """The paper's network (DESIGN.md): 4x84x84 -> 16@8x8/4 -> 32@4x4/2 -> 256 -> 5."""

    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(4, 16, 8, stride=4)
        self.conv2 = nn.Conv2d(16, 32, 4, stride=2)
        self.fc1 = nn.Linear(2592, 256)
        self.fc2 = nn.Linear(256, 5)

    def forward(self, x):
        x = F.relu(self.conv1(x))
        x = F.relu(self.conv2(x))
        x = F.relu(self.fc1(x.flatten(1)))
        return self.fc2(x)


def plain_copy(path, tmpdir):
    """path itself, or a decompressed copy of a .gz"""
    if not path.endswith(".gz"):
        return path
    out = os.path.join(tmpdir, os.path.basename(path)[:-3])
    with gzip.open(path, "rb") as f, open(out, "wb") as g:
        g.write(f.read())
    return out


def check_load(path, tmpdir):
    p = plain_copy(path, tmpdir)
    sd = load_file(p)
    net = Net()
    net.load_state_dict(sd, strict=True)  # names and shapes must match exactly
    raw = open(p, "rb").read()
    hlen = struct.unpack("<Q", raw[:8])[0]
    block = b"".join(sd[k].contiguous().numpy().astype("<f4").tobytes() for k in BLOCK_ORDER)
    in_block_order = raw[8 + hlen:] == block
    n = sum(t.numel() for t in sd.values())
    print(f"load {path}: OK, {len(sd)} tensors, {n} parameters, "
          f"data section in block order: {'yes' if in_block_order else 'no'}")
    return net, p, in_block_order


def run_infer(tinyq, model, x, tmpdir):
    inp = os.path.join(tmpdir, "input.f32")
    x.numpy().astype("<f4").tofile(inp)
    r = subprocess.run([tinyq, "infer", "--model", model, "--input", inp],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"tinyq infer failed ({r.returncode}): {r.stderr.strip()}")
    rows = [line.split() for line in r.stdout.splitlines()]
    q = np.array([[float(v) for v in row[:5]] for row in rows], dtype=np.float64)
    a = np.array([int(row[5]) for row in rows])
    return q, a


def check_infer(tinyq, net, model, x, tmpdir, label):
    with torch.no_grad():
        want = net(x).double().numpy()
    q, a = run_infer(tinyq, model, x, tmpdir)
    assert q.shape == want.shape, (q.shape, want.shape)
    scale = max(np.abs(want).max(), 1e-30)
    err = np.abs(q - want).max() / scale
    # greedy actions must agree except where PyTorch's top two are within the error
    srt = np.sort(want, axis=1)
    clear = (srt[:, -1] - srt[:, -2]) > 4 * err * scale
    agree = (a == want.argmax(axis=1)) | ~clear
    ok = err < 1e-5 and agree.all()
    print(f"infer {label}: {len(q)} samples, max |q - torch| / max|q| = {err:.3g}, "
          f"actions agree: {int(agree.sum())}/{len(a)} -> {'OK' if ok else 'FAIL'}")
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("files", nargs="*")
    ap.add_argument("--tinyq", help="path of the tinyq program: also compare `tinyq infer`")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not args.files and not args.tinyq:
        ap.error("give files to load and/or --tinyq")
    torch.manual_seed(args.seed)
    ok = True
    with tempfile.TemporaryDirectory() as tmpdir:
        loaded = []
        for path in args.files:
            net, plain, _ = check_load(path, tmpdir)
            loaded.append((path, net, plain))
        if args.tinyq:
            x = torch.rand(args.samples, 4, 84, 84, dtype=torch.float32)
            net = Net()  # PyTorch's default initialisation
            model = os.path.join(tmpdir, "torch_model.safetensors")
            save_file(net.state_dict(), model)
            ok &= check_infer(args.tinyq, net, model, x, tmpdir, "PyTorch-written model")
            for path, net2, plain in loaded:
                ok &= check_infer(args.tinyq, net2, plain, x, tmpdir, path)
    print("all checks passed" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
