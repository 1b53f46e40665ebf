#!/usr/bin/env python3
"""Writes the safetensors fixtures of tests/test_safetensors.c into tests/data/.

  st_small.safetensors          small generic tensors, written by safetensors.torch.save_file
  st_small_meta.safetensors     the same with __metadata__ (must load; metadata is ignored)
  st_net_torch.safetensors.gz   the network's names and shapes, written by save_file (tensors
                                sorted by name, as the reference writer does); mostly zeros so
                                it compresses to a few KB
  st_net_block.safetensors.gz   the same tensors laid out as tinyq writes them (block order),
                                built here independently of tinyq; loaded back with
                                safetensors.torch.load_file to prove PyTorch reads that layout

The value patterns are formulas that tests/test_safetensors.c recomputes; keep them in step.
Usage (from the repository root): /opt/tqvenv/bin/python tools/golden/gen_safetensors_fixture.py
"""
import gzip
import json
import os
import struct
import sys

import numpy as np
import torch
from safetensors.torch import load_file, save_file

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "data")

# name, shape; names sort in list order, so tinyq's writer (list order) and the reference
# writer (name order) produce the same bytes. 'e"q\n' and 'f.\u00fc' exercise escaping and
# UTF-8.
SMALL = [
    ("a.weight", (2, 3)),
    ("b.bias", (3,)),
    ("c.scalar", ()),
    ("d.cube", (2, 2, 2)),
    ('e"q\n', (1,)),
    ("f.\u00fc", (4,)),
]
# IEEE corner values placed first in d.cube: -0, smallest subnormal, FLT_MAX, -FLT_MIN
SPECIAL = [-0.0, 2.0**-149, float(np.finfo(np.float32).max), -(2.0**-126)]

# block order of include/tinyq/net.h
NET = [
    ("conv1.weight", (16, 4, 8, 8)),
    ("conv1.bias", (16,)),
    ("conv2.weight", (32, 16, 4, 4)),
    ("conv2.bias", (32,)),
    ("fc1.weight", (256, 2592)),
    ("fc1.bias", (256,)),
    ("fc2.weight", (5, 256)),
    ("fc2.bias", (5,)),
]


def small_values(k, count):
    """tensor k, element i: (k*100 + i) * 0.25 - 3, then the specials for d.cube"""
    v = np.array([(k * 100 + i) * 0.25 - 3.0 for i in range(count)], dtype=np.float32)
    if k == 3:
        v[: len(SPECIAL)] = np.array(SPECIAL, dtype=np.float32)
    return v


def net_values(k, count):
    """zeros except elements 0, count//2 and count-1 of tensor k: (k+1)*1e6 + i, sign - for odd i"""
    v = np.zeros(count, dtype=np.float32)
    for i in sorted({0, count // 2, count - 1}):
        v[i] = ((k + 1) * 1000000 + i) * (-1.0 if i % 2 else 1.0)
    return v


def tensors(spec, values):
    out = {}
    for k, (name, shape) in enumerate(spec):
        count = int(np.prod(shape)) if shape else 1
        out[name] = torch.from_numpy(values(k, count).reshape(shape))
    return out


def block_order_bytes(spec, ts):
    """safetensors bytes with tensors in list order: compact JSON, space padding to 8"""
    header, data, off = {}, b"", 0
    for name, shape in spec:
        raw = ts[name].numpy().astype("<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(shape), "data_offsets": [off, off + len(raw)]}
        data += raw
        off += len(raw)
    h = json.dumps(header, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    h += b" " * (-len(h) % 8)
    return struct.pack("<Q", len(h)) + h + data


def check_same(path, ts):
    back = load_file(path)
    assert sorted(back) == sorted(ts), path
    for name, t in ts.items():
        assert back[name].dtype == torch.float32 and back[name].shape == t.shape, name
        assert torch.equal(back[name].view(torch.int32), t.view(torch.int32)), name


def main():
    os.makedirs(OUT, exist_ok=True)
    small = tensors(SMALL, small_values)
    p = os.path.join(OUT, "st_small.safetensors")
    save_file(small, p)
    check_same(p, small)
    # the reference writer and the block-order construction agree when names are sorted
    assert open(p, "rb").read() == block_order_bytes(SMALL, small)
    p = os.path.join(OUT, "st_small_meta.safetensors")
    save_file(small, p, metadata={"format": "pt", "note": 'tinyq "fixture" \u00fc\n'})
    check_same(p, small)

    net = tensors(NET, net_values)
    tmp = os.path.join(OUT, "st_net_torch.safetensors")
    save_file(net, tmp)
    check_same(tmp, net)
    raw = open(tmp, "rb").read()
    os.remove(tmp)
    with open(tmp + ".gz", "wb") as f:
        f.write(gzip.compress(raw, mtime=0))
    blk = block_order_bytes(NET, net)
    assert blk != raw  # block order differs from the reference's name order
    with open(tmp, "wb") as f:
        f.write(blk)
    check_same(tmp, net)  # PyTorch loads the block-order layout
    os.remove(tmp)
    with open(os.path.join(OUT, "st_net_block.safetensors.gz"), "wb") as f:
        f.write(gzip.compress(blk, mtime=0))
    for name in sorted(os.listdir(OUT)):
        if name.startswith("st_"):
            print(f"{name}: {os.path.getsize(os.path.join(OUT, name))} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
