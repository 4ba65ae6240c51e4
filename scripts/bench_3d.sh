#!/usr/bin/env bash
# 3D evidence benchmark (issue 24): the same rendered frames, the same
# model, monocular against RGB-D (scm-detect --depth) and stereo
# (scm-detect --stereo, the same frames as the left camera's, with a right
# camera SCM_BENCH_BASELINE mm beside it, default 120, turned 2 degrees
# towards it) in one run. A metric
# model (a rendered two-ring turntable built with --object-size 160, its
# scale as a user would get it) and 120 frames in clutter at 0.4-1.2 m,
# 0-60% occlusion, with depth frames from scm-synth's Kinect-like sensor
# model; and a second model from the same photos scaled by their depth
# frames (scm-build --depth). Prints success, the median and p95 translation error split along
# the viewing axis and across it (mm), the median rotation error and the
# p50 time per frame, per distance band, with the RGB-D/mono ratios.
#
# Errors are against the truth with a rigid alignment of the model's frame
# (scm-eval --rigid-align): a metric pose's error, the model's own scale
# error included. "mono, scale fitted" aligns with a similarity instead
# (the scale taken from the truth): the best a monocular pose could do.
#
#   scripts/bench_3d.sh [WORK_DIR]   (default: a temporary folder)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_3d: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
WORK="$(cd "$WORK" && pwd)"
SYNTH="$BUILD/tests/synth/scm-synth"
FRAMES="${SCM_BENCH_FRAMES:-120}"
export QT_QPA_PLATFORM=offscreen

if [ ! -f "$WORK/model.scm" ]; then
  "$SYNTH" turntable --out "$WORK/train" --views 36 --elevations 25,55 --masks --seed 1 \
    --depth >/dev/null 2>&1
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model.scm" --name box --force \
    --object-size 160 2> "$WORK/build.log" || { cat "$WORK/build.log" >&2; exit 1; }
fi
if [ ! -f "$WORK/model_depth.scm" ]; then
  # The same photos' depth frames give the second model its scale and its
  # fused surface.
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model_depth.scm" --name box --force \
    --workspace "$WORK/model_workspace" --depth "$WORK/train/depth" \
    --depth-scale "$(sed -nE 's/.*"depth_scale": ([0-9.eE+-]+).*/\1/p' "$WORK/train/depth/depth.json")" \
    2> "$WORK/build_depth.log" || { cat "$WORK/build_depth.log" >&2; exit 1; }
fi
BASELINE="${SCM_BENCH_BASELINE:-120}"
if [ ! -f "$WORK/frames/stereo.yaml" ] || ! grep -q "baseline $BASELINE$" "$WORK/frames/rig.txt" 2>/dev/null; then
  rm -rf "$WORK/frames"
  "$SYNTH" frames --out "$WORK/frames" --count "$FRAMES" --occlusions 0,0.2,0.4,0.6 \
    --min-distance 400 --max-distance 1200 --seed 31 --depth \
    --stereo-baseline "$BASELINE" --stereo-convergence 2 >/dev/null 2>&1
  echo "baseline $BASELINE" > "$WORK/frames/rig.txt"
fi
depth_scale=$(sed -nE 's/.*"depth_scale": ([0-9.eE+-]+).*/\1/p' "$WORK/frames/depth/depth.json")

