#!/bin/sh
# tinyq — the long version of test_killed's kill test (issue 12): `tinyq train` on the tiny
# test settings is SIGKILLed KILLS times (default 50; seed SEED, default 1), at pseudo-random
# moments and right after a temporary file (checkpoint, model, log) appears, resumed with
# --resume after each kill, and every completed run must have the log.csv and
# model.safetensors bytes of an uninterrupted run. Not part of `make test` (about 20 s on the shared 2-core machine).
#   tools/kill-soak.sh [KILLS] [SEED]
set -e
cd "$(dirname "$0")/.."
make -s build/tinyq build/tests/test_killed
TQ_KILLS="${1:-50}" TQ_KILL_SEED="${2:-1}" build/tests/test_killed test_killed_and_resumed
