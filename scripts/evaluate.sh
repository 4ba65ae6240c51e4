#!/usr/bin/env bash
# The evaluation protocol, end to end (evaluation issue):
#   1. synthetic suite: a turntable model, test frames across occlusion
#      levels 0-80% with clutter and distractors, object-free frames;
#   2. each real dataset with ground truth in ../shared/data: a model from
#      the even-numbered views, the odd ones localized;
#   3. builder quality of every model (registered photos, points, track
#      length, reprojection error, size);
#   4. ablations on the same frames: view-vector gating, guided matching,
#      medoid versus mean descriptors,
#      FLANN versus brute force, RANSAC solvers, refinement;
#   5. the benchmark's ORB baseline on the same frames;
#   6. several objects per frame: a second model, frames with 0-2 copies of
#      each object side by side, precision and recall of both models;
#   7. trust (the report's section 6): wrong poses per occlusion level on the suite's frames and a
#      second seed's, the confidence's reliability table and the recall a
#      --min-confidence costs, and tracking (--track) against full detection
#      on real sequences (each real dataset's views in order, as a video).
# Writes OUT/REPORT.md with tables and gnuplot PNG plots (detection rate
# against occlusion, rotation error histogram, error against distance).
# The full run also replaces the block between the "evaluate.sh" markers in
# docs/RESULTS.md with the report.
#
#   scripts/evaluate.sh [--quick] [--out DIR]     (default DIR: eval_out/)
#
# --quick: 24-step turntables, 20 test frames + 5 object-free ones, two
# ablations, 9 multi-object frames, no real datasets, docs/RESULTS.md
# untouched (for the test).
set -euo pipefail
cd "$(dirname "$0")/.."
QUICK=0
OUT=eval_out
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) QUICK=1 ;;
    --out) OUT="$2"; shift ;;
    -h|--help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "evaluate.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[ "${SCM_SKIP_SETUP:-0}" = "1" ] || scripts/setup.sh >/dev/null
BUILD="${SCM_BUILD_DIR:-build}"
SYNTH="$BUILD/tests/synth/scm-synth"
SCM_BUILD="$BUILD/builder/scm-build"
DETECT="$BUILD/detector/scm-detect"
EVAL="$BUILD/eval/scm-eval"
ORB="$BUILD/tests/baseline/scm-orb-baseline"
FIT="$BUILD/eval/scm-fit-confidence"
DATA=../shared/data
mkdir -p "$OUT"
REPORT="$OUT/REPORT.md"
started=$(date +%s)
log() { echo "evaluate.sh: $*" >&2; }

if [ "$QUICK" = 1 ]; then
  VIEWS=24 FRAMES=20 NEGATIVES=5 ABL_FRAMES=20 ABL_NEG=5 MULTI_FRAMES=9
  ABLATIONS=("--no-gating" "--solver posit")
else
  VIEWS=36 FRAMES=300 NEGATIVES=100 ABL_FRAMES=100 ABL_NEG=20 MULTI_FRAMES=90
  ABLATIONS=("--no-gating" "--gate-angle 90" "--hess-check" "--no-guided" "--index kdtree" "--index bruteforce"
             "--solver ap3p" "--solver p3p" "--solver epnp" "--solver posit" "--refine lm")
fi

# Builder summary line ("done: ...") of a build log, and the model cameras
# against the ground truth: the RMS camera-centre residual of scm-eval's
# alignment (its report's line for the model named MODEL_NAME, when given).
builder_row() {
  local name="$1" log_file="$2" model="$3" eval_md="$4" model_name="${5:-}"
  local line cams
  line=$(grep -m1 'scm-build: done:' "$log_file" || echo "scm-build: done: (no summary)")
  cams=$(grep -E "^(alignment|model ${model_name}\b).*RMS residual" "$eval_md" | head -1 |
    sed -nE 's/.* ([0-9]+) training cameras, RMS residual ([0-9.e+-]+).*/\2 over \1 cameras/p' || true)
  echo "| $name | ${line#scm-build: done: } | $(stat -c %s "$model") | ${cams:--} |" >> "$OUT/builder.md"
}
# "correct/frames" of the first table of an scm-eval report.
correct_of() { grep -m1 '^| all' "$1" | awk -F'|' '{ gsub(/ /, ""); print $5 "/" $3 }'; }
false_of() { sed -nE 's/.*false detections: ([0-9]+).*/\1/p' "$1"; }