detect() {  # NAME MODEL [scm-detect options]
  local name="$1" model="$2"; shift 2
  local camera=(--camera "$WORK/frames/camera.yaml")
  [[ " $* " == *" --stereo "* ]] && camera=()
  "$BUILD/detector/scm-detect" --model "$WORK/$model" "${camera[@]}" \
    --input "$WORK/frames" --jsonl "$WORK/$name.jsonl" "$@" 2> "$WORK/$name.log"
}
evaluate() {  # NAME MODEL CSV [scm-eval options]
  local name="$1" model="$2" csv="$3"; shift 3
  "$BUILD/eval/scm-eval" --truth "$WORK/frames/scene.json" --train-truth "$WORK/train/scene.json" \
    --model "$WORK/$model" --detections "$WORK/$name.jsonl" --per-frame "$WORK/$csv" "$@" \
    > "$WORK/${csv%.csv}.md"
}
detect mono model.scm
detect rgbd model.scm --depth "$WORK/frames/depth" --depth-scale "$depth_scale"
detect mono_dm model_depth.scm
detect rgbd_dm model_depth.scm --depth "$WORK/frames/depth" --depth-scale "$depth_scale"
detect rgbd_dm_sparse model_depth.scm --depth "$WORK/frames/depth" --depth-scale "$depth_scale" --depth-no-surface
detect stereo model.scm --stereo "$WORK/frames/stereo.yaml" --right "$WORK/frames/right"
detect stereo_dm model_depth.scm --stereo "$WORK/frames/stereo.yaml" --right "$WORK/frames/right"
evaluate mono model.scm mono.csv --rigid-align
evaluate mono model.scm mono_fitted.csv
evaluate rgbd model.scm rgbd.csv --rigid-align
evaluate mono_dm model_depth.scm mono_dm.csv --rigid-align
evaluate rgbd_dm model_depth.scm rgbd_dm.csv --rigid-align
evaluate rgbd_dm_sparse model_depth.scm rgbd_dm_sparse.csv --rigid-align
evaluate stereo model.scm stereo.csv --rigid-align
evaluate stereo_dm model_depth.scm stereo_dm.csv --rigid-align

# p50 of the per-frame totals (or of another timing, $2) of a JSON Lines file.
p50_ms() {
  sed -nE "s/.*\"${2:-total}\":([0-9.eE+-]+).*/\1/p" "$1" | sort -g |
    awk '{ v[NR] = $1 } END { if (NR) printf "%.1f", v[int((NR + 1) / 2)]; else print "n/a" }'
}

# "frames correct along_med along_p95 lateral_med lateral_p95 rot_med" of a
# per-frame CSV for frames at distances [lo, hi) mm (correct poses only).
stats() {
  awk -F, -v lo="$2" -v hi="$3" 'NR > 1 && $2 == 1 && $10 >= lo && $10 < hi {
      n++; if ($6 == 1) { c++; a[c] = $20; l[c] = $21; r[c] = $7 } }
    function q(v, k, f,   i, j, t) {
      for (i = 1; i <= k; i++) for (j = i + 1; j <= k; j++) if (v[j] < v[i]) { t = v[i]; v[i] = v[j]; v[j] = t }
      return k ? v[int((k - 1) * f + 1.5)] : 0 }
    END { printf "%d %d %.2f %.2f %.2f %.2f %.3f\n", n, c, q(a, c, 0.5), q(a, c, 0.95), q(l, c, 0.5), q(l, c, 0.95), q(r, c, 0.5) }' "$1"
}

{
  echo "| distance | mode | correct | along-axis median / p95 (mm) | lateral median / p95 (mm) | rotation median (deg) | along-axis median, mono / this |"
  echo "|---|---|---|---|---|---|---|"
  for band in "400 600" "600 900" "900 1200" "400 1200"; do
    read -r lo hi <<<"$band"
    read -r n_m c_m a_m a95_m l_m l95_m r_m <<<"$(stats "$WORK/mono.csv" "$lo" "$hi")"
    for mode in mono mono_fitted rgbd stereo mono_dm rgbd_dm rgbd_dm_sparse stereo_dm; do
      read -r n c a a95 l l95 r <<<"$(stats "$WORK/$mode.csv" "$lo" "$hi")"
      case "$mode" in
        mono) label="mono" ;; mono_fitted) label="mono, scale fitted" ;; rgbd) label="RGB-D" ;;
        stereo) label="stereo" ;; stereo_dm) label="stereo, model scaled by depth" ;;
        mono_dm) label="mono, model scaled by depth" ;; rgbd_dm) label="RGB-D (ICP on its fused surface), model scaled by depth" ;;
        rgbd_dm_sparse) label="RGB-D (inliers' depths, --depth-no-surface), model scaled by depth" ;;
      esac
      ratio=$(awk -v m="$a_m" -v x="$a" 'BEGIN { printf (x > 0 ? "%.1f" : "-"), m / x }')
      echo "| $((lo / 100))-$((hi / 100)) dm | $label | $c/$n | $a / $a95 | $l / $l95 | $r | $ratio |"
    done
  done
  echo
  echo "p50 ms per frame (640x480, detector total): mono $(p50_ms "$WORK/mono.jsonl"), RGB-D $(p50_ms "$WORK/rgbd.jsonl") (depth stage included), stereo $(p50_ms "$WORK/stereo.jsonl") (the right frame's features and the refinement included, $(p50_ms "$WORK/stereo.jsonl" stereo) ms; its decoding not)."
  refined=$(grep -o '"refined":true' "$WORK/stereo.jsonl" | wc -l)
  kept=$(grep -o '"refined":false' "$WORK/stereo.jsonl" | wc -l)
  echo "Stereo: $refined poses refined by the right frame, $kept left monocular (too few triangulated inliers); baseline $BASELINE mm."
  echo "Models: --object-size 160 ($(sed -nE 's/.*units mm from (.*)$/\1/p' "$WORK/build.log")); scaled by depth: $(grep -m1 'depth:' "$WORK/build_depth.log" | sed 's/^scm-build: //'); $(grep -m1 'surface:' "$WORK/build_depth.log" | sed 's/^scm-build: //')."
  echo "p50 ms per frame, RGB-D with the model scaled by depth: ICP $(p50_ms "$WORK/rgbd_dm.jsonl"), inliers' depths $(p50_ms "$WORK/rgbd_dm_sparse.jsonl")."
  echo "Work folder: $WORK"
} | tee "$WORK/bench_3d.md"

