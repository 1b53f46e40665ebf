#!/usr/bin/env bash
# The whole suite under valgrind memcheck, one test program at a time (`make valgrind-suite`):
# each program of BUILD/tests runs through tests/valgrind.sh (its `tinyq` runs traced) at
# `nice -n VG_NICE` (default 19: only idle CPU, the machine is shared), its output kept in
# LOGDIR/<program>.log, memcheck's reports in LOGDIR/<program>.vg/vg.PID (one file for each
# process traced: the test and every `tinyq` it ran), and one line per program goes to
# LOGDIR/summary.txt:
#   <program> clean|errors|failed|timeout rc=N secs=N passed=N ... memcheck=N procs=N
# (memcheck = lines valgrind wrote: errors and definite leaks; "errors" when there are any,
# "failed" when only a test failed, "timeout" after VG_TIMEOUT seconds, default 3600).
# The costlier programs come last, cheapest first (by their time under memcheck on the
# shared 2-core machine), so a run stopped early has covered the most programs.
# VG_ONLY="test_a test_b" runs just those, VG_SKIP="..." all but those. Exits 1 unless all
# are clean.
# Smaller modes under memcheck's slowdown (same code paths, fewer repetitions or longer
# waits): TQ_TEST_SLOW=50 (tests/util/env.h: test_train's SIGINT wait and test_video's
# close alarm wait 50 times longer), TQ_KILLS=3 (test_killed: 3 random kills and resumes
# instead of 12; the kill at a temporary file and the full-disk cases are unchanged). Set
# either beforehand to override. The programs in VG_GENERIC (default test_killed, test_train,
# test_quant: their training runs are most of their time) run their `tinyq` commands with
# TQ_ISA=generic (tools/tinyq/threads.h): the fast kernels without the x86 FMA code, which
# memcheck runs ~8x slower than multiply-then-add (a 256-bit FMA costs ~4 times a multiply
# and an add there); the FMA kernels' memory use is checked by test_gemm, test_conv,
# test_dense and test_net, which call them directly. VG_GENERIC= (empty) turns that off.
#   usage: tests/valgrind-suite.sh [BUILD] [LOGDIR]   (defaults build, BUILD/valgrind)
set -u
build=${1:-build}
logdir=${2:-$build/valgrind}
here=$(cd "$(dirname "$0")" && pwd)
nice_n=${VG_NICE:-19}
limit=${VG_TIMEOUT:-3600}
late="test_net test_plot test_video test_render test_infer test_gemm test_gemm_portable
      test_net_fx test_dqn_fx test_checkpoint test_conv test_stacks test_cli test_soak
      test_racing test_dqn test_learn test_killed test_train test_quant"
export TQ_TEST_SLOW=${TQ_TEST_SLOW:-50} TQ_KILLS=${TQ_KILLS:-3}
generic=${VG_GENERIC-test_killed test_train test_quant}
mkdir -p "$logdir"
summary=$logdir/summary.txt
: > "$summary"

progs=()
if [ -n "${VG_ONLY:-}" ]; then
    for p in $VG_ONLY; do progs+=("$build/tests/$p"); done
else
    late=$(echo $late)
    for t in "$build"/tests/test_*; do
        case " $late " in *" ${t##*/} "*) continue ;; esac
        progs+=("$t")
    done
    for p in $late; do [ -e "$build/tests/$p" ] && progs+=("$build/tests/$p"); done
fi
if [ -n "${VG_SKIP:-}" ]; then
    kept=()
    for t in "${progs[@]}"; do
        case " $VG_SKIP " in *" ${t##*/} "*) ;; *) kept+=("$t") ;; esac
    done
    progs=("${kept[@]}")
fi

bad=0
for t in "${progs[@]}"; do
    name=${t##*/}
    [ -x "$t" ] || { echo "$name missing" | tee -a "$summary"; bad=1; continue; }
    log=$logdir/$name.log
    rm -rf "$logdir/$name.vg" && mkdir -p "$logdir/$name.vg"
    start=$(date +%s)
    # timeout signals the whole process group: the traced tinyq runs end with the test;
    # memcheck's reports of the test and of every traced process go to NAME.vg/vg.PID
    isa=${TQ_ISA:-}
    case " $generic " in *" $name "*) isa=generic ;; esac
    TQ_ISA=$isa TQ_VG_LOG=$logdir/$name.vg nice -n "$nice_n" timeout -k 60 "$limit" \
        "$here/valgrind.sh" "$t" > "$log" 2>&1
    rc=$?
    secs=$(( $(date +%s) - start ))
    count() { sed -n "s/^\[$1\] \([0-9]*\) test.*/\1/p" "$log" | awk '{s+=$1} END {print s+0}'; }
    p=$(count "  PASSED  "); f=$(count "  FAILED  "); s=$(count "  SKIPPED ")
    vg=$(cat "$logdir/$name.vg"/vg.* 2>/dev/null | grep -cE '^==[0-9]+== ')
    procs=$(ls "$logdir/$name.vg" | wc -l)
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then verdict=timeout
    elif [ "$vg" -gt 0 ] || [ "$rc" -eq 99 ]; then verdict=errors
    elif [ "$rc" -ne 0 ] || [ "$f" -gt 0 ]; then verdict=failed
    else verdict=clean; fi
    [ "$verdict" = clean ] || bad=1
    echo "$name $verdict rc=$rc secs=$secs passed=$p failed=$f skipped=$s memcheck=$vg procs=$procs${isa:+ TQ_ISA=$isa}" |
        tee -a "$summary"
done
echo "valgrind-suite: $(grep -c ' clean ' "$summary") of ${#progs[@]} programs clean (logs: $logdir)"
exit "$bad"
