#!/usr/bin/env bash
# Runs one test program under valgrind memcheck (`make valgrind` passes this script to
# tests/run.sh as TQ_TEST_WRAPPER). The `tinyq` runs a test starts through the shell are traced
# too; external tools (ffmpeg, coreutils, Python, the cross compiler, QEMU) are not. Any memory
# error or definite leak makes the program exit 99; the suppressions (tests/valgrind.supp) are
# leaks inside PLplot, fontconfig and Mesa only.
# TQ_VG_LOG=DIR (tests/valgrind-suite.sh): each traced process writes what memcheck finds to
# DIR/vg.PID instead of its stderr (a test that captures a run's stderr would hide it).
here=$(cd "$(dirname "$0")" && pwd)
exec valgrind -q ${TQ_VG_LOG:+--log-file="$TQ_VG_LOG/vg.%p"} --tool=memcheck --error-exitcode=99 --leak-check=full \
    --errors-for-leak-kinds=definite --show-leak-kinds=definite \
    --suppressions="$here/valgrind.supp" --num-callers=30 \
    --trace-children=yes \
    --trace-children-skip='*/arm-none-eabi-*,*/qemu-system-*,*/ffmpeg,*/rm,*/cat,*/cmp,*/gzip,*/gunzip,*/mkdir,*/ls,*/python*,*/head,*/tail,*/timeout' \
    "$@"
