#!/bin/sh
# The fixed-point training experiment (issue 11): tools/models/best1.cfg with train_freq 4,
# trained in float32 and in fx on the same seed and episode budget, in chunks of CHUNK
# episodes (resume is bit-identical, so the chunks change nothing) keeping the checkpoint
# and model after each chunk for `tinyq bench fx --checkpoint` (errors of fx against f32
# per layer and phase at that point of the run).
#   usage: NUMERIC=f32|fx tools/train/fx-vs-f32.sh TINYQ OUTDIR [EPISODES] [CHUNK]
# (run it once per NUMERIC; run again with more EPISODES to continue a finished run)
set -eu
TQ=$1
OUT=$2
EPISODES=${3:-60}
CHUNK=${4:-10}
CFG=$(dirname "$0")/../models/best1.cfg
mkdir -p "$OUT"
run() { # numeric dir
    numeric=$1
    dir=$OUT/$2
    e=$CHUNK
    while [ "$e" -le "$EPISODES" ]; do
        if [ -f "$OUT/$2-model-$e.safetensors" ]; then # done before: the run continues
            e=$((e + CHUNK))
            continue
        fi
        if [ -f "$dir/checkpoint" ]; then
            "$TQ" train --resume "$dir" --episodes "$e"
        else
            "$TQ" train --config "$CFG" --train_freq 4 --numeric "$numeric" \
                --episodes "$e" --out "$dir"
        fi
        cp "$dir/checkpoint" "$OUT/$2-ck-$e"
        cp "$dir/model.safetensors" "$OUT/$2-model-$e.safetensors"
        e=$((e + CHUNK))
    done
}
run "${NUMERIC:-f32}" "${NUMERIC:-f32}" >>"$OUT/${NUMERIC:-f32}.out" 2>&1
