#!/usr/bin/env bash
# Builder benchmark: scm-build against COLMAP's own CPU pipeline
# (feature_extractor + exhaustive_matcher + mapper) on the same images, in
# the same run, on a synthetic 36-view 1024x768 turntable, dtu_scan37 and
# temple_sparse_ring (16 photos of low texture; COLMAP's mapper leaves photos
# out, the builder's second pass registers them). Prints wall times, their
# ratio, registered images and points for both, and the model size as a
# fraction of the raw extracted features.
#   scripts/bench_build.sh [WORK_DIR]     (default: a temporary folder)
#   SCM_BENCH_SETS="temple_sparse_ring" runs only the sets named.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_build: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
export QT_QPA_PLATFORM=offscreen

now() { date +%s.%N; }

if [[ " ${SCM_BENCH_SETS:-synthetic_1024x768} " == *" synthetic_1024x768 "* ]]; then
  "$BUILD/tests/synth/scm-synth" turntable --out "$WORK/synth" --views 36 --width 1024 \
    --height 768 --focal 960 --seed 7 >/dev/null 2>&1
fi

declare -a ROWS
run_case() {
  local name="$1" images="$2"; shift 2
  local out="$WORK/$name"
  rm -rf "$out"; mkdir -p "$out"
  # This project's builder.
  local t0 t1 ours_s ours_log
  t0=$(now)
  ours_log="$out/scm-build.log"
  "$BUILD/builder/scm-build" --images "$images" --out "$out/model.scm" \
    --workspace "$out/ws" --force --redo "$@" 2> "$ours_log" || { cat "$ours_log" >&2; return 1; }
  t1=$(now)
  ours_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  local ours_reg ours_pts ours_pct
  ours_reg=$(sed -nE 's/.*done: ([0-9]+)\/([0-9]+) images registered.*/\1\/\2/p' "$ours_log")
  ours_pts=$(sed -nE 's/.*mapping: .* registered, ([0-9]+) points.*/\1/p' "$ours_log" | tail -n 1)
  ours_pct=$(sed -nE 's/.*bytes \(([0-9.]+)% of the raw features\).*/\1/p' "$ours_log")
  # COLMAP's own CPU pipeline on the same images.
  mkdir -p "$out/colmap/sparse"
  t0=$(now)
  # A failing stage (COLMAP's mapper gives up on some sets) counts as
  # zero registered images, not as a failed benchmark.
  colmap feature_extractor --database_path "$out/colmap/db.db" --image_path "$images" \
    --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 > "$out/colmap/log" 2>&1 &&
  colmap exhaustive_matcher --database_path "$out/colmap/db.db" --SiftMatching.use_gpu 0 \
    >> "$out/colmap/log" 2>&1 &&
  colmap mapper --database_path "$out/colmap/db.db" --image_path "$images" \
    --output_path "$out/colmap/sparse" >> "$out/colmap/log" 2>&1 ||
    echo "bench_build: COLMAP's pipeline failed on $name (see $out/colmap/log)" >&2
  t1=$(now)
  local colmap_s colmap_reg=0 colmap_pts=0 d r p
  colmap_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  for d in "$out"/colmap/sparse/*/; do
    [ -d "$d" ] || continue
    colmap model_analyzer --path "$d" > "$out/colmap/analyze.txt" 2>&1 || continue
    r=$(sed -nE 's/.*Registered images: ([0-9]+).*/\1/p' "$out/colmap/analyze.txt")
    p=$(sed -nE 's/.*Points: ([0-9]+).*/\1/p' "$out/colmap/analyze.txt")
    if [ "${r:-0}" -gt "$colmap_reg" ]; then colmap_reg=$r; colmap_pts=$p; fi
  done
  local n
  n=$(ls "$images" | grep -ciE '\.(png|jpg|jpeg)$')
  ROWS+=("$(printf '| %-22s | %8s | %9s | %6s | %10s | %10s | %9s | %9s | %8s%% |' \
    "$name" "$ours_s" "$colmap_s" "$(awk -v a="$ours_s" -v b="$colmap_s" 'BEGIN { printf "%.2f", a / b }')" \
    "$ours_reg" "$colmap_reg/$n" "$ours_pts" "$colmap_pts" "$ours_pct")")
}

SETS="${SCM_BENCH_SETS:-synthetic_1024x768 dtu_scan37 temple_sparse_ring}"
wanted() { [[ " $SETS " == *" $1 "* ]]; }
if wanted synthetic_1024x768; then
  run_case synthetic_1024x768 "$WORK/synth" --camera "$WORK/synth/camera.yaml"
fi
for set in dtu_scan37 temple_sparse_ring; do
  if wanted "$set" && [ -d "../shared/data/$set/images" ]; then
    run_case "$set" "../shared/data/$set/images"
  fi
done

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); $(colmap -h 2>&1 | grep -m1 -o 'COLMAP [0-9.]*')"
echo "target: time ratio <= 0.33 with at least as many registered images; model <= 2% of raw features"
echo
echo "| set                    | ours (s) | COLMAP (s) | ratio | ours reg.  | COLMAP reg. | ours pts  | COLMAP pts | model/raw |"
echo "|------------------------|----------|-----------|--------|------------|------------|-----------|-----------|-----------|"
printf '%s\n' "${ROWS[@]}"
echo
echo "work folder: $WORK"
