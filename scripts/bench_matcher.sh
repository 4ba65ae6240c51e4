#!/usr/bin/env bash
# Putative matching for structure-from-motion: the project's matcher
# (exact dense product / kd-trees, imported as raw matches) against COLMAP's
# SIFT matcher on the same features and pairs; COLMAP verifies and maps both.
# Prints matching time, registered images and points, and the ratio.
#   scripts/bench_matcher.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_matcher: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
"$BUILD/tests/synth/scm-synth" turntable --out "$WORK/tt" --views 36 --seed 3 --masks >/dev/null 2>&1

row() {  # row NAME IMAGES_ARGS...
  local name="$1"; shift
  local -a cells=("$name")
  for m in project colmap; do
    rm -rf "$WORK/$name-$m"*
    "$BUILD/builder/scm-build" "$@" --matcher "$m" --out "$WORK/$name-$m.scm" \
      --workspace "$WORK/$name-$m.ws" 2> "$WORK/$name-$m.log"
    local t reg pts
    t=$(sed -nE 's/.*matching: [0-9]+ of [0-9]+ pairs verified \(([0-9.]+) s\).*/\1/p' "$WORK/$name-$m.log")
    reg=$(sed -nE 's/.*done: ([0-9]+\/[0-9]+) images registered.*/\1/p' "$WORK/$name-$m.log")
    pts=$(sed -nE 's/.*registered, ([0-9]+) points.*/\1/p' "$WORK/$name-$m.log" | tail -n 1)
    cells+=("$t" "$reg" "$pts")
  done
  printf '| %-26s | %8.1f | %7s | %6s | %8.1f | %7s | %6s | %5.2f |\n' "${cells[@]}" \
    "$(awk -v a="${cells[1]}" -v b="${cells[4]}" 'BEGIN { print a / b }')"
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "matching time = putative matching + COLMAP's geometric verification, seconds"
echo
echo "| set                        | ours (s) | ours reg | pts    | COLMAP (s) | reg   | pts    | ratio |"
echo "|----------------------------|----------|----------|--------|----------|---------|--------|-------|"
row "synthetic 640x480, masks" --images "$WORK/tt" --masks "$WORK/tt/masks" --camera "$WORK/tt/camera.yaml"
row "synthetic 640x480, room" --images "$WORK/tt" --camera "$WORK/tt/camera.yaml"
if [ -d ../shared/data/squirrel_turntable/images ]; then
  row "squirrel_turntable" --images ../shared/data/squirrel_turntable/images
fi