echo "| model | builder summary | bytes | camera centres vs truth (RMS, truth units) |" > "$OUT/builder.md"
echo "|-------|-----------------|-------|--------------------------------------------|" >> "$OUT/builder.md"

# 1. Synthetic suite.
S="$OUT/synthetic"
mkdir -p "$S"
log "synthetic: rendering $VIEWS x 2 training photos and $FRAMES + $NEGATIVES frames"
"$SYNTH" turntable --out "$S/train" --views "$VIEWS" --elevations 25,55 --masks --seed 1 >/dev/null 2> "$S/synth_train.log"
"$SYNTH" frames --out "$S/frames" --count "$FRAMES" --negatives "$NEGATIVES" \
  --occlusions 0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8 --seed 5 >/dev/null 2> "$S/synth_frames.log"
log "synthetic: building the model"
"$SCM_BUILD" --images "$S/train" --masks "$S/train/masks" --camera "$S/train/camera.yaml" \
  --out "$S/model.scm" --name box --force 2> "$S/build.log"
log "synthetic: detecting"
"$DETECT" --model "$S/model.scm" --camera "$S/frames/camera.yaml" --input "$S/frames" \
  --jsonl "$S/detections.jsonl" 2> "$S/detect.log"
"$EVAL" --truth "$S/frames/scene.json" --train-truth "$S/train/scene.json" --model "$S/model.scm" \
  --detections "$S/detections.jsonl" --per-frame "$S/per_frame.csv" > "$S/eval.md"
builder_row "synthetic turntable" "$S/build.log" "$S/model.scm" "$S/eval.md"
# 7. Trust: a second seed's frames with the same model.
if [ "$QUICK" = 0 ]; then
  log "trust: a second seed's $FRAMES frames"
  "$SYNTH" frames --out "$S/frames6" --count "$FRAMES" --negatives 0 \
    --occlusions 0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8 --seed 6 >/dev/null 2> "$S/synth_frames6.log"
  "$DETECT" --model "$S/model.scm" --camera "$S/frames6/camera.yaml" --input "$S/frames6" \
    --jsonl "$S/detections6.jsonl" 2> "$S/detect6.log"
  "$EVAL" --truth "$S/frames6/scene.json" --train-truth "$S/train/scene.json" --model "$S/model.scm" \
    --detections "$S/detections6.jsonl" --per-frame "$S/per_frame6.csv" > "$S/eval6.md"
  # Every verified pose (--min-confidence 0), for the confidence's reliability and what each
  # threshold costs: the default threshold would hide the low end.
  for seed in 5 6; do
    frames_dir="$S/frames"; [ "$seed" = 6 ] && frames_dir="$S/frames6"
    "$DETECT" --model "$S/model.scm" --camera "$frames_dir/camera.yaml" --input "$frames_dir" \
      --min-confidence 0 --jsonl "$S/detections_c0_$seed.jsonl" 2> "$S/detect_c0_$seed.log"
    "$EVAL" --truth "$frames_dir/scene.json" --train-truth "$S/train/scene.json" --model "$S/model.scm" \
      --detections "$S/detections_c0_$seed.jsonl" --per-frame "$S/per_frame_c0_$seed.csv" > /dev/null
  done
fi
fps=$(grep -oE '[0-9.]+ fps' "$S/detect.log" | head -1)
log "synthetic: ORB baseline"
"$ORB" build --model "$S/model.scm" --images "$S/train" --masks "$S/train/masks" \
  --out "$S/orb.yml.gz" 2> "$S/orb_build.log"
"$ORB" detect --orb "$S/orb.yml.gz" --camera "$S/frames/camera.yaml" --input "$S/frames" \
  --jsonl "$S/orb.jsonl" 2> "$S/orb_detect.log"
"$EVAL" --truth "$S/frames/scene.json" --train-truth "$S/train/scene.json" --model "$S/model.scm" \
  --detections "$S/orb.jsonl" --per-frame "$S/orb_per_frame.csv" > "$S/orb_eval.md"
orb_fps=$(grep -oE '[0-9.]+ fps' "$S/orb_detect.log" | head -1)

