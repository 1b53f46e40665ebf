#!/usr/bin/env bash
# Runs every CMocka test binary in BUILD/tests from the repository root (tests read tests/data/),
# lists the skipped tests with the reason each printed (tests/util/skip.h), then prints one
# summary line "tests: N passed, N failed, N skipped".
set -u
build=${1:-build}
passed=0; failed=0; skipped=0; broken=(); skips=()
for t in "$build"/tests/test_*; do
    [ -x "$t" ] || continue
    log=$(mktemp "${TMPDIR:-/tmp}/tq_run.XXXXXX")
    "$t" 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    count() { sed -n "s/^\[$1\] \([0-9]*\) test.*/\1/p" "$log" | awk '{s+=$1} END {print s+0}'; }
    p=$(count "  PASSED  "); f=$(count "  FAILED  "); s=$(count "  SKIPPED ")
    passed=$((passed + p)); failed=$((failed + f)); skipped=$((skipped + s))
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then failed=$((failed + 1)); broken+=("$t (exit $rc)"); fi
    # a skipped test: the test running when it printed its reason, then "[  SKIPPED ] name"
    while IFS= read -r line; do skips+=("$line"); done < <(awk -v bin="${t##*/}" '
        /^\[ RUN      \] / { name = $4; why = "" }
        /^\[  REASON  \] / { why = substr($0, 14) }
        /^\[  SKIPPED \] test/ && $4 == name && name != "" {
            print bin ": " name ": " (why != "" ? why : "(no reason given)"); name = "" }' "$log")
    rm -f "$log"
done
for b in "${broken[@]+"${broken[@]}"}"; do echo "crashed or failed to start: $b"; done
for s in "${skips[@]+"${skips[@]}"}"; do echo "skipped: $s"; done
echo "tests: $passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
