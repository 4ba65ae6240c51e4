#!/usr/bin/env bash
# The main job on the embedded default: prints a ChArUco board (scm-board),
# renders a synthetic turntable set with that board under the object (36
# steps at two elevations) and 50 test frames (plus 10 object-free ones) with
# exact ground truth, builds a model in millimetres (scm-build --board),
# detects the object in the frames (scm-detect) and prints pose errors and
# detection rates per occlusion level (scm-eval): once after aligning the
# model to the truth through its training cameras, once in the model's own
# frame and millimetres.
#
#   scripts/demo.sh [OUTPUT_DIR]     (default: demo_out/)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-demo_out}"
# The demo test runs it from an existing build: SCM_SKIP_SETUP=1.
[ "${SCM_SKIP_SETUP:-0}" = "1" ] || scripts/setup.sh
BUILD="${SCM_BUILD_DIR:-build}"
SYNTH="$BUILD/tests/synth/scm-synth"

echo
echo "== 1/4 render: turntable training set (36 steps at 2 elevations, textured room, board) =="
mkdir -p "$OUT"
"$BUILD/common/scm-board" --out "$OUT/board.png" --force
"$SYNTH" turntable --out "$OUT/turntable" --views 36 --elevations 25,55 --seed 1 --masks \
  --board "$OUT/board.yaml"
echo
echo "== 2/4 render: 50 test frames (clutter, distractors, occluders) + 10 negatives =="
"$SYNTH" frames --out "$OUT/frames" --count 50 --negatives 10 \
  --occlusions 0,0.2,0.4,0.6 --seed 2

echo
echo "== 3/4 build a model (scm-build) =="
if [ -x "$BUILD/builder/scm-build" ]; then
  "$BUILD/builder/scm-build" --images "$OUT/turntable" --masks "$OUT/turntable/masks" \
    --camera "$OUT/turntable/camera.yaml" --out "$OUT/model.scm" --workspace "$OUT/workspace" \
    --board "$OUT/board.yaml" --ply "$OUT/model.ply" --force
  "$BUILD/common/scm-info" "$OUT/model.scm" > "$OUT/model_info.txt"
  head -n 9 "$OUT/model_info.txt"
fi

echo
echo "== 4/4 detect (scm-detect) and score (scm-eval) =="
if [ -x "$BUILD/detector/scm-detect" ] && [ -f "$OUT/model.scm" ]; then
  "$BUILD/detector/scm-detect" --model "$OUT/model.scm" --camera "$OUT/frames/camera.yaml" \
    --input "$OUT/frames" --jsonl "$OUT/detections.jsonl"
  echo
  echo "-- aligned to the truth through the model's training cameras:"
  "$BUILD/eval/scm-eval" --truth "$OUT/frames/scene.json" --train-truth "$OUT/turntable/scene.json" \
    --model "$OUT/model.scm" --detections "$OUT/detections.jsonl"
  echo
  echo "-- in the model's own frame and millimetres (the board's; no alignment):"
  "$BUILD/eval/scm-eval" --truth "$OUT/frames/scene.json" --no-align \
    --model "$OUT/model.scm" --detections "$OUT/detections.jsonl"
fi
echo
echo "demo: outputs in $OUT/ (images, scene.json ground truth, camera.yaml, model.scm, detections.jsonl)"