# 4. Ablations on their own (smaller) frame set.
A="$OUT/ablations"
mkdir -p "$A"
"$SYNTH" frames --out "$A/frames" --count "$ABL_FRAMES" --negatives "$ABL_NEG" \
  --occlusions 0,0.2,0.4,0.6,0.8 --seed 8 >/dev/null 2> "$A/synth_frames.log"
{
  echo "| variant | correct | false det. | fps |"
  echo "|---------|---------|------------|-----|"
} > "$A/table.md"
run_variant() {  # [MODEL=path] run_variant LABEL DETECTOR_OPTIONS...
  local label="$1"; shift
  local tag model="${MODEL:-$S/model.scm}"
  tag=$(echo "$label" | tr -c 'a-z0-9' '_')
  "$DETECT" --model "$model" --camera "$A/frames/camera.yaml" --input "$A/frames" \
    --jsonl "$A/$tag.jsonl" "$@" 2> "$A/$tag.log"
  "$EVAL" --truth "$A/frames/scene.json" --train-truth "$S/train/scene.json" --model "$model" \
    --detections "$A/$tag.jsonl" > "$A/$tag.md"
  echo "| $label | $(correct_of "$A/$tag.md") | $(false_of "$A/$tag.md") | $(grep -oE '[0-9.]+ fps' "$A/$tag.log" | head -1) |" >> "$A/table.md"
}
log "ablations: ${#ABLATIONS[@]} variants on $ABL_FRAMES + $ABL_NEG frames"
run_variant "defaults"
for a in "${ABLATIONS[@]}"; do
  # shellcheck disable=SC2086
  run_variant "$a" $a
done
# Medoid (the default) against mean descriptors: the same reconstruction
# (the workspace's stages are reused), only the representatives differ.
"$SCM_BUILD" --images "$S/train" --masks "$S/train/masks" --camera "$S/train/camera.yaml" \
  --workspace "$S/model_workspace" --out "$S/model_mean.scm" --representative mean \
  --force 2> "$S/build_mean.log"
MODEL="$S/model_mean.scm" run_variant "model: mean descriptors (scm-build --representative mean)"
# The descriptor code (default opq16): the same reconstruction, descriptors
# stored as extracted (u8, 128 bytes), in 32 bytes or in 16 without the rotation.
for code in u8 pq32 pq16; do
  "$SCM_BUILD" --images "$S/train" --masks "$S/train/masks" --camera "$S/train/camera.yaml" \
    --workspace "$S/model_workspace" --out "$S/model_$code.scm" --descriptor-code "$code" \
    --force 2> "$S/build_$code.log"
  MODEL="$S/model_$code.scm" run_variant "model: scm-build --descriptor-code $code ($(stat -c %s "$S/model_$code.scm") bytes; default $(stat -c %s "$S/model.scm"))"
done
# Image-retrieval pairs from the start (the default adds them only when the
# sequential window leaves photos unregistered): a new reconstruction.
if [ "$QUICK" = 0 ]; then
  "$SCM_BUILD" --images "$S/train" --masks "$S/train/masks" --camera "$S/train/camera.yaml" \
    --workspace "$S/model_retrieval_workspace" --out "$S/model_retrieval.scm" --retrieval always \
    --force 2> "$S/build_retrieval.log"
  MODEL="$S/model_retrieval.scm" run_variant "model: scm-build --retrieval always"
fi

# 6. Several objects per frame: a second object (another box, other
# textures), its own turntable model, frames cycling through 0-2 copies of
# each, both models searched in one pass.
M="$OUT/multi"
mkdir -p "$M"
log "multi-object: a second model and $MULTI_FRAMES frames"
"$SYNTH" turntable --out "$M/train2" --size 150,100,110 --texture-seed 11 --views "$VIEWS" \
  --elevations 25,55 --masks --seed 4 >/dev/null 2> "$M/synth_train.log"
"$SCM_BUILD" --images "$M/train2" --masks "$M/train2/masks" --camera "$M/train2/camera.yaml" \
  --out "$M/model2.scm" --name second_box --force 2> "$M/build.log"
"$SYNTH" multi --out "$M/frames" --objects-from "$S/train/scene.json,$M/train2/scene.json" \
  --count "$MULTI_FRAMES" --max-instances 2 --seed 6 >/dev/null 2> "$M/synth_frames.log"
