#!/usr/bin/env bash
# Detector benchmark: per-stage p50/p95 latency, fps, peak memory and
# success of scm-detect on synthetic test frames at 640x480 and 1024x768,
# side by side in the same run with the baseline pipeline of the kind
# OpenCV's pose tutorial uses (scm-orb-baseline: ORB + brute-force Hamming +
# solvePnPRansac, its model triangulated from the same training photos and
# masks).
# Both are scored by scm-eval (correct = within 5 degrees and 5% of the
# distance). The 'sequence' set is a turntable video (90 frames, 4 degrees
# apart) run with full detection, with --track (optical flow, SIFT every 10
# frames), with --track --track-refresh 1 (SIFT near the previous pose every
# frame), and with the baseline.
#   scripts/bench_detect.sh [WORK_DIR]
# 'real': frames from ../shared/data (SCM_DATA_DIR) at their native and other
# sizes, the default settings against the finest octave on every frame and
# OpenCV's SIFT extraction alone.
# SCM_BENCH_SETS="640x480 sequence" runs only those sets (default: all five).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_detect: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="${1:-$(mktemp -d)}"
mkdir -p "$WORK"
SYNTH="$BUILD/tests/synth/scm-synth"
ORB="$BUILD/tests/baseline/scm-orb-baseline"
[ -f "$WORK/model.scm" ] || {
  "$SYNTH" turntable --out "$WORK/train" --views 36 --elevations 25,55 --masks >/dev/null 2>&1
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model.scm" --force 2> "$WORK/build.log"
}
[ -f "$WORK/orb.yml.gz" ] || "$ORB" build --model "$WORK/model.scm" --images "$WORK/train" \
  --masks "$WORK/train/masks" --out "$WORK/orb.yml.gz" 2> "$WORK/orb_build.log"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "frames: 40 with the object (0/20/40/60% occluded, clutter, distractors) + 10 without, per size;"
echo "        'clean': 20 frames, 640x480, plain background, no occluders or distractors, 350-450 mm"
echo "        'sequence': 90 turntable frames 4 degrees apart, 640x480, textured room (tracking target >= 30 fps)"
echo "targets (detector issue): >= 15 fps at 640x480, >= 6 fps at 1024x768, < 300 MB"
echo

# stats JSONL -> "n p50 p95 fe ma po" from the per-frame timings.
stats() {
  awk '
    function grab(key,   m) { if (match($0, "\"" key "\":[0-9.e+-]+")) { m = substr($0, RSTART, RLENGTH); sub(/.*:/, "", m); return m } return "0" }
    { t = grab("total"); n++; tot[n] = t; fe[n] = grab("features"); ma[n] = grab("match"); po[n] = grab("pose") }
    function pct(a, p,   i, j, k, tmp, b) { for (i = 1; i <= n; i++) b[i] = a[i] + 0
      for (i = 2; i <= n; i++) { tmp = b[i]; for (j = i - 1; j >= 1 && b[j] > tmp; j--) b[j + 1] = b[j]; b[j + 1] = tmp }
      k = int(p * (n - 1)) + 1; return b[k] }
    END { printf "%d %.1f %.1f %.1f %.1f %.1f", n, pct(tot, 0.5), pct(tot, 0.95), pct(fe, 0.5), pct(ma, 0.5), pct(po, 0.5) }' "$1"
}
# scm-eval -> "correct frames false_detections"
score() {
  "$BUILD/eval/scm-eval" --truth "$1/scene.json" --train-truth "$WORK/train/scene.json" \
    --model "$WORK/model.scm" --detections "$2" > "$2.eval.md"
  local row fp
  row=$(grep '^| all' "$2.eval.md")
  fp=$(sed -nE 's/.*false detections: ([0-9]+).*/\1/p' "$2.eval.md")
  awk -F'|' -v fp="$fp" '{ gsub(/ /, ""); print $5, $3, fp }' <<<"$row"
}

