#!/usr/bin/env bash
# Runs every CMocka test binary in BUILD/tests from the repository root (tests read tests/data/),
# then prints one summary line "N passed, N failed". TQ_TEST_WRAPPER, if set, is a program that
# runs each test (make valgrind: tests/valgrind.sh).
set -u
build=${1:-build}
passed=0; failed=0; broken=()
for t in "$build"/tests/test_*; do
    [ -x "$t" ] || continue
    log=$(mktemp)
    ${TQ_TEST_WRAPPER:+"$TQ_TEST_WRAPPER"} "$t" 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
    f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
    passed=$((passed + p)); failed=$((failed + f))
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then failed=$((failed + 1)); broken+=("$t (exit $rc)"); fi
    rm -f "$log"
done
for b in "${broken[@]+"${broken[@]}"}"; do echo "crashed or failed to start: $b"; done
echo "tests: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
