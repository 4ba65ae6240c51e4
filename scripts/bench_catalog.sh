#!/usr/bin/env bash
# Catalog benchmark: one detector over catalogs of 1, 10, 30 and 100
# rendered objects, on the same multi-object frames, side by side in one
# run: recall, precision, detections labelled with the wrong object,
# per-frame p50/p95, peak memory and load time.
#   scripts/bench_catalog.sh [WORK_DIR]
# The catalog (scm-synth catalog: boxes and cylinders of random sizes and
# textures, the last six objects three alike pairs: two with the same
# labels on boxes of other depths, one the same box with other labels) is
# built once with scm-build --catalog (kept in WORK_DIR between runs).
# The frames (scm-synth multi, 640x480) show 10 of the objects, 4 per
# frame, the alike pairs among them, over clutter with up to 3 distractor
# objects that no catalog holds (unknown objects). Each catalog holds the
# 10 shown objects and others; '1' is each shown object's own model alone,
# the baseline of the recall ratio.
# SCM_CATALOG_OBJECTS (default 100) and SCM_CATALOG_FRAMES (default 40)
# scale it down; SCM_CATALOG_RATIO_TEST=global compares the ratio test,
# SCM_CATALOG_INDEX=kdtree|ivf|pca|auto the descriptor index (default: the
# detector's).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_catalog: scripts/setup.sh failed" >&2; exit 1; }
BUILD="${SCM_BUILD_DIR:-build}"
WORK="$(realpath -m "${1:-$(mktemp -d)}")"
N="${SCM_CATALOG_OBJECTS:-100}"
FRAMES="${SCM_CATALOG_FRAMES:-40}"
RATIO_TEST="${SCM_CATALOG_RATIO_TEST:-per-object}"
INDEX="${SCM_CATALOG_INDEX:-auto}"
[ "$N" -ge 10 ] || { echo "bench_catalog: SCM_CATALOG_OBJECTS must be at least 10" >&2; exit 2; }
mkdir -p "$WORK"
C="$WORK/catalog"
SYNTH="$BUILD/tests/synth/scm-synth"
DETECT="$BUILD/detector/scm-detect"
EVAL="$BUILD/eval/scm-eval"
log() { echo "bench_catalog: $*" >&2; }

name_of() { printf 'obj_%03d' "$1"; }
if [ ! -f "$C/catalog.json" ]; then
  log "rendering $N objects' training sets"
  "$SYNTH" catalog --out "$C" --objects "$N" --alike-pairs 3 --views 24 2> "$WORK/synth_catalog.log"
fi
log "building the catalog (objects already built are kept)"
build_start=$(date +%s)
"$BUILD/builder/scm-build" --catalog "$C/catalog.json" --jobs "$(nproc)" \
  > "$WORK/build_table.md" 2> "$WORK/build.log" || log "some objects failed to build (build_table.md)"
build_s=$(( $(date +%s) - build_start ))

# The shown objects: the first four and the three alike pairs (the last six).
shown=()
for k in 1 2 3 4; do shown+=("$(name_of $k)"); done
for k in $(seq $((N - 5)) "$N"); do shown+=("$(name_of "$k")"); done
# A manifest of some objects, in the catalog's folder (its relative paths).
manifest() {
  local out="$1"; shift
  {
    echo '{"catalog": 1, "objects": ['
    local first=1 n
    for n in "$@"; do
      [ $first -eq 1 ] || echo ','
      first=0
      printf '{"name": "%s", "id": %d, "model": "models/%s.scm", "images": "%s"}' \
        "$n" "$((10#${n#obj_}))" "$n" "$n"
    done
    echo ']}'
  } > "$out"
}
others=()
for k in $(seq 5 $((N - 6))); do others+=("$(name_of "$k")"); done
manifest "$C/c10.json" "${shown[@]}"
manifest "$C/c30.json" "${shown[@]}" "${others[@]:0:20}"
manifest "$C/c100.json" "${shown[@]}" "${others[@]:0:$((N - 10))}"

F="$WORK/frames"
if [ ! -f "$F/scene.json" ]; then
  log "rendering $FRAMES frames"
  "$SYNTH" multi --out "$F" --catalog "$C/c10.json" --objects-per-frame 4 --count "$FRAMES" \
    --max-distractors 3 --seed 7 >/dev/null 2> "$WORK/synth_frames.log"
fi

