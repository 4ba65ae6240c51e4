#!/usr/bin/env bash
# Detector speed: per-stage p50/p95 latency, fps and peak memory of
# scm-detect on synthetic test frames at 640x480 and 1024x768, with a model
# built from a synthetic turntable (two rings). Full detection only; the
# issue's tracking mode and ORB baseline are not implemented yet.
#   scripts/bench_detect.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_detect: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
SYNTH="$BUILD/tests/synth/scm-synth"
[ -f "$WORK/model.scm" ] || {
  "$SYNTH" turntable --out "$WORK/train" --views 36 --elevations 25,55 --masks >/dev/null 2>&1
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model.scm" --force 2> "$WORK/build.log"
}
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "targets (detector issue): >= 15 fps at 640x480, >= 6 fps at 1024x768, < 300 MB"
echo
echo "| size      | frames | fps  | p50 total ms | p95 total ms | p50 features | p50 match | p50 pose | peak MB | detected |"
echo "|-----------|--------|------|--------------|--------------|--------------|-----------|----------|---------|----------|"
for size in 640x480 1024x768; do
  w=${size%x*} h=${size#*x}
  focal=$(awk -v w="$w" 'BEGIN { print 600 * w / 640 }')
  d="$WORK/frames_$size"
  [ -d "$d" ] || "$SYNTH" frames --out "$d" --count 40 --negatives 10 --occlusions 0,0.2,0.4 \
    --width "$w" --height "$h" --focal "$focal" --seed 11 >/dev/null 2>&1
  /usr/bin/time -v "$BUILD/detector/scm-detect" --model "$WORK/model.scm" \
    --camera "$d/camera.yaml" --input "$d" --jsonl "$WORK/det_$size.jsonl" 2> "$WORK/time_$size.txt"
  peak_kb=$(sed -nE 's/.*Maximum resident set size \(kbytes\): ([0-9]+).*/\1/p' "$WORK/time_$size.txt")
  fps=$(sed -nE 's/.* ([0-9.]+) fps;.*/\1/p' "$WORK/time_$size.txt")
  # Percentiles of the per-frame timings, from the JSON lines.
  stats=$(awk '
    function grab(key,   m) { if (match($0, "\"" key "\":[0-9.e+-]+")) { m = substr($0, RSTART, RLENGTH); sub(/.*:/, "", m); return m } return "" }
    { t = grab("total"); if (t != "") { n++; tot[n] = t; fe[n] = grab("features"); ma[n] = grab("match"); po[n] = grab("pose") }
      if ($0 ~ /"model":/) det++ }
    function pct(a, p,   i, j, k, tmp, b) { for (i = 1; i <= n; i++) b[i] = a[i] + 0
      for (i = 2; i <= n; i++) { tmp = b[i]; for (j = i - 1; j >= 1 && b[j] > tmp; j--) b[j + 1] = b[j]; b[j + 1] = tmp }
      k = int(p * (n - 1)) + 1; return b[k] }
    END { printf "%d %.1f %.1f %.1f %.1f %.1f %d", n, pct(tot, 0.5), pct(tot, 0.95), pct(fe, 0.5), pct(ma, 0.5), pct(po, 0.5), det }' \
    "$WORK/det_$size.jsonl")
  read -r n p50 p95 fe ma po det <<<"$stats"
  printf '| %-9s | %6d | %4.1f | %12.1f | %12.1f | %12.1f | %9.1f | %8.1f | %7.0f | %8d |\n' \
    "$size" "$n" "$fps" "$p50" "$p95" "$fe" "$ma" "$po" "$((peak_kb / 1024))" "$det"
done
echo
echo "work folder: $WORK"
