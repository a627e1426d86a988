#!/usr/bin/env bash
# Regenerates the Rerun screenshots in this folder: the pin part (table1-n1000-pin at N = 150)
# and the hexagonal prism chamber (table1-n1000-hex at N = 300), each recorded, converted to
# .rrd by `sonopeen view` and drawn by the Rerun viewer of the pinned version (rerun-sdk 0.36.3)
# under a virtual X display with software rendering (Debian: xvfb, mesa-vulkan-drivers,
# xdotool, imagemagick), which saves the frame itself (`rerun --screenshot-to`).
#
#     bash pipelines/parts/screenshots/make.sh   # from the repository root, after a build
#                                                # with `--features sonopeen-cli/rerun`
set -euo pipefail
cd "$(dirname "$0")/../../.."
bin="${CARGO_TARGET_DIR:-$HOME/.cache/sonopeen-target}/release/sonopeen"
venv="$HOME/.cache/sonopeen-rerun-venv"
[ -x "$venv/bin/rerun" ] || { python3 -m venv "$venv"; "$venv/bin/pip" install --quiet rerun-sdk==0.36.3; }
work="$(mktemp -d)"
trap 'rm -rf "$work"; kill "$xvfb" 2>/dev/null || true' EXIT
Xvfb :97 -screen 0 1600x1000x24 >/dev/null 2>&1 &
xvfb=$!
export DISPLAY=:97 XDG_RUNTIME_DIR="$work" RERUN_ANALYTICS=false
sleep 2
xdotool mousemove 1590 990   # the pointer out of the 3D view (no hover tooltip)
shot() { # preset, shot count, duration, output name
  "$bin" run --preset "$1" --set shot.count="$2" --set run.warmup_s=0.3 --duration "$3" --quiet --out "$work/$4.mcap"
  "$bin" view "$work/$4.mcap" --out "$work/$4.rrd" --quiet
  "$venv/bin/rerun" --port 0 --window-size 1400x900 --screenshot-to "$work/$4.png" "$work/$4.rrd" >/dev/null 2>&1 || true
  convert "$work/$4.png" -resize 1400x900 "pipelines/parts/screenshots/$4.png"
}
shot table1-n1000-pin 150 0.6 rerun-pin
shot table1-n1000-hex 300 0.4 rerun-hex-prism
ls -l pipelines/parts/screenshots/*.png
