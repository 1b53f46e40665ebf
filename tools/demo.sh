#!/usr/bin/env bash
# The main job: what works end to end today. A drive through the simulator with pictures
# (observations as PNG, the 600x400 view as a video), the track, a short DQN training run
# (TRAIN_EPISODES, default 30) with its plots (score, loss, conv1 filters), evaluation and video, the memory map and the
# benchmarks. Everything lands in OUT (default out/).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${OUT:-out}
T=$BUILD/tinyq
SEED=${SEED:-0}
ACTIONS=tests/data/conformance/seed_0/actions.txt

mkdir -p "$OUT"
rm -rf "$OUT/png"
echo "== track of seed $SEED -> $OUT/track.csv"
"$T" track --seed "$SEED" > "$OUT/track.csv"
echo "   $(($(wc -l < "$OUT/track.csv") - 1)) track points"

echo "== drive: seed $SEED, the conformance actions (300 steps) -> $OUT/rollout.csv, $OUT/png/, video"
video="$OUT/drive.mp4"
command -v ffmpeg >/dev/null 2>&1 || video="$OUT/drive.gif"
"$T" rollout --seed "$SEED" --actions "$ACTIONS" --png "$OUT/png" --video "$video" > "$OUT/rollout.csv"
tail -n 1 "$OUT/rollout.csv" | awk -F, '{printf "   last step %s: hull (%.2f, %.2f), tiles visited %s\n", $1, $3, $4, $9}'
awk -F, 'NR > 1 {s += $8} END {printf "   episode reward %.2f\n", s}' "$OUT/rollout.csv"
ls "$OUT"/drive.* | sed 's/^/   video: /'
echo "   observations: $(ls "$OUT/png" | wc -l) PNG files in $OUT/png"

echo "== training: a short DQN run (action repeat 4, early end; fast kernels) -> $OUT/train/"
rm -rf "$OUT/train"
"$T" train --episodes "${TRAIN_EPISODES:-30}" --out "$OUT/train" \
    --config tools/train/carracing-200.cfg --replay_capacity 20000 --kernels fast | tail -n 2
echo "   files: $(cd "$OUT/train" && ls | tr '\n' ' ')"
"$T" plot "$OUT/train" --out "$OUT/plots"

echo "== evaluation: the trained model, greedy, full episodes on tracks 1000..1002 -> $OUT/eval.txt"
evideo="$OUT/eval.mp4"
command -v ffmpeg >/dev/null 2>&1 || evideo="$OUT/eval.gif"
"$T" eval --model "$OUT/train/model.safetensors" --episodes 3 --seed 1000 --video "$evideo" \
    | tee "$OUT/eval.txt"
echo "   video: $evideo"

echo "== memory map of the reference network"
"$T" report

echo "== benchmarks (one thread; compare ratios, the machine is shared)"
"$T" bench nn
"$T" bench env --steps 20000 --no-render
"$T" bench env --steps 3000
"$T" bench render
"$T" bench train --steps 100
