#!/usr/bin/env python3
"""Writes the s8model fuzz target's seeds and its fold-overflow regression input from the int8
file `tinyq export` makes today, so they follow the int8 format when it changes (run it again,
then `make test`: the replay fails while an ok_ seed is refused).

usage: python3 tests/fuzz/make-s8model-seeds.py [TINYQ]   (default build/tinyq; run in the
       repository root; needs tests/data/conformance/seed_0/actions.txt)

The int8 file: Xavier seed 1 (`tinyq export --xavier 1`) quantized with the activation ranges of
conformance seed 0's observation stacks. fuzz_s8model.c's input layout: byte m, then with m bit 0
u32 G, u8 V and the file without fc1.weight's 663,552 bytes (the target inserts them at offset
G, all of value V); m bit 1: an accepted network also runs tq_net_infer_s8.
  corpus/s8model/ok_xavier_s8_gap0      m 3, V 0      (accepted)
  corpus/s8model/ok_xavier_s8_gap_min   m 3, V -127   (accepted: the folded biases at their ends)
  corpus/s8model/xavier_s8_head         m 0, header and 84 bytes of data (refused: truncated)
  regress/s8model/fold_bias_overflow_zero_point   gap0 with input.zero_point 2^31-1: the bias
      fold overflowed int32 before the check refused the file (UBSan, make asan)
Development tool (python3 standard library only); not run by make test."""
import json
import os
import struct
import subprocess
import sys
import tempfile

GAP = 256 * 2592


def main():
    tinyq = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "build/tinyq")
    actions = os.path.abspath("tests/data/conformance/seed_0/actions.txt")
    with tempfile.TemporaryDirectory() as tmp:
        calib, f32, s8 = (os.path.join(tmp, n) for n in ("calib.f32", "x.safetensors", "x_s8.safetensors"))
        run = lambda *a: subprocess.run([tinyq, *a], check=True, stdout=subprocess.DEVNULL)
        run("rollout", "--seed", "0", "--actions", actions, "--stacks", calib)
        run("export", "--xavier", "1", "--numeric", "f32", "--format", "safetensors", "--out", f32)
        run("export", "--model", f32, "--numeric", "s8", "--calib", calib, "--format",
            "safetensors", "--out", s8)
        data = open(s8, "rb").read()
    hlen = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + hlen])
    base = 8 + hlen

    def span(name):
        a, b = header[name]["data_offsets"]
        return base + a, base + b

    w0, w1 = span("fc1.weight")
    assert w1 - w0 == GAP, "fc1.weight is not 256 x 2592 int8"

    def gapped(file, v):
        return bytes([3]) + struct.pack("<IB", w0, v & 0xFF) + file[:w0] + file[w1:]

    out = {
        "corpus/s8model/ok_xavier_s8_gap0": gapped(data, 0),
        "corpus/s8model/ok_xavier_s8_gap_min": gapped(data, -127),
        "corpus/s8model/xavier_s8_head": bytes([0]) + data[:base + 84],
    }
    z0, z1 = span("input.zero_point")
    bad = data[:z0] + struct.pack("<i", 2**31 - 1) + data[z1:]
    out["regress/s8model/fold_bias_overflow_zero_point"] = gapped(bad, 0)
    for rel, blob in out.items():
        path = os.path.join("tests/fuzz", rel)
        with open(path, "wb") as f:
            f.write(blob)
        print(f"{path}: {len(blob)} bytes")


if __name__ == "__main__":
    main()