"$DETECT" --model "$S/model.scm" --model "$M/model2.scm" --max-instances 2 \
  --camera "$M/frames/camera.yaml" --input "$M/frames" --jsonl "$M/detections.jsonl" 2> "$M/detect.log"
"$EVAL" --truth "$M/frames/scene.json" --model "$S/model.scm" --train-truth "$S/train/scene.json" \
  --model "$M/model2.scm" --train-truth "$M/train2/scene.json" --detections "$M/detections.jsonl" \
  --per-frame "$M/per_copy.csv" > "$M/eval.md"
builder_row "second synthetic turntable" "$M/build.log" "$M/model2.scm" "$M/eval.md" second_box
multi_fps=$(grep -oE '[0-9.]+ fps' "$M/detect.log" | head -1)

# 2. Real datasets: even views -> model, odd views localized.
R="$OUT/real"
mkdir -p "$R"
{
  echo "| dataset | odd views | localized (5 deg / 5%) | median rot (deg) | median trans (%) |"
  echo "|---------|-----------|------------------------|------------------|------------------|"
} > "$R/table.md"
{
  echo "| sequence (every view in order) | detector | frames | right poses | wrong poses | speed |"
  echo "|--------------------------------|----------|--------|-------------|-------------|-------|"
} > "$R/sequences.md"
if [ "$QUICK" = 0 ] && [ -d "$DATA" ]; then
  for ds in "$DATA"/*/; do
    ds=${ds%/}
    name=$(basename "$ds")
    [ -f "$ds/cams.txt" ] || continue
    log "real: $name"
    d="$R/$name"
    rm -rf "$d"
    mkdir -p "$d/train" "$d/test"
    i=0
    for img in $(ls "$ds/images" | sort); do
      if [ $((i % 2)) = 0 ]; then
        ln -s "$(realpath "$ds/images/$img")" "$d/train/$img"
        if [ -f "$ds/masks/$img.png" ]; then
          mkdir -p "$d/train/masks"
          ln -s "$(realpath "$ds/masks/$img.png")" "$d/train/masks/$img.png"
        fi
      else
        ln -s "$(realpath "$ds/images/$img")" "$d/test/$img"
      fi
      i=$((i + 1))
    done
    # The dataset's intrinsics (first camera) as an OpenCV calibration.
    first=$(grep -v '^#' "$ds/cams.txt" | head -1)
    img0="$ds/images/$(echo "$first" | awk '{ print $1 }')"
    size=$(file -L "$img0" | grep -oE '[0-9]+ ?x ?[0-9]+' | tail -1 | tr -d ' ')
    read -r fx fy cx cy <<<"$(echo "$first" | awk '{ print $2, $3, $4, $5 }')"
    cat > "$d/camera.yaml" <<EOF
%YAML:1.0
---
image_width: ${size%x*}
image_height: ${size#*x}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ $fx, 0., $cx, 0., $fy, $cy, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
EOF
    masks=()
    [ -d "$d/train/masks" ] && masks=(--masks "$d/train/masks")
    if ! "$SCM_BUILD" --images "$d/train" "${masks[@]}" --camera "$d/camera.yaml" \
        --out "$d/model.scm" --force 2> "$d/build.log"; then
      echo "| $name | - | build failed: $(tail -1 "$d/build.log") | - | - |" >> "$R/table.md"
      continue
    fi
    "$DETECT" --model "$d/model.scm" --camera "$d/camera.yaml" --input "$d/test" \
      --jsonl "$d/detections.jsonl" 2> "$d/detect.log"
    "$EVAL" --truth "$ds/cams.txt" --train-truth "$ds/cams.txt" --model "$d/model.scm" \
      --detections "$d/detections.jsonl" --per-frame "$d/per_frame.csv" > "$d/eval.md"
    builder_row "$name (even views)" "$d/build.log" "$d/model.scm" "$d/eval.md"
    # Every view in order as a video: full detection against tracking.
    mkdir -p "$d/sequence"
    for img in $(ls "$ds/images" | sort); do ln -sf "$(realpath "$ds/images/$img")" "$d/sequence/$img"; done
    for mode in full track; do
      extra=()
      [ "$mode" = track ] && extra=(--track)
      "$DETECT" --model "$d/model.scm" --camera "$d/camera.yaml" --input "$d/sequence" \
        --jsonl "$d/sequence_$mode.jsonl" "${extra[@]}" 2> "$d/sequence_$mode.log"
      "$EVAL" --truth "$ds/cams.txt" --train-truth "$ds/cams.txt" --model "$d/model.scm" \
        --detections "$d/sequence_$mode.jsonl" --per-frame "$d/sequence_$mode.csv" > "$d/sequence_$mode.md"
      grep -m1 '^| all' "$d/sequence_$mode.md" | awk -F'|' -v n="$name" -v m="$mode" \
        -v fps="$(grep -oE '[0-9.]+ fps' "$d/sequence_$mode.log" | head -1)" \
        '{ gsub(/ /, ""); printf "| %s | %s | %s | %s | %s | %s |\n", n, (m == "track" ? "--track" : "full detection"), $3, $5, $9, fps }' >> "$R/sequences.md"
    done
    grep -m1 '^| all' "$d/eval.md" | awk -F'|' -v n="$name" '{ gsub(/ /, ""); printf "| %s | %s | %s (%s) | %s | %s |\n", n, $3, $5, $6, $7, $8 }' >> "$R/table.md"
  done
else
  echo "| (skipped: --quick or no $DATA) | | | | |" >> "$R/table.md"
fi

# Plots (gnuplot).
P="$OUT/plots"
mkdir -p "$P"
rate_dat() {  # scm-eval report -> "occlusion% success% frames"
  awk -F'|' '/pose metrics/ { exit } /^\| [0-9]+%/ { o = $2; gsub(/[ %]/, "", o); s = $6; gsub(/[ %]/, "", s); n = $3; gsub(/ /, "", n); print o, s, n }' "$1" | head -20
}
rate_dat "$S/eval.md" > "$P/rate_siftcloud.dat"
rate_dat "$S/orb_eval.md" > "$P/rate_orb.dat"
awk -F, 'NR > 1 && $6 == 1 { print $7 }' "$S/per_frame.csv" > "$P/rot_err.dat"
awk -F, 'NR > 1 && $6 == 1 { print 100 * $9 }' "$S/per_frame.csv" > "$P/trans_err.dat"
awk -F, 'NR > 1 && $6 == 1 { print $10, 100 * $9, $7 }' "$S/per_frame.csv" > "$P/err_vs_distance.dat"
# Viewing direction of each correct detection (elevation, azimuth, errors).
awk -F, 'NR > 1 && $6 == 1 { print $13, $14, $7, 100 * $9 }' "$S/per_frame.csv" > "$P/err_vs_view.dat"
# Correct detections against the frame's number of features (bins of 500,
# those of at least 10 frames: a rate of one or two frames says nothing).
awk -F, 'NR > 1 && $2 == 1 && $15 >= 0 { b = 500 * int($15 / 500); n[b]++; c[b] += $6 }
  END { for (b in n) if (n[b] >= 10) printf "%d %.1f %d\n", b + 250, 100 * c[b] / n[b], n[b] }' \
  "$S/per_frame.csv" | sort -n > "$P/rate_vs_features.dat"
plots=0
if command -v gnuplot >/dev/null; then
  # Legends below the plots, never over the data; rotation and translation
  # in the same colour and marker in every plot.
  gnuplot <<EOF && plots=1
set terminal pngcairo size 800,540 noenhanced
set key outside below center horizontal
set style line 1 pt 5 ps 0.8 lc rgb "#7b2fbf"
set style line 2 pt 7 ps 0.8 lc rgb "#17a589"
set output "$P/detection_vs_occlusion.png"
set title "Correct detections against occlusion (synthetic; labels: frames per level)"
set xlabel "occluded fraction of the silhouette (%)"; set ylabel "correct (%)"
set yrange [0:112]; set grid
plot "$P/rate_siftcloud.dat" using 1:2 with linespoints lw 2 lc rgb "#7b2fbf" title "siftcloud", \
     "" using 1:2:3 with labels offset 0,1 font ",8" notitle, \
     "$P/rate_orb.dat" using 1:2 with linespoints lw 2 lc rgb "#e67e22" title "ORB baseline"
set output "$P/rotation_error_histogram.png"
set title "Rotation error of correct detections (bins of 0.1 degrees)"
set xlabel "rotation error (degrees)"; set ylabel "frames"; set autoscale y
binwidth = 0.1; bin(x) = binwidth * floor(x / binwidth)
set boxwidth binwidth
set style fill solid 0.6
plot "$P/rot_err.dat" using (bin(\$1) + binwidth / 2):(1.0) smooth freq with boxes lc rgb "#7b2fbf" title "siftcloud"
set output "$P/translation_error_histogram.png"
set title "Translation error of correct detections (bins of 0.05%)"
set xlabel "translation error (% of the camera-object distance)"; set ylabel "frames"
binwidth = 0.05; set boxwidth binwidth
plot "$P/trans_err.dat" using (bin(\$1) + binwidth / 2):(1.0) smooth freq with boxes lc rgb "#17a589" title "siftcloud"
set ylabel "rotation error (degrees), translation error (% of distance)"
set output "$P/error_vs_distance.png"
set title "Pose error of correct detections against camera distance"
set xlabel "distance (mm)"
plot "$P/err_vs_distance.dat" using 1:3 with points ls 1 title "rotation (degrees)", \
     "" using 1:2 with points ls 2 title "translation (% of distance)"
set output "$P/error_vs_view_elevation.png"
set title "Pose error of correct detections against the viewing elevation"
set xlabel "camera elevation above the object's x-y plane (degrees)"
plot "$P/err_vs_view.dat" using 1:3 with points ls 1 title "rotation (degrees)", \
     "" using 1:4 with points ls 2 title "translation (% of distance)"
set output "$P/error_vs_view_azimuth.png"
set title "Pose error of correct detections against the viewing azimuth (about the object's z axis)"
set xlabel "camera azimuth in the object frame (degrees)"
plot "$P/err_vs_view.dat" using 2:3 with points ls 1 title "rotation (degrees)", \
     "" using 2:4 with points ls 2 title "translation (% of distance)"
set output "$P/detection_vs_features.png"
set title "Correct detections against the frame's number of features (labels: frames per bin)"
set xlabel "SIFT features in the frame (bins of 500 with at least 10 frames)"; set ylabel "correct (%)"
set yrange [0:112]
plot "$P/rate_vs_features.dat" using 1:2 with points pt 7 ps 1.3 lc rgb "#7b2fbf" title "siftcloud", \
     "" using 1:2:3 with labels offset 0,1 font ",8" notitle
EOF
else
  log "gnuplot not found: no plots (scripts/setup.sh installs gnuplot-nox)"
fi

elapsed=$(( $(date +%s) - started ))
{
  echo "# Evaluation report"
  echo
  echo "Generated by \`scripts/evaluate.sh$([ "$QUICK" = 1 ] && echo " --quick")\` on $(date -u '+%Y-%m-%d %H:%M UTC'),"
  echo "$(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), in ${elapsed} s."
  echo
  echo "## 1. Synthetic suite"
  echo
  echo "Model: ${VIEWS}-step turntable at 25 and 55 degrees (masks); $FRAMES test frames"
  echo "(occlusion 0-80%, clutter, distractors) and $NEGATIVES object-free frames."
  echo "siftcloud: $fps; ORB baseline: $orb_fps (wall clock, decoding included)."
  echo
  echo "### siftcloud"
  echo
  cat "$S/eval.md"
  echo
  echo "### ORB baseline (ORB + brute-force Hamming + solvePnPRansac)"
  echo
  cat "$S/orb_eval.md"
  echo
  if [ "$plots" = 1 ]; then
    echo "![detection against occlusion](plots/detection_vs_occlusion.png)"
    echo "![rotation error histogram](plots/rotation_error_histogram.png)"
    echo "![translation error histogram](plots/translation_error_histogram.png)"
    echo "![error against distance](plots/error_vs_distance.png)"
    echo "![error against viewing elevation](plots/error_vs_view_elevation.png)"
    echo "![error against viewing azimuth](plots/error_vs_view_azimuth.png)"
    echo "![detection against number of features](plots/detection_vs_features.png)"
    echo
  fi
  echo "## 2. Real datasets (even views -> model, odd views localized)"
  echo
  cat "$R/table.md"
  echo
  echo "## 3. Builder quality"
  echo
  cat "$OUT/builder.md"
  echo
  echo "## 4. Ablations ($ABL_FRAMES frames at 0-80% occlusion + $ABL_NEG object-free)"
  echo
  cat "$A/table.md"
  echo
  echo "## 5. Several objects per frame"
  echo
  echo "Two models (the suite's box and a second box with other textures, each from its own"
  echo "${VIEWS}-step turntable); $MULTI_FRAMES frames cycling through 0-2 copies of each, standing side by"
  echo "side on a cluttered background with distractors; \`scm-detect --max-instances 2\`, both"
  echo "models in one pass: $multi_fps."
  echo
  cat "$M/eval.md"
  echo
  if [ "$QUICK" = 0 ]; then
    echo "## 6. Trust: wrong poses, confidence, tracking"
    echo
    echo "A wrong pose is worse than \"absent\". The suite's $FRAMES frames (seed 5, section 1) and"
    echo "another $FRAMES of the same protocol (seed 6), default options:"
    echo
    echo "| occlusion | seed 5: detected | right | wrong | seed 6: detected | right | wrong |"
    echo "|-----------|------------------|-------|-------|------------------|-------|-------|"
    occlusion_rows() { awk -F'|' '/pose metrics/ { exit } /^\| ([0-9]+%|all)/ { print $2 "|" $4 "|" $5 "|" $9 }' "$1"; }
    paste -d'|' <(occlusion_rows "$S/eval.md") <(occlusion_rows "$S/eval6.md" | cut -d'|' -f2-) |
      awk -F'|' '{ printf "|%s|%s|%s|%s|%s|%s|%s|\n", $1, $2, $3, $4, $5, $6, $7 }'
    echo
    echo "The calibrated confidence (the JSON line's \`confidence\`, detector/confidence.h: fitted"
    echo "on these rendered frames with a relaxed verification) against the outcome, both seeds, every"
    echo "pose that passes verification (\`--min-confidence 0\`; the default, 0.5, reports those from"
    echo "0.5 up):"
    echo
    "$FIT" --check "$S/per_frame_c0_5.csv" "$S/per_frame_c0_6.csv" || echo "(no detection with a confidence)"
    echo
    echo "What \`--min-confidence\` costs on the same 2 x $FRAMES frames, from the \`--min-confidence 0\`"
    echo "run (the best pose of a frame dropped below the threshold; scm-detect itself then also"
    echo "searches again from the finest octave, so its own figures at a threshold can be a little higher):"
    echo
    echo "| --min-confidence | right poses | wrong poses | right at 60% | right at 80% |"
    echo "|------------------|-------------|-------------|--------------|--------------|"
    for c in 0 0.5 0.8 0.9 0.95; do
      awk -F, -v c="$c" 'FNR > 1 && $2 == 1 && $5 == 1 && $17 >= c {
          if ($6 == 1) { r++; if ($3 + 0 == 0.6) r6++; if ($3 + 0 == 0.8) r8++ } else w++ }
        END { printf "| %s | %d | %d | %d | %d |\n", c, r, w, r6, r8 }' "$S/per_frame_c0_5.csv" "$S/per_frame_c0_6.csv"
    done
    echo
    echo "Real sequences: each dataset's views in order as a video (the model from its even views),"
    echo "full detection against \`--track\` (optical flow, SIFT near the previous pose):"
    echo
    cat "$R/sequences.md"
    echo
    echo "The confidence on the real frames (odd views and sequences of every real dataset):"
    echo
    real_csvs=$(ls "$R"/*/per_frame.csv "$R"/*/sequence_*.csv 2>/dev/null || true)
    # shellcheck disable=SC2086
    [ -n "$real_csvs" ] && { "$FIT" --check $real_csvs || echo "(no detection with a confidence)"; }
    echo
  fi
} > "$REPORT"
log "report: $REPORT (${elapsed} s)"

if [ "$QUICK" = 0 ] && [ -f docs/RESULTS.md ] && grep -q '<!-- evaluate.sh begin -->' docs/RESULTS.md; then
  # Replace the marked block of docs/RESULTS.md with the report (plots stay in OUT).
  awk -v report="$REPORT" '
    /<!-- evaluate.sh begin -->/ { print; while ((getline l < report) > 0) { sub(/^# /, "## ", l); if (l !~ /^!\[/) print l }; skip = 1; next }
    /<!-- evaluate.sh end -->/ { skip = 0 }
    !skip' docs/RESULTS.md > docs/RESULTS.md.tmp && mv docs/RESULTS.md.tmp docs/RESULTS.md
  log "docs/RESULTS.md: evaluation block rewritten"
fi
