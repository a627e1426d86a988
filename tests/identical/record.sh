#!/usr/bin/env bash
# Records a short run of every preset and of every special case (the periodic box, the held
# beds, the floor, an uncompressed file) with one `sonopeen` binary, into a
# folder: the recordings that a change which is not meant to change physics must leave
# byte-identical. compare.sh runs it with two builds and compares them with `cmp`.
#
#   tests/identical/record.sh SONOPEEN OUT_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
bin="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
out="$2"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cd "$root"
# Each run's summary line goes to its own log beside its recording.
run() { local name="$1"; shift; "$bin" run --quiet "$@" --out "$out/$name.mcap" > "$out/$name.log" 2>&1; }
# Every preset: a short warm-up and a short recorded span, enough for every kind of event
# its chamber has (wall, cover, sonotrode, part and cavity impacts, pair collisions).
for preset in data/presets/*.toml; do
  name="$(basename "$preset" .toml)"
  case "$name" in
    large-*) span=(--set run.warmup_s=0.05 --duration 0.5) ;;
    *)       span=(--set run.warmup_s=0.2 --duration 2) ;;
  esac
  # From the file, not the binary's embedded copy: a build from before a preset was added records it too.
  run "$name" --config "$preset" "${span[@]}"
done
# The periodic box (no walls, no gravity), dilute on cells and dense on neighbour lists
# with renumbering (from φ = 0.40 on).
run box --config tests/identical/box.toml
run box-dense --config tests/identical/box.toml --set domain.packing_fraction=0.45
# Shot held by a level tray, a tilted ramp and the floor.
run holds --config tests/interop/holds.toml --set run.duration_s=0.5
# The sonotrode off and an inelastic floor: the settled shot held by the floor.
run floor --preset sec3.1-cw0.60 --set sonotrode.amplitude_m=0 --set restitution.sonotrode.c=0.5 --duration 1
# Without compression, and with dense keyframes and statistics.
run uncompressed --preset table1-n200 --set run.warmup_s=0.1 --duration 0.1 --uncompressed --keyframe-interval 0.01 --stats-interval 0.01
ls "$out"/*.mcap | wc -l | xargs echo "recordings:"