# detect CATALOG TAG -> the JSON Lines, the log, the evaluation.
detect() {
  /usr/bin/time -v "$DETECT" --catalog "$1" --camera "$F/camera.yaml" --input "$F" \
    --ratio-test "$RATIO_TEST" --index "$INDEX" --jsonl "$WORK/det_$2.jsonl" 2> "$WORK/detect_$2.log"
  "$EVAL" --truth "$F/scene.json" --catalog "$1" --detections "$WORK/det_$2.jsonl" \
    --per-frame "$WORK/per_$2.csv" > "$WORK/eval_$2.md"
}
# p50 and p95 of the per-frame totals of a JSON Lines file.
percentiles() {
  sed -nE 's/.*"total":([0-9.e+-]+).*/\1/p' "$1" | sort -g |
    awk '{ v[NR] = $1 } END { printf "%.1f %.1f", v[int(0.5 * (NR - 1)) + 1], v[int(0.95 * (NR - 1)) + 1] }'
}
# Found copies of the shown objects in an evaluation's per-frame rows.
found_of() { awk -F, -v list=" ${shown[*]} " 'index(list, " " $2 " ") && $3 == "found"' "$1" | wc -l; }

log "each shown object alone"
alone_found=0
alone_copies=0
for n in "${shown[@]}"; do
  manifest "$C/alone_$n.json" "$n"
  detect "$C/alone_$n.json" "alone_$n"
  alone_found=$((alone_found + $(found_of "$WORK/per_alone_$n.csv")))
  alone_copies=$((alone_copies + $(grep -m1 "^| $n " "$WORK/eval_alone_$n.md" | awk -F'|' '{ gsub(/ /, "", $3); print $3 }')))
done

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "catalog: $N rendered objects (3 alike pairs), $(grep -c '| built\|| kept' "$WORK/build_table.md") built ($build_s s this run; build_table.md)"
echo "frames: $FRAMES at 640x480, 4 of the 10 shown objects each ($alone_copies copies), up to 3 unknown objects, clutter; ratio test: $RATIO_TEST, index: $INDEX"
echo "targets (catalog issue), 100 objects: recall >= 90% of the objects alone, precision >= 99%, 0 wrong-object, >= 10 fps, load < 5 s, < 1.5 GB"
echo
echo "| catalog | descriptors | load s | p50 ms | p95 ms | fps | peak MB | found | recall | vs alone | precision | false | wrong object |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
echo "| 1 (each alone) | - | - | - | - | - | - | $alone_found/$alone_copies | $(awk -v f="$alone_found" -v c="$alone_copies" 'BEGIN { printf "%.1f%%", 100 * f / c }') | 1.00 | - | - | - |"
for size in 10 30 100; do
  [ "$size" -le "$N" ] || continue
  detect "$C/c$size.json" "c$size"
  load=$(sed -nE 's/.* ([0-9]+) descriptors, loaded and indexed in ([0-9.]+) s.*/\1 \2/p' "$WORK/detect_c$size.log")
  read -r p50 p95 <<<"$(percentiles "$WORK/det_c$size.jsonl")"
  fps=$(grep -oE '[0-9.]+ fps' "$WORK/detect_c$size.log" | head -1 | cut -d' ' -f1)
  peak_kb=$(sed -nE 's/.*Maximum resident set size \(kbytes\): ([0-9]+).*/\1/p' "$WORK/detect_c$size.log")
  found=$(found_of "$WORK/per_c$size.csv")
  # The 'all' row: detections, true positives, false (wrong pose + absent),
  # of them on another object.
  read -r dets tp wp ab wo <<<"$(grep -m1 '^| all ' "$WORK/eval_c$size.md" | awk -F'|' '{ for (i = 2; i <= 8; i++) gsub(/ /, "", $i); print $4, $5, $6, $7, $8 }')"
  printf '| %d | %s | %s | %s | %s | %.1f | %d | %d/%d | %.1f%% | %.2f | %.1f%% | %d | %d |\n' \
    "$size" "${load% *}" "${load#* }" "$p50" "$p95" "$fps" "$((peak_kb / 1024))" "$found" "$alone_copies" \
    "$(awk -v f="$found" -v c="$alone_copies" 'BEGIN { print 100 * f / c }')" \
    "$(awk -v f="$found" -v a="$alone_found" 'BEGIN { print a ? f / a : 0 }')" \
    "$(awk -v t="$tp" -v d="$dets" 'BEGIN { print d ? 100 * t / d : 100 }')" "$((wp + ab))" "$wo"
done
echo
echo "(found: copies of the shown objects within 5 degrees / 5%; false: detections matching no copy of their object;"
echo " wrong object: false detections lying on a copy of another object; work files in $WORK)"
