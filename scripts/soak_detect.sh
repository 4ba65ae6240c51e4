#!/usr/bin/env bash
# Detector soak (docs/RELIABILITY.md): renders a training set and test
# frames, builds a model, then runs scm-detect over N frames (default 2000)
# mixed with corrupt, truncated, empty, zero-width, 16-bit, alpha, gray,
# mislabelled and huge (8000x6000) files, and over a video cut mid-file.
# Checks: no crash (exit 0), exactly one JSON line per frame file, every bad
# file reported as an error line and every good one not, and resident
# memory growth from frame 100 to the end below 5%. Prints a table.
#   scripts/soak_detect.sh [N] [HUGE_FRAMES] [WORK_DIR]   (without WORK_DIR a
#   temporary folder, removed at the end)
set -euo pipefail
cd "$(dirname "$0")/.."
N="${1:-2000}"
HUGE="${2:-2}"
if [ -n "${3:-}" ]; then
  WORK="$3"   # kept, and its model reused by the next run
else
  WORK="$(mktemp -d)"
  trap 'rm -rf "$WORK"' EXIT
fi
BUILD="${SCM_BUILD_DIR:-build}"
if ! [ "$N" -ge 200 ] 2>/dev/null; then
  echo "soak: N must be at least 200 (memory growth is measured from frame 100)" >&2
  exit 2
fi
[ "${SCM_SKIP_SETUP:-0}" = "1" ] || scripts/setup.sh
mkdir -p "$WORK"
echo "soak: work folder $WORK" >&2

if [ ! -f "$WORK/model.scm" ]; then
  "$BUILD/tests/synth/scm-synth" turntable --out "$WORK/train" --views 36 \
    --elevations 30 --seed 11 --masks > "$WORK/synth.log"
  "$BUILD/builder/scm-build" --images "$WORK/train" --masks "$WORK/train/masks" \
    --camera "$WORK/train/camera.yaml" --out "$WORK/model.scm" \
    --workspace "$WORK/ws" > "$WORK/build.log" 2>&1
fi
rm -rf "$WORK/rendered" "$WORK/soak"
"$BUILD/tests/synth/scm-synth" frames --out "$WORK/rendered" --count 90 \
  --negatives 10 --occlusions 0,0.3 --seed 12 > "$WORK/frames.log"
"$BUILD/tests/scm-soak-frames" --from "$WORK/rendered" --out "$WORK/soak" \
  --count "$N" --huge "$HUGE"

fail=0
start=$(date +%s)
set +e
/usr/bin/time -f "%M" -o "$WORK/peak_kb" "$BUILD/detector/scm-detect" \
  --model "$WORK/model.scm" --camera "$WORK/rendered/camera.yaml" \
  --input "$WORK/soak/frames" --jsonl "$WORK/soak.jsonl" --log-memory \
  2> "$WORK/detect.log"
rc=$?
set -e
seconds=$(( $(date +%s) - start ))
[ "$rc" -eq 0 ] || { echo "soak: FAIL: scm-detect exited $rc"; tail -5 "$WORK/detect.log"; fail=1; }