# Real pairs: no stereo rig's frames ship with Debian or in ../shared/data,
# but dtu_scan37's calibrated views are real photos of one scene with known
# relative poses. A metric model from the even views (--known-distance
# between two of its cameras); each odd view is the left frame, its nearest
# other odd view (11-16 degrees, 119-155 mm away) the right, the rig their
# relative pose from cams.txt. Mono and stereo on the same odd views.
DATA="${SCM_DATA_DIR:-../shared/data}"
REAL="$BUILD/tests/scm-real-frames"
src="$DATA/dtu_scan37"
if [ -d "$src/images" ] && [ -f "$src/cams.txt" ]; then
  r="$WORK/dtu"
  if [ ! -f "$r/model.scm" ]; then
    rm -rf "$r"; mkdir -p "$r"
    "$REAL" resize --input "$src/images" --out "$r/train" --size 800x600 --cams "$src/cams.txt" --every 2 >/dev/null 2>&1
    mkdir -p "$r/train/masks"
    for img in "$r/train"/*.jpg; do
      b=$(basename "$img"); [ -f "$src/masks/$b.png" ] && ln -sf "$(realpath "$src/masks/$b.png")" "$r/train/masks/$b.png"
    done
    mv "$r/train/camera.yaml" "$r/camera.yaml"
    # The distance between the first two training cameras' centres (-R^T t).
    known=$(awk 'BEGIN { n = 0 } !/^#/ && ($1 == "000000.jpg" || $1 == "000002.jpg") {
        for (j = 0; j < 3; j++) { c[n, j] = 0; for (i = 0; i < 3; i++) c[n, j] -= $(6 + 3 * i + j) * $(15 + i) }
        n++ }
      END { printf "%.6f", sqrt((c[0,0]-c[1,0])^2 + (c[0,1]-c[1,1])^2 + (c[0,2]-c[1,2])^2) }' "$src/cams.txt")
    "$BUILD/builder/scm-build" --images "$r/train" --masks "$r/train/masks" --camera "$r/camera.yaml" \
      --out "$r/model.scm" --force --known-distance 000000.jpg 000002.jpg "$known" 2> "$r/build.log" ||
      { echo "bench_3d: building dtu_scan37 failed (see $r/build.log)" >&2; exit 1; }
    "$REAL" resize --input "$src/images" --out "$r/odd" --size 800x600 --cams "$src/cams.txt" --every 2 --offset 1 >/dev/null 2>&1
    # Each odd view's nearest other odd view, and the pair's rig (R, T in
    # mm: x_right = R x_left + T), in the calibration format scm-detect reads.
    awk -v dir="$r" '!/^#/ { split($1, a, "."); k = a[1] + 0; if (k % 2 == 1) {
          n++; name[n] = $1; for (i = 0; i < 9; i++) R[n, i] = $(6 + i); for (i = 0; i < 3; i++) T[n, i] = $(15 + i)
          for (j = 0; j < 3; j++) { C[n, j] = 0; for (i = 0; i < 3; i++) C[n, j] -= R[n, 3 * i + j] * T[n, i] } } }
      END { for (l = 1; l <= n; l++) { best = 0; bd = 1e30
          for (m = 1; m <= n; m++) if (m != l) { d = (C[l,0]-C[m,0])^2 + (C[l,1]-C[m,1])^2 + (C[l,2]-C[m,2])^2; if (d < bd) { bd = d; best = m } }
          # R_rl = R_r R_l^T, T_rl = t_r - R_rl t_l.
          for (i = 0; i < 3; i++) for (j = 0; j < 3; j++) { q[i, j] = 0; for (k = 0; k < 3; k++) q[i, j] += R[best, 3 * i + k] * R[l, 3 * j + k] }
          for (i = 0; i < 3; i++) { t[i] = T[best, i]; for (k = 0; k < 3; k++) t[i] -= q[i, k] * T[l, k] }
          print name[l], name[best] > (dir "/pairs.txt")
          f = dir "/rig_" name[l] ".txt"
          printf "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ %.12g, %.12g, %.12g, %.12g, %.12g, %.12g, %.12g, %.12g, %.12g ]\n", q[0,0], q[0,1], q[0,2], q[1,0], q[1,1], q[1,2], q[2,0], q[2,1], q[2,2] > f
          printf "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ %.12g, %.12g, %.12g ]\n", t[0], t[1], t[2] > f
          close(f) } }' "$src/cams.txt"
  fi
  rm -f "$r/stereo.jsonl"
  while read -r left right; do
    p="$r/pair_${left%.*}"
    mkdir -p "$p/left" "$p/right"
    ln -sf "$r/odd/$left" "$p/left/$left"
    ln -sf "$r/odd/$right" "$p/right/$left"
    # Both cameras have the odd views' calibration (800x600).
    { echo "%YAML:1.0"; echo "---"; grep -E "image_(width|height)" "$r/odd/camera.yaml"
      for m in M1 M2; do sed -n '/camera_matrix/,/distortion_coefficients/p' "$r/odd/camera.yaml" | sed '$d' | sed "s/camera_matrix/$m/"; done
      cat "$r/rig_$left.txt"; } > "$p/stereo.yaml"
    "$BUILD/detector/scm-detect" --model "$r/model.scm" --stereo "$p/stereo.yaml" --right "$p/right" \
      --input "$p/left" --jsonl "$p/stereo.jsonl" 2> "$p/stereo.log" || cat "$p/stereo.log" >&2
    cat "$p/stereo.jsonl" >> "$r/stereo.jsonl"
  done < "$r/pairs.txt"
  "$BUILD/detector/scm-detect" --model "$r/model.scm" --camera "$r/odd/camera.yaml" --input "$r/odd" \
    --jsonl "$r/mono.jsonl" 2> "$r/mono.log"
  for mode in mono stereo; do
    "$BUILD/eval/scm-eval" --truth "$src/cams.txt" --train-truth "$src/cams.txt" --model "$r/model.scm" \
      --detections "$r/$mode.jsonl" --per-frame "$r/$mode.csv" --rigid-align > "$r/$mode.md"
  done
  {
    echo
    echo "Real pairs (dtu_scan37, 800x600: the odd views, each with its nearest other odd view as the right frame; metric model from the even views by --known-distance; errors against cams.txt, rigid alignment):"
    echo
    echo "| mode | correct | along-axis median / p95 (mm) | lateral median / p95 (mm) | rotation median (deg) | along-axis median, mono / this |"
    echo "|---|---|---|---|---|---|"
    read -r n_m c_m a_m _ <<<"$(stats "$r/mono.csv" 0 1e9)"
    for mode in mono stereo; do
      read -r n c a a95 l l95 rot <<<"$(stats "$r/$mode.csv" 0 1e9)"
      ratio=$(awk -v m="$a_m" -v x="$a" 'BEGIN { printf (x > 0 ? "%.1f" : "-"), m / x }')
      echo "| $mode | $c/$n | $a / $a95 | $l / $l95 | $rot | $ratio |"
    done
    echo
    echo "Stereo: $(grep -o '"refined":true' "$r/stereo.jsonl" | wc -l) poses refined by the right frame, $(grep -o '"refined":false' "$r/stereo.jsonl" | wc -l) left monocular; p50 ms per frame mono $(p50_ms "$r/mono.jsonl"), the stereo stage $(p50_ms "$r/stereo.jsonl" stereo) (each pair is its own scm-detect run, with its own rig: a cold start, so its totals are not comparable)."
  } | tee -a "$WORK/bench_3d.md"
fi
