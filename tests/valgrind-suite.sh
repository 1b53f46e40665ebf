#!/usr/bin/env bash
# The whole suite under valgrind memcheck, one test program at a time (`make valgrind-suite`):
# each program of BUILD/tests runs through tests/valgrind.sh (its `tinyq` runs traced) at
# `nice -n VG_NICE` (default 19: only idle CPU, the machine is shared), its output kept in
# LOGDIR/<program>.log, and one line per program goes to LOGDIR/summary.txt:
#   <program> clean|errors|failed|timeout rc=N secs=N passed=N failed=N skipped=N memcheck=N
# (memcheck = lines valgrind wrote: errors and definite leaks; "errors" when there are any,
# "failed" when only a test failed, "timeout" after VG_TIMEOUT seconds, default 3600).
# The heavy programs (those that run many `tinyq` episodes) come last, cheapest first, so a
# run stopped early has covered the rest. VG_ONLY="test_a test_b" runs just those. Exits 1
# unless all are clean.
# Smaller modes under memcheck's slowdown (same code paths, fewer repetitions or longer
# waits): TQ_TEST_SLOW=50 (tests/util/env.h: test_train's SIGINT wait and test_video's
# close alarm wait 50 times longer), TQ_KILLS=3 (test_killed: 3 random kills and resumes
# instead of 12; the kill at a temporary file and the full-disk cases are unchanged). Set
# either beforehand to override.
#   usage: tests/valgrind-suite.sh [BUILD] [LOGDIR]   (defaults build, BUILD/valgrind)
set -u
build=${1:-build}
logdir=${2:-$build/valgrind}
here=$(cd "$(dirname "$0")" && pwd)
nice_n=${VG_NICE:-19}
limit=${VG_TIMEOUT:-3600}
heavy="test_stacks test_cli test_soak test_racing test_dqn test_learn test_killed test_train test_quant"
export TQ_TEST_SLOW=${TQ_TEST_SLOW:-50} TQ_KILLS=${TQ_KILLS:-3}
mkdir -p "$logdir"
summary=$logdir/summary.txt
: > "$summary"

progs=()
if [ -n "${VG_ONLY:-}" ]; then
    for p in $VG_ONLY; do progs+=("$build/tests/$p"); done
else
    for t in "$build"/tests/test_*; do
        case " $heavy " in *" ${t##*/} "*) continue ;; esac
        progs+=("$t")
    done
    for p in $heavy; do [ -e "$build/tests/$p" ] && progs+=("$build/tests/$p"); done
fi

bad=0
for t in "${progs[@]}"; do
    name=${t##*/}
    [ -x "$t" ] || { echo "$name missing" | tee -a "$summary"; bad=1; continue; }
    log=$logdir/$name.log
    start=$(date +%s)
    # timeout signals the whole process group: the traced tinyq runs end with the test
    nice -n "$nice_n" timeout -k 60 "$limit" "$here/valgrind.sh" "$t" > "$log" 2>&1
    rc=$?
    secs=$(( $(date +%s) - start ))
    count() { sed -n "s/^\[$1\] \([0-9]*\) test.*/\1/p" "$log" | awk '{s+=$1} END {print s+0}'; }
    p=$(count "  PASSED  "); f=$(count "  FAILED  "); s=$(count "  SKIPPED ")
    vg=$(grep -cE '^==[0-9]+== ' "$log")
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then verdict=timeout
    elif [ "$vg" -gt 0 ] || [ "$rc" -eq 99 ]; then verdict=errors
    elif [ "$rc" -ne 0 ] || [ "$f" -gt 0 ]; then verdict=failed
    else verdict=clean; fi
    [ "$verdict" = clean ] || bad=1
    echo "$name $verdict rc=$rc secs=$secs passed=$p failed=$f skipped=$s memcheck=$vg" |
        tee -a "$summary"
done
echo "valgrind-suite: $(grep -c ' clean ' "$summary") of ${#progs[@]} programs clean (logs: $logdir)"
exit "$bad"