echo "| size      | pipeline             | fps  | p50 ms | p95 ms | p50 features | p50 match | p50 pose | peak MB | correct | false det. |"
echo "|-----------|----------------------|------|--------|--------|--------------|-----------|----------|---------|---------|------------|"
declare -A P50 CORRECT
SETS="${SCM_BENCH_SETS:-640x480 1024x768 clean sequence real}"
for size in ${SETS/real/}; do
  d="$WORK/frames_$size"
  pipelines="siftcloud orb-baseline"
  if [ "$size" = sequence ]; then
    pipelines="siftcloud siftcloud-track siftcloud-track-sift orb-baseline"
    [ -d "$d" ] || "$SYNTH" turntable --out "$d" --views 90 --elevations 40 --seed 7 >/dev/null 2>&1
  elif [ "$size" = clean ]; then
    [ -d "$d" ] || "$SYNTH" frames --out "$d" --count 20 --no-clutter --max-distractors 0 \
      --min-distance 350 --max-distance 450 --min-elevation 20 --max-elevation 50 --seed 4 >/dev/null 2>&1
  else
    w=${size%x*} h=${size#*x}
    focal=$(awk -v w="$w" 'BEGIN { print 600 * w / 640 }')
    [ -d "$d" ] || "$SYNTH" frames --out "$d" --count 40 --negatives 10 --occlusions 0,0.2,0.4,0.6 \
      --width "$w" --height "$h" --focal "$focal" --seed 11 >/dev/null 2>&1
  fi
  for pipeline in $pipelines; do
    out="$WORK/det_${pipeline}_$size.jsonl"
    if [ "$pipeline" != orb-baseline ]; then
      track=""
      [ "$pipeline" = siftcloud-track ] && track="--track"
      [ "$pipeline" = siftcloud-track-sift ] && track="--track --track-refresh 1"
      /usr/bin/time -v "$BUILD/detector/scm-detect" --model "$WORK/model.scm" $track \
        --camera "$d/camera.yaml" --input "$d" --jsonl "$out" 2> "$WORK/time_${pipeline}_$size.txt"
    else
      /usr/bin/time -v "$ORB" detect --orb "$WORK/orb.yml.gz" --camera "$d/camera.yaml" \
        --input "$d" --jsonl "$out" 2> "$WORK/time_${pipeline}_$size.txt"
    fi
    peak_kb=$(sed -nE 's/.*Maximum resident set size \(kbytes\): ([0-9]+).*/\1/p' "$WORK/time_${pipeline}_$size.txt")
    read -r n p50 p95 fe ma po <<<"$(stats "$out")"
    fps=$(awk -v n="$n" -v f="$out" 'BEGIN { s = 0; while ((getline l < f) > 0) if (match(l, /"total":[0-9.e+-]+/)) { m = substr(l, RSTART + 8, RLENGTH - 8); s += m } print (s > 0 ? n / (s / 1000) : 0) }')
    read -r correct frames fp <<<"$(score "$d" "$out")"
    P50[$pipeline,$size]=$p50
    CORRECT[$pipeline,$size]=$correct
    printf '| %-9s | %-20s | %4.1f | %6.1f | %6.1f | %12.1f | %9.1f | %8.1f | %7.0f | %4d/%-2d | %10d |\n' \
      "$size" "$pipeline" "$fps" "$p50" "$p95" "$fe" "$ma" "$po" "$((peak_kb / 1024))" "$correct" "$frames" "$fp"
  done
done
echo
echo "| size      | p50 time ratio (siftcloud / ORB) | correct (siftcloud vs ORB) |"
echo "|-----------|----------------------------------|----------------------------|"
for size in ${SETS/real/}; do
  ratio=$(awk -v a="${P50[siftcloud,$size]}" -v b="${P50[orb-baseline,$size]}" 'BEGIN { printf "%.2f", (b > 0 ? a / b : 0) }')
  printf '| %-9s | %32s | %26s |\n' "$size" "$ratio" "${CORRECT[siftcloud,$size]} vs ${CORRECT[orb-baseline,$size]}"
done
if [[ " $SETS " == *" sequence "* ]]; then
  for t in siftcloud-track siftcloud-track-sift; do
    ratio=$(awk -v a="${P50[$t,sequence]}" -v b="${P50[orb-baseline,sequence]}" 'BEGIN { printf "%.2f", (b > 0 ? a / b : 0) }')
    printf '| %-9s | %32s | %26s |\n' "seq ${t#siftcloud-}" "$ratio" "${CORRECT[$t,sequence]} vs ${CORRECT[orb-baseline,sequence]}"
  done
fi

# Real frames (../shared/data): each model from a dataset's even views at
# their native size, its odd views at several sizes, and every view in
# order as a sequence; the default settings against --no-coarse-first
# (every frame from the finest octave, the behaviour before coarse-first
# search) and OpenCV's SIFT extraction alone on the same frames.
DATA="${SCM_DATA_DIR:-../shared/data}"
REAL="$BUILD/tests/scm-real-frames"
if [[ " $SETS " == *" real "* ]] && [ -d "$DATA/squirrel_turntable" ] && [ -d "$DATA/dtu_scan37" ]; then
  echo
  echo "Real frames: model from the even views at native size; odd views (or every view in order, 'seq') at each size."
  echo "p50/p95 of the detector's own per-frame total (decoding excluded); 'finest' = --no-coarse-first;"
  echo "OpenCV = cv::SIFT detectAndCompute alone (default parameters) on the same frames; ratio = default p50 / OpenCV p50."
  echo
  echo "| frames | mode | default p50 / p95 ms | fps | finest p50 ms | default / finest | OpenCV SIFT p50 ms | ratio to OpenCV | correct default | correct finest | wrong default | wrong finest |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
  for ds in squirrel_turntable dtu_scan37; do
    src="$DATA/$ds"
    r="$WORK/real_$ds"
    native=$(file -L "$src/images/$(ls "$src/images" | sort | head -1)" | grep -oE '[0-9]+ ?x ?[0-9]+' | tail -1 | tr -d ' ')
    if [ ! -f "$r/model.scm" ]; then
      "$REAL" resize --input "$src/images" --out "$r/train" --size "$native" --cams "$src/cams.txt" --every 2 >/dev/null 2>&1
      masks=()
      if [ -d "$src/masks" ]; then
        mkdir -p "$r/train/masks"
        for img in "$r/train"/*.*; do
          b=$(basename "$img"); [ -f "$src/masks/$b.png" ] && ln -sf "$(realpath "$src/masks/$b.png")" "$r/train/masks/$b.png"
        done
        masks=(--masks "$r/train/masks")
      fi
      mv "$r/train/camera.yaml" "$r/camera.yaml"
      "$BUILD/builder/scm-build" --images "$r/train" "${masks[@]}" --camera "$r/camera.yaml" \
        --out "$r/model.scm" --force 2> "$r/build.log" || { echo "bench_detect: building $ds failed (see $r/build.log)" >&2; continue; }
    fi
    if [ "$ds" = squirrel_turntable ]; then sizes="640x480 1024x768 1280x960 seq640x480"; else sizes="800x600 seq800x600"; fi
    for size in $sizes; do
      d="$r/frames_$size"
      track=() offset=(--every 2 --offset 1) mode="full"
      if [[ "$size" == seq* ]]; then track=(--track) offset=() mode="--track"; fi
      [ -d "$d" ] || "$REAL" resize --input "$src/images" --out "$d" --size "${size#seq}" --cams "$src/cams.txt" "${offset[@]}" >/dev/null 2>&1
      declare -A RP50 RP95 RC RW
      for setting in default finest; do
        extra=()
        [ "$setting" = finest ] && extra=(--no-coarse-first)
        out="$r/det_${size}_$setting.jsonl"
        "$BUILD/detector/scm-detect" --model "$r/model.scm" --camera "$d/camera.yaml" --input "$d" \
          --jsonl "$out" "${track[@]}" "${extra[@]}" 2> "$r/det_${size}_$setting.log"
        read -r _ p50 p95 _ _ _ <<<"$(stats "$out")"
        "$BUILD/eval/scm-eval" --truth "$src/cams.txt" --train-truth "$src/cams.txt" --model "$r/model.scm" \
          --detections "$out" > "$out.eval.md"
        RP50[$setting]=$p50 RP95[$setting]=$p95
        RC[$setting]=$(grep -m1 '^| all' "$out.eval.md" | awk -F'|' '{ gsub(/ /, ""); print $5 "/" $3 }')
        RW[$setting]=$(grep -m1 '^| all' "$out.eval.md" | awk -F'|' '{ gsub(/ /, ""); print $9 }')
      done
      read -r _ cv50 _ <<<"$("$REAL" opencv-sift --input "$d")"
      awk -v ds="${ds%%_*} ${size#seq}" -v m="$mode" -v a="${RP50[default]}" -v a95="${RP95[default]}" -v f="${RP50[finest]}" -v cv="$cv50" \
        -v c1="${RC[default]}" -v c2="${RC[finest]}" -v w1="${RW[default]}" -v w2="${RW[finest]}" 'BEGIN {
        printf "| %s | %s | %.1f / %.1f | %.1f | %.1f | %.2f | %.1f | %.2f | %s | %s | %s | %s |\n",
          ds, m, a, a95, (a > 0 ? 1000 / a : 0), f, (f > 0 ? a / f : 0), cv, (cv > 0 ? a / cv : 0), c1, c2, w1, w2 }'
    done
  done
  echo
  echo "targets (issue on real-frame speed): >= 40 fps at 640x480, >= 20 fps at 1024x768, >= 12 fps at 1280x960,"
  echo "ratio to OpenCV SIFT alone <= 0.3, tracking >= 100 fps at 640x480; success and wrong poses no worse than finest"
fi
echo
echo "fps = frames / sum of per-frame processing time (decoding excluded); work folder: $WORK"