# One line per file, in order; errors exactly on the bad files.
check=$(awk -v n="$N" '
  FNR == NR { kind[$1] = $2; order[FNR] = $1; next }
  {
    lines++
    name = $0; sub(/.*"frame":"/, "", name); sub(/".*/, "", name)
    sub(/.*\//, "", name)
    if (name != order[lines]) out_of_order++
    is_error = ($0 ~ /"error":/)
    # Unreadable files must be error lines; unusual but valid images
    # (16-bit, alpha, gray, huge) must be processed like any frame.
    k = kind[name]
    bad = (k == "random_bytes" || k == "truncated_png" || k == "empty_file" ||
           k == "zero_width_png" || k == "text_as_jpeg")
    if (bad && !is_error) missed++
    if (!bad && is_error) { wrong++; if (!first_wrong) first_wrong = $0 }
    if (!bad && k != "good" && !is_error) unusual_ok++
    if (!bad && k != "good") unusual++
    if (kind[name] == "good" && $0 ~ /"model":/) found++
    if (kind[name] == "good") good++
    if (kind[name] == "huge_8000x6000" && !is_error) huge_ok++
    rss = $0; sub(/.*"rss_mb":/, "", rss); sub(/[,}].*/, "", rss)
    if (lines == 100) rss100 = rss
    if (rss + 0 > peak) peak = rss + 0
    last = rss
  }
  END {
    growth = rss100 > 0 ? 100 * (last - rss100) / rss100 : 999
    printf "%d %d %d %d %d %d %d %d %d %.1f %.1f %.1f %.2f\n", lines,
      out_of_order, missed, wrong, found, good, huge_ok, unusual_ok, unusual,
      rss100, last, peak, growth
    if (first_wrong) print first_wrong > "/dev/stderr"
  }' "$WORK/soak/manifest.txt" "$WORK/soak.jsonl")
read -r lines disorder missed wrong found good huge_ok unusual_ok unusual rss100 rsslast rsspeak growth <<<"$check"
[ "$lines" -eq "$N" ] || { echo "soak: FAIL: $lines JSON lines for $N frames"; fail=1; }
[ "$disorder" -eq 0 ] || { echo "soak: FAIL: $disorder lines out of order"; fail=1; }
[ "$missed" -eq 0 ] || { echo "soak: FAIL: $missed unreadable files not reported as errors"; fail=1; }
[ "$wrong" -eq 0 ] || { echo "soak: FAIL: $wrong readable frames reported as errors"; fail=1; }
awk -v g="$growth" 'BEGIN { exit !(g < 5) }' ||
  { echo "soak: FAIL: resident memory grew ${growth}% from frame 100 to the end"; fail=1; }

# The cut video: frames up to the cut, then a clean end.
set +e
"$BUILD/detector/scm-detect" --model "$WORK/model.scm" \
  --camera "$WORK/rendered/camera.yaml" --input "$WORK/soak/cut.avi" \
  --jsonl "$WORK/video.jsonl" 2> "$WORK/video.log"
vrc=$?
set -e
vlines=$(wc -l < "$WORK/video.jsonl")
[ "$vrc" -eq 0 ] || { echo "soak: FAIL: scm-detect on the cut video exited $vrc"; fail=1; }
[ "$vlines" -ge 1 ] || { echo "soak: FAIL: no frame read from the cut video"; fail=1; }
vnote=$(grep -o "ended after .*" "$WORK/video.log" || true)
[ -n "$vnote" ] || { echo "soak: FAIL: no warning that the video was cut"; fail=1; }

# Results that cannot be written (a full disk: /dev/full) stop the run with
# a message instead of being lost silently.
set +e
"$BUILD/detector/scm-detect" --model "$WORK/model.scm" \
  --camera "$WORK/rendered/camera.yaml" --input "$WORK/rendered" \
  --max-frames 3 --jsonl /dev/full 2> "$WORK/full.log"
frc=$?
set -e
fullmsg=$(grep -o "write failed.*" "$WORK/full.log" || true)
[ "$frc" -eq 1 ] && [ -n "$fullmsg" ] ||
  { echo "soak: FAIL: --jsonl /dev/full exited $frc: $(tail -1 "$WORK/full.log")"; fail=1; }

echo
echo "| check | result |"
echo "|---|---|"
echo "| frame files | $N ($HUGE of 8000x6000, $(grep -vc ' good$' "$WORK/soak/manifest.txt") unusual or unreadable) |"
echo "| scm-detect exit | $rc |"
echo "| JSON lines | $lines (out of order: $disorder) |"
echo "| unreadable files reported as errors | all but $missed |"
echo "| readable frames reported as errors | $wrong |"
echo "| 16-bit, alpha, gray and huge frames processed | $unusual_ok of $unusual |"
echo "| good frames with a detection | $found of $good |"
echo "| resident memory at frame 100 / end / peak | $rss100 / $rsslast / $rsspeak MiB |"
echo "| growth from frame 100 to the end | $growth% (limit 5%) |"
echo "| time | $seconds s ($(awk -v n="$N" -v s="$seconds" 'BEGIN { printf "%.1f", (s > 0 ? n / s : 0) }') frames/s) |"
echo "| cut video (60 frames, cut at 55% of its bytes) | exit $vrc, $vlines frames read, warning: $vnote |"
echo "| --jsonl /dev/full (disk full) | exit $frc, $fullmsg |"
exit $fail
