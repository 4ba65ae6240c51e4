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

if [ ! -f "$WORK/model_depth.scm" ]; then
  "$SYNTH" turntable --out "$WORK/train" --views 36 --elevations 25,55 --masks --seed 1 \
    --depth >/dev/null 2>&1
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model.scm" --name box --force \
    --object-size 160 2> "$WORK/build.log" || { cat "$WORK/build.log" >&2; exit 1; }
  # The same photos' depth frames give the second model its scale.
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
detect stereo model.scm --stereo "$WORK/frames/stereo.yaml" --right "$WORK/frames/right"
detect stereo_dm model_depth.scm --stereo "$WORK/frames/stereo.yaml" --right "$WORK/frames/right"
evaluate mono model.scm mono.csv --rigid-align
evaluate mono model.scm mono_fitted.csv
evaluate rgbd model.scm rgbd.csv --rigid-align
evaluate mono_dm model_depth.scm mono_dm.csv --rigid-align
evaluate rgbd_dm model_depth.scm rgbd_dm.csv --rigid-align
evaluate stereo model.scm stereo.csv --rigid-align
evaluate stereo_dm model_depth.scm stereo_dm.csv --rigid-align

# p50 of the per-frame totals of a JSON Lines file.
p50_ms() {
  sed -nE 's/.*"total":([0-9.eE+-]+).*/\1/p' "$1" | sort -g |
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
    for mode in mono mono_fitted rgbd stereo mono_dm rgbd_dm stereo_dm; do
      read -r n c a a95 l l95 r <<<"$(stats "$WORK/$mode.csv" "$lo" "$hi")"
      case "$mode" in
        mono) label="mono" ;; mono_fitted) label="mono, scale fitted" ;; rgbd) label="RGB-D" ;;
        stereo) label="stereo" ;; stereo_dm) label="stereo, model scaled by depth" ;;
        mono_dm) label="mono, model scaled by depth" ;; rgbd_dm) label="RGB-D, model scaled by depth" ;;
      esac
      ratio=$(awk -v m="$a_m" -v x="$a" 'BEGIN { printf (x > 0 ? "%.1f" : "-"), m / x }')
      echo "| $((lo / 100))-$((hi / 100)) dm | $label | $c/$n | $a / $a95 | $l / $l95 | $r | $ratio |"
    done
  done
  echo
  echo "p50 ms per frame (640x480, detector total): mono $(p50_ms "$WORK/mono.jsonl"), RGB-D $(p50_ms "$WORK/rgbd.jsonl") (depth stage included), stereo $(p50_ms "$WORK/stereo.jsonl") (the right frame's features and the refinement included; its decoding not)."
  refined=$(grep -o '"refined":true' "$WORK/stereo.jsonl" | wc -l)
  kept=$(grep -o '"refined":false' "$WORK/stereo.jsonl" | wc -l)
  echo "Stereo: $refined poses refined by the right frame, $kept left monocular (too few triangulated inliers); baseline $BASELINE mm."
  echo "Models: --object-size 160 ($(sed -nE 's/.*units mm from (.*)$/\1/p' "$WORK/build.log")); scaled by depth: $(grep -m1 'depth:' "$WORK/build_depth.log" | sed 's/^scm-build: //')."
  echo "Work folder: $WORK"
} | tee "$WORK/bench_3d.md"
