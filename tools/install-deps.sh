#!/usr/bin/env bash
# Installs the Debian 12 packages a make target needs, only those that are missing.
#
# usage: tools/install-deps.sh [TARGET...]     (no TARGET: build)
#   build     `make`: compiler, Box2D, OSMesa headers, libpng, giflib, zlib, inih, PLplot
#   test      `make test` / `make asan`: build + CMocka + the cross and firmware sets (the
#             suite runs a firmware check under QEMU)
#   cross     `make cross`: the Cortex-M (arm-none-eabi) and RISC-V toolchains and C libraries
#   firmware  the microcontroller demo under QEMU: cross + qemu-system-arm, qemu-system-misc
#   demo      `make demo`: build + ffmpeg (optional: without it the video is an animated GIF)
#   fuzz      clang, lld, the sanitizer/fuzzer runtime, llvm tools
#   valgrind  valgrind
#   all       every set above
# As root it runs apt-get; otherwise (and without password-less sudo) it prints the
# apt-get line to run and fails, except that a missing optional package is only reported.
set -euo pipefail

usage() { sed -n 's/^# \{0,1\}//; 2,15p' "$0"; }

build=(build-essential pkg-config libbox2d-dev libosmesa6-dev libpng-dev libgif-dev zlib1g-dev
       libinih-dev libplplot-dev plplot-driver-cairo)
cross=(gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-riscv64-unknown-elf
       picolibc-riscv64-unknown-elf)
firmware=("${cross[@]}" qemu-system-arm qemu-system-misc)
fuzz=(clang lld libclang-rt-14-dev llvm)

need=()     # required: missing ones are an error
optional=() # with a fallback: missing ones are said, not fatal
[ $# -eq 0 ] && set -- build
for t in "$@"; do
    case "$t" in
        build) need+=("${build[@]}") ;;
        test) need+=("${build[@]}" libcmocka-dev "${firmware[@]}") ;;
        cross) need+=("${cross[@]}") ;;
        firmware) need+=("${firmware[@]}") ;;
        demo | --demo) need+=("${build[@]}"); optional+=(ffmpeg) ;;
        fuzz) need+=("${fuzz[@]}") ;;
        valgrind) need+=(valgrind) ;;
        all) need+=("${build[@]}" libcmocka-dev "${firmware[@]}" "${fuzz[@]}" valgrind)
             optional+=(ffmpeg) ;;
        -h | --help) usage; exit 0 ;;
        *) echo "install-deps: unknown target '$t'" >&2; usage >&2; exit 2 ;;
    esac
done

missing_of() { # prints the packages of "$@" that are not installed, once each
    local p
    for p in $(printf '%s\n' "$@" | sort -u); do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
    done
}
mapfile -t miss_need < <(missing_of "${need[@]+"${need[@]}"}")
mapfile -t miss_opt < <(missing_of "${optional[@]+"${optional[@]}"}")
missing=("${miss_need[@]+"${miss_need[@]}"}" "${miss_opt[@]+"${miss_opt[@]}"}")
if [ ${#missing[@]} -eq 0 ]; then
    echo "install-deps ($*): all packages present"
    exit 0
fi
echo "install-deps ($*): missing: ${missing[*]}"
SUDO=
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO=sudo
    else
        echo "install-deps: not root; as root, run:" >&2
        echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
        if [ ${#miss_need[@]} -eq 0 ]; then
            echo "install-deps: only optional packages are missing (${miss_opt[*]}); going on" \
                 "without them" >&2
            exit 0
        fi
        exit 1
    fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
if [ ${#miss_need[@]} -gt 0 ]; then
    $SUDO apt-get install -y -qq --no-install-recommends "${miss_need[@]}"
fi
if [ ${#miss_opt[@]} -gt 0 ] &&
   ! $SUDO apt-get install -y -qq --no-install-recommends "${miss_opt[@]}"; then
    echo "install-deps: could not install the optional ${miss_opt[*]}; going on without" >&2
fi
