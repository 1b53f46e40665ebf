#!/usr/bin/env bash
# tinyq soak (issue 12): one long `tinyq train` run (default 1,050 episodes of up to 1,000 frames,
# at least 1,000,000 environment steps) with a cheap but realistic config (action_repeat 4,
# train_freq 8, batch 32, a 20,000-frame replay that wraps ~13 times), then three checks:
#   - memory: VmRSS of the training process sampled every SOAK_EVERY seconds into DIR/rss.csv
#     (elapsed_s,vmrss_kb,cpu_s,env_steps); the sample a quarter in and the last are compared;
#   - no episode mixing in the replay: build/tools/replay_check DIR (every stored transition's
#     stacks against the episode boundaries derived from log.csv, plus sampled minibatches);
#   - steps/s steady: env steps/s per tenth of the run (log.csv lengths / timing.csv episode
#     times, wall clock: depends on the machine's load) and CPU ms per env step per quarter.
# Usage: tools/soak.sh DIR [EPISODES]       (DIR must not exist; runs under nice -n 10)
#        tools/soak.sh --report DIR        (only the checks and the summary, on a finished DIR)
set -eu
BUILD=${BUILD:-build}
TQ=${TQ:-$BUILD/tinyq}
CHECK=$BUILD/tools/replay_check
EVERY=${SOAK_EVERY:-10}

report() {
    local dir=$1
    echo "== soak summary: $dir"
    awk -F, 'NR > 1 { n++; s = $2 } END { printf "episodes %d env_steps %d\n", n, s }' "$dir/log.csv"
    if [ -s "$dir/rss.csv" ]; then
        awk -F, 'NR > 1 { if (n == 0) { t0 = $1; r0 = $2 } n++; t = $1; r = $2;
                          if ($2 > mx) mx = $2; if (mn == 0 || $2 < mn) mn = $2 }
             END { printf "rss samples %d: first %d kB (t=%ds), last %d kB (t=%ds), min %d, max %d kB\n",
                   n, r0, t0, r, t, mn, mx }' "$dir/rss.csv"
        # a quarter in, the replay (20,000 frames, 141 MB) has filled: the steady part
        awk -F, 'NR > 1 { n++; v[n] = $2; t[n] = $1 }
             END { a = int(n / 4); if (a < 1) a = 1;
                   printf "rss at 1/4 of the run %d kB (t=%ds), at the end %d kB (t=%ds): change %+d kB\n",
                   v[a], t[a], v[n], t[n], v[n] - v[a] }' "$dir/rss.csv"
    fi
    # CPU time per environment step (user + sys of the process, from the samples): steady
    # whatever else the machine runs
    awk -F, 'NR > 1 && NF >= 4 && $4 > 0 { n++; c[n] = $3; s[n] = $4 }
         END { if (n < 5) exit; for (k = 0; k < 4; k++) { a = int(n * k / 4) + 1; b = int(n * (k + 1) / 4);
                   if (s[b] > s[a]) printf "quarter %d (env steps %d-%d): %.3f ms CPU per env step\n",
                       k + 1, s[a], s[b], 1000 * (c[b] - c[a]) / (s[b] - s[a]) } }' "$dir/rss.csv"
    awk -F, 'NR > 1 { n++; e[n] = $1; el[n] = $2; ep[n] = $3 }
         END { printf "elapsed %.0f s\n", el[n];
               # env steps/s of each tenth of the run, from the per-episode times
               for (k = 0; k < 10; k++) { a = int(n * k / 10) + 1; b = int(n * (k + 1) / 10);
                   s = 0; for (i = a; i <= b; i++) s += ep[i];
                   printf "tenth %d (episodes %d-%d): %.1f s per episode\n", k + 1, a, b, s / (b - a + 1) } }' \
        "$dir/timing.csv"
    awk -F, 'NR == FNR { if (FNR > 1) len[$1] = $4; next }
         FNR > 1 { n++; s[n] = $3; l[n] = len[$1] }
         END { for (k = 0; k < 10; k++) { a = int(n * k / 10) + 1; b = int(n * (k + 1) / 10);
                   f = 0; t = 0; for (i = a; i <= b; i++) { f += l[i]; t += s[i] }
                   printf "tenth %d: %.0f env steps/s\n", k + 1, f / t } }' \
        "$dir/log.csv" "$dir/timing.csv"
    if [ -x "$CHECK" ]; then
        "$CHECK" "$dir"
    else
        echo "soak: $CHECK not built (make $CHECK)" >&2
        return 1
    fi
}

if [ "${1:-}" = "--report" ]; then
    report "$2"
    exit
fi
dir=${1:?usage: tools/soak.sh DIR [EPISODES]}
episodes=${2:-1050}
[ ! -e "$dir" ] || { echo "soak: $dir exists" >&2; exit 1; }
mkdir -p "$dir"
nice -n 10 "$TQ" train --episodes "$episodes" --out "$dir" --seed 7 --action_repeat 4 \
    --train_freq 8 --batch_size 32 --replay_capacity 20000 --learning_starts 2000 \
    --target_sync 2500 --epsilon_decay_steps 100000 --no_reward_steps 0 \
    --max_episode_steps 1000 --checkpoint_every 1 --model_every 50 > "$dir/train.out" 2>&1 &
pid=$!
echo "elapsed_s,vmrss_kb,cpu_s,env_steps" > "$dir/rss.csv"
t0=$(date +%s)
tck=$(getconf CLK_TCK)
while kill -0 "$pid" 2>/dev/null; do
    rss=$(awk '/^VmRSS:/ { print $2 }' "/proc/$pid/status" 2>/dev/null || true)
    cpu=$(awk -v t="$tck" '{ printf "%.2f", ($14 + $15) / t }' "/proc/$pid/stat" 2>/dev/null || true)
    env=$(tail -n 1 "$dir/log.csv" 2>/dev/null | cut -d, -f2)
    case $env in ''|*[!0-9]*) env=0 ;; esac
    [ -n "$rss" ] && echo "$(($(date +%s) - t0)),$rss,$cpu,$env" >> "$dir/rss.csv"
    sleep "$EVERY"
done
wait "$pid" || { echo "soak: tinyq train failed (see $dir/train.out)" >&2; exit 1; }
report "$dir"
