#!/usr/bin/env bash
# Installs the Debian packages tinyq needs, only those that are missing.
# usage: tools/install-deps.sh [--demo]
set -euo pipefail

pkgs=(build-essential pkg-config libbox2d-dev libosmesa6-dev libcmocka-dev libpng-dev
      libgif-dev zlib1g-dev libinih-dev gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)
# --demo: also ffmpeg, so the demo's video is an MP4 (without it, an animated GIF)
case "$#:${1:-}" in
    0:) ;;
    1:--demo) pkgs+=(ffmpeg) ;;
    1:-h | 1:--help) echo "usage: tools/install-deps.sh [--demo]"; exit 0 ;;
    *) echo "install-deps: unknown arguments: $*" >&2
       echo "usage: tools/install-deps.sh [--demo]" >&2; exit 2 ;;
esac

missing=()
for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
    echo "install-deps: all packages present"
    exit 0
fi
echo "install-deps: missing: ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO=sudo
    else
        echo "install-deps: not root; run as root:" >&2
        echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
        exit 1
    fi
else
    SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
