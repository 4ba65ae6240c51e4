#!/usr/bin/env bash
# Feature benchmark: each feature choice on the same data, in one run, one
# table. Today's choices: plain SIFT (the default) and SIFT with affine view
# simulation at build time (scm-build --affine-views: ASIFT's tilts of each
# photo; the detector stays plain SIFT). For each: the build (photos
# registered, time, points, descriptors, model size) and the detection
# (success by the angle from the frame's true viewing direction to the
# nearest training view, wrong poses, p50 time per frame).
#
# Sets (models built from views on one side of the object, frames from all
# around it, so that many frames are far from every training view):
#   box, cylinder: rendered (scm-synth), 18 turntable photos over half a turn
#     at 20 degrees elevation; 200 frames in clutter, 5-50 degrees
#     elevation, any azimuth, 640x480.
#   dtu_scan37: the 21 views on one side of the robot's sweep (their centres
#     below -0.1 along the sweep's principal axis) build the model, the other
#     28 are the frames (11-69 degrees from the nearest training view),
#     800x600, with the set's masks.
#
#   scripts/bench_features.sh [WORK_DIR]   (default: a temporary folder)
#   SCM_BENCH_SETS="box dtu_scan37" runs only the sets named.
# Writes WORK_DIR/features.md (the table) and WORK_DIR/angle_<set>.dat (the
# success per 10-degree bin, for the plot WORK_DIR/angle.png when gnuplot
# is installed).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_features: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
WORK="$(cd "$WORK" && pwd)"
DATA="$(cd .. && pwd)/shared/data"
SYNTH="$BUILD/tests/synth/scm-synth"
SETS="${SCM_BENCH_SETS:-box cylinder dtu_scan37}"
export QT_QPA_PLATFORM=offscreen

now() { date +%s.%N; }

# The feature choices: name and scm-build options.
FEATURES=("sift" "sift-affine")
declare -A BUILD_OPTS=([sift]="" [sift-affine]="--affine-views")

# render_set NAME OBJECT_OPTIONS...: DIR/train (18 photos, half a turn),
# DIR/ring (the full turn's truth), DIR/frames.
render_set() {
  local name="$1"; shift
  local d="$WORK/$name"
  [ -f "$d/frames/scene.json" ] && return 0
  rm -rf "$d"; mkdir -p "$d/train"
  "$SYNTH" turntable --out "$d/ring" --views 36 --elevations 20 --seed 3 "$@" >/dev/null 2>&1
  local i
  for i in $(seq -w 0 17); do ln -s "../ring/img_00$i.png" "$d/train/img_00$i.png"; done
  "$SYNTH" frames --out "$d/frames" --count 200 --min-elevation 5 --max-elevation 50 \
    --seed 12 "$@" >/dev/null 2>&1
}

# The dtu_scan37 split: training views and frames as folders of links, the
# frames' truth as its own cams.txt.
DTU_TRAIN="000003 000004 000005 000006 000007 000016 000017 000018 000019 000020 000021
000022 000034 000035 000036 000037 000038 000039 000040 000041 000042"
prepare_dtu() {
  local d="$WORK/dtu_scan37" src="$DATA/dtu_scan37"
  [ -f "$d/frames_cams.txt" ] && return 0
  rm -rf "$d"; mkdir -p "$d/train" "$d/frames"
  local f base
  for f in "$src"/images/*.jpg; do
    base=$(basename "$f" .jpg)
    if [[ " $(echo $DTU_TRAIN) " == *" $base "* ]]; then ln -s "$f" "$d/train/"; else ln -s "$f" "$d/frames/"; fi
  done
  { grep '^#' "$src/cams.txt"
    for f in "$d"/frames/*.jpg; do grep "^$(basename "$f") " "$src/cams.txt"; done; } > "$d/frames_cams.txt"
  # One calibration for the detector: the first frame's intrinsics.
  read -r fx fy cx cy <<<"$(grep -v '^#' "$d/frames_cams.txt" | head -n 1 | awk '{ print $2, $3, $4, $5 }')"
  echo "$fx $fy $cx $cy" > "$d/intrinsics.txt"
}

# p50 of the per-frame totals of a JSON Lines file.
p50_ms() {
  sed -nE 's/.*"total":([0-9.eE+-]+).*/\1/p' "$1" | sort -g |
    awk '{ v[NR] = $1 } END { if (NR) printf "%.1f", v[int((NR + 1) / 2)]; else print "n/a" }'
}

# Success per 10-degree bin of the angle to the nearest training view from
# a per-frame CSV (column 19), as "low high correct frames wrong".
angle_bins() {
  awk -F, 'NR > 1 && $2 == 1 && $19 != "nan" { b = 10 * int($19 / 10); n[b]++; c[b] += $6; w[b] += ($5 == 1 && $6 == 0) }
    END { for (k in n) print k, k + 10, c[k], n[k], w[k] }' "$1" | sort -n
}

