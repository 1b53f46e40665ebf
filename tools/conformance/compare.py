#!/usr/bin/env python3
"""Compares `tinyq rollout` with Gymnasium's trajectory.csv for each conformance seed:
hull position error (m) and tiles visited (ours/Gymnasium's) at steps 10, 50, 100, 200, 300,
500 and 1000 where both runs have them ("-" otherwise).
usage: python3 tools/conformance/compare.py [TINYQ] [DATA_DIR] [extra rollout options]
(from the repository root), e.g. ... build/tinyq tests/data/conformance --box2d24-limit
Plain Python 3, no dependencies."""
import csv
import io
import math
import os
import subprocess
import sys

tinyq = sys.argv[1] if len(sys.argv) > 1 else "build/tinyq"
data = sys.argv[2] if len(sys.argv) > 2 else "tests/data/conformance"
extra = sys.argv[3:]
steps = [10, 50, 100, 200, 300, 500, 1000]

def rows(text):
    return {int(r["step"]): r for r in csv.DictReader(io.StringIO(text))}

print("seed  " + "  ".join(f"{'step %d' % s:>18}" for s in steps))
for d in sorted(os.listdir(data), key=lambda s: int(s.split("_")[1])):
    seed = int(d.split("_")[1])
    ref = rows(open(os.path.join(data, d, "trajectory.csv")).read())
    out = subprocess.run([tinyq, "rollout", "--seed", str(seed), "--actions",
                          os.path.join(data, d, "actions.txt")] + extra,
                         check=True, capture_output=True, text=True).stdout
    ours = rows(out)
    cells = []
    for s in steps:
        if s not in ref or s not in ours:
            cells.append(f"{'-':>18}")
            continue
        a, b = ours[s], ref[s]
        err = math.hypot(float(a["x"]) - float(b["x"]), float(a["y"]) - float(b["y"]))
        cells.append(f"{err:9.2e}m {a['tiles_visited']:>3}/{b['tiles_visited']:<3}")
    print(f"{seed:<4}  " + "  ".join(cells))
