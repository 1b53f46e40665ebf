#!/usr/bin/env python3
"""tinyq against PyTorch side by side: the DQN train step and the one-observation forward.

Runs `tinyq bench nn` and tools/bench/peer_nn.py (PyTorch, same network, same step) in
alternation, --rounds times each, for every thread count given, takes the median of each
figure over the rounds and prints one line per figure with the ratio PyTorch / tinyq (above 1:
tinyq is faster). train_step_cpu_ms is process CPU time (all threads, spinning included): on a
machine shared with other work it leaves out the waits for a core, a steadier 1-thread ratio. Both programs time the same thing (medians of --iters runs). The CPU and
the date are printed first, so the output can go into the README as it is.

With --e2e STEPS it times the whole training instead: `tinyq bench train --steps STEPS` against
tools/bench/peer_train.py (the paper's program, PyTorch + Gymnasium) at each thread count,
alternating, and prints each round's pair and the median, lowest and highest of the paired
ratios (a pair runs minutes apart at most, so the host's load moves both sides; the ratio of
medians would mix quiet and busy minutes).

Development tool (needs PyTorch):
    /opt/tqvenv/bin/python tools/bench/vs_torch.py --tinyq build/tinyq --threads 1 2
    /opt/tqvenv/bin/python tools/bench/vs_torch.py --kernels ref      # the portable kernels
    make BUILD=build/b256 SAN=-DTQ_MAX_BATCH=256 build/b256/tinyq     # scaling with the batch:
    /opt/tqvenv/bin/python tools/bench/vs_torch.py --tinyq build/b256/tinyq --batch 1 8 32 128 256
    /opt/tqvenv/bin/python tools/bench/vs_torch.py --e2e 400 --threads 2 1 --rounds 4
"""
import argparse
import datetime
import os
import platform
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def parse(text):
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2:
            try:
                out[parts[0]] = float(parts[1])
            except ValueError:
                out[parts[0]] = parts[1]
    return out


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("vs_torch: %s failed: %s" % (" ".join(cmd), r.stderr.strip()))
    return parse(r.stdout)


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def end_to_end(args):
    """tinyq bench train and peer_train.py alternating: one pair per round and thread count"""
    peer = [sys.executable, os.path.join(HERE, "peer_train.py")]
    keys = ("s_per_1000_steps", "cpu_s_per_1000_steps")
    for t in args.threads:
        tcmd = [args.tinyq, "bench", "train", "--steps", str(args.e2e), "--threads", str(t),
                "--kernels", args.kernels]
        pcmd = peer + ["--steps", str(args.e2e), "--threads", str(t)]
        ratios = {k: [] for k in keys}
        print("threads %d, %d steps, kernels %s (paper's settings; peer_train/tinyq above 1:"
              " tinyq is faster):" % (t, args.e2e, args.kernels))
        for i in range(args.rounds):
            a, b = run(tcmd), run(pcmd)
            for k in keys:
                ratios[k].append(b[k] / a[k])
            print("  round %d  s_per_1000_steps tinyq %7.3f  peer %7.3f  %5.2fx   cpu tinyq %7.3f"
                  "  peer %7.3f  %5.2fx" % (i + 1, a[keys[0]], b[keys[0]], ratios[keys[0]][-1],
                                           a[keys[1]], b[keys[1]], ratios[keys[1]][-1]))
        for k in keys:
            r = ratios[k]
            print("  %-21s paired ratio median %5.2fx (lowest %5.2fx, highest %5.2fx)" %
                  (k, statistics.median(r), min(r), max(r)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tinyq", default="build/tinyq")
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--kernels", default="fast", choices=["ref", "fast"])
    ap.add_argument("--batch", type=int, nargs="+", default=[32],
                    help="batch sizes (above 32 needs a tinyq built with -DTQ_MAX_BATCH=...)")
    ap.add_argument("--iters", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--e2e", type=int, metavar="STEPS", default=0,
                    help="time STEPS training steps end to end against peer_train.py instead")
    args = ap.parse_args()
    if args.e2e < 0 or args.rounds < 1 or args.iters < 1:
        ap.error("--e2e, --rounds and --iters must be positive")
    print("cpu %s, %d logical CPUs" % (cpu_name(), os.cpu_count()))
    print("date %s" % datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"))
    try:
        load = os.getloadavg()[0]
        print("load_average_1min %.2f (other work on the machine slows both sides)" % load)
    except OSError:
        pass
    if args.e2e:
        end_to_end(args)
        return
    peer = [sys.executable, os.path.join(HERE, "peer_nn.py")]
    for t, batch in [(t, b) for t in args.threads for b in args.batch]:
        tq, pt = [], []
        tcmd = [args.tinyq, "bench", "nn", "--iters", str(args.iters), "--threads", str(t),
                "--kernels", args.kernels, "--batch", str(batch)]
        pcmd = peer + ["--iters", str(args.iters), "--threads", str(t), "--batch", str(batch)]
        for _ in range(args.rounds):
            tq.append(run(tcmd))
            pt.append(run(pcmd))
        print("threads %d, batch %d, kernels %s (isa %s), medians of %d rounds:" %
              (t, batch, args.kernels, tq[0].get("isa", "?"), args.rounds))
        for key in ("train_step_ms", "train_step_cpu_ms", "forward_ms", "forward_cpu_ms"):
            if any(key not in r for r in tq + pt):
                continue  # an older program without this line
            a = statistics.median(r[key] for r in tq)
            b = statistics.median(r[key] for r in pt)
            print("  %-17s tinyq %8.3f  pytorch %8.3f  pytorch/tinyq %5.2fx" % (key, a, b, b / a))
        g = statistics.median(r.get("train_cpu_gflops", r["train_gflops"]) for r in tq)
        share = statistics.median(r.get("train_peak_share", 0.0) for r in tq)
        peak = statistics.median(r.get("peak_gflops_" + str(tq[0].get("peak_mix")), 0.0)
                                 for r in tq)
        print("  tinyq train step %.1f GFLOP/s per CPU second, %.0f %% of the measured %s peak"
              " (%.1f GFLOP/s, one core, thread CPU time)" %
              (g, 100 * share, tq[0].get("peak_mix", "?"), peak))


if __name__ == "__main__":
    main()