# Correct/frames over [lo, hi) degrees from a bins file.
range_of() {
  awk -v lo="$2" -v hi="$3" '$1 >= lo && $2 <= hi { c += $3; n += $4 } END { printf "%d/%d", c, n }' "$1"
}

declare -a ROWS
run_feature() {
  local set="$1" feature="$2" train="$3" truth_train="$4" frames="$5" truth="$6"; shift 6
  local out="$WORK/$set/$feature"
  rm -rf "$out"; mkdir -p "$out"
  local t0 t1 build_s log="$out/build.log"
  t0=$(now)
  # shellcheck disable=SC2086
  "$BUILD/builder/scm-build" --images "$train" --out "$out/model.scm" --workspace "$out/ws" \
    --force --redo ${BUILD_OPTS[$feature]} "${BUILD_EXTRA[@]}" 2> "$log" || { cat "$log" >&2; return 1; }
  t1=$(now)
  build_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  local reg pts desc bytes
  reg=$(sed -nE 's/.*done: ([0-9]+\/[0-9]+) images registered.*/\1/p' "$log")
  read -r pts desc bytes <<<"$(sed -nE 's/.*model: .* \(([0-9]+) points, ([0-9]+) descriptors, ([0-9]+) bytes.*/\1 \2 \3/p' "$log")"
  "$BUILD/detector/scm-detect" --model "$out/model.scm" "$@" --input "$frames" \
    --jsonl "$out/detections.jsonl" 2> "$out/detect.log" || { cat "$out/detect.log" >&2; return 1; }
  "$BUILD/eval/scm-eval" --truth "$truth" --train-truth "$truth_train" --model "$out/model.scm" \
    --detections "$out/detections.jsonl" --per-frame "$out/per_frame.csv" > "$out/eval.md"
  angle_bins "$out/per_frame.csv" > "$out/bins.txt"
  awk '{ print ($1 + $2) / 2, ($4 ? 100 * $3 / $4 : 0) }' "$out/bins.txt" > "$WORK/angle_${set}_$feature.dat"
  local wrong
  wrong=$(awk '{ w += $5 } END { print w + 0 }' "$out/bins.txt")
  ROWS+=("| $set | $feature | $reg | $build_s | $pts | $desc | $((bytes / 1024)) | $(range_of "$out/bins.txt" 0 20) | $(range_of "$out/bins.txt" 20 40) | $(range_of "$out/bins.txt" 40 70) | $wrong | $(p50_ms "$out/detections.jsonl") |")
}

for set in $SETS; do
  case "$set" in
    box|cylinder)
      if [ "$set" = box ]; then render_set box; else render_set cylinder --object cylinder --texture label; fi
      BUILD_EXTRA=(--camera "$WORK/$set/ring/camera.yaml")
      for feature in "${FEATURES[@]}"; do
        run_feature "$set" "$feature" "$WORK/$set/train" "$WORK/$set/ring/scene.json" \
          "$WORK/$set/frames" "$WORK/$set/frames/scene.json" --camera "$WORK/$set/frames/camera.yaml"
      done ;;
    dtu_scan37)
      prepare_dtu
      read -r fx fy cx cy < "$WORK/dtu_scan37/intrinsics.txt"
      BUILD_EXTRA=(--masks "$DATA/dtu_scan37/masks")
      for feature in "${FEATURES[@]}"; do
        run_feature dtu_scan37 "$feature" "$WORK/dtu_scan37/train" "$DATA/dtu_scan37/cams.txt" \
          "$WORK/dtu_scan37/frames" "$WORK/dtu_scan37/frames_cams.txt" --fx "$fx" --fy "$fy" --cx "$cx" --cy "$cy"
      done ;;
    *) echo "bench_features: unknown set $set" >&2; exit 2 ;;
  esac
done

{
  echo "| set | feature | registered | build (s) | points | descriptors | model (KB) | correct 0-20 deg | 20-40 deg | 40-70 deg | wrong poses | p50 ms/frame |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${ROWS[@]}"
  echo
  echo "Angles: from the frame's true viewing direction to the nearest training view's (scm-eval --per-frame, last column)."
  echo "Correct: within 5 degrees and 5% of the distance. Work folder: $WORK"
} | tee "$WORK/features.md"

if command -v gnuplot >/dev/null; then
  plots=""
  for f in "$WORK"/angle_*.dat; do
    t=$(basename "$f" .dat); t=${t#angle_}
    plots+="${plots:+, }\"$f\" using 1:2 with linespoints lw 2 title \"$t\" noenhanced"
  done
  gnuplot <<EOF || echo "bench_features: gnuplot failed" >&2
set terminal pngcairo size 900,520
set output "$WORK/angle.png"
set xlabel "angle to the nearest training view (degrees)"
set ylabel "correct poses (%)"
set yrange [0:105]
set key outside below
plot $plots
EOF
fi
