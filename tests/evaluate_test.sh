#!/usr/bin/env bash
# scripts/evaluate.sh --quick end to end, so the report generation cannot
# rot: every section of the report is there, with numbers, and the plots
# when gnuplot is installed.
#   tests/evaluate_test.sh BUILD_DIR
set -euo pipefail
build="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
SCM_SKIP_SETUP=1 SCM_BUILD_DIR="$build" scripts/evaluate.sh --quick --out "$tmp/out" 2> "$tmp/log" || {
  tail -20 "$tmp/log"; exit 1; }
report="$tmp/out/REPORT.md"
fail() { echo "evaluate_test: $*"; sed -n 1,60p "$report"; exit 1; }
for section in "## 1. Synthetic suite" "### siftcloud" "### ORB baseline" "## 2. Real datasets" \
    "## 3. Builder quality" "## 4. Ablations" "| defaults |" "| --no-gating |" "ADD-S" \
    "## 5. Several objects per frame" "| second_box |" "2D proj 5 px" "recall against the copy's hidden fraction"; do
  grep -qF -- "$section" "$report" || fail "missing '$section'"
done
# The synthetic table has a numeric 'all' row with at least one correct frame.
correct=$(grep -m1 '^| all' "$report" | awk -F'|' '{ gsub(/ /, "", $5); print $5 }')
[ "${correct:-0}" -ge 1 ] 2>/dev/null || fail "no correct detection in the synthetic suite"
# The multi-object table: both models and the total have numeric rows, and
# at least one copy was found.
found=$(grep -m1 '^| all |' <(sed -n '/## 5. Several objects/,$p' "$report") | awk -F'|' '{ gsub(/ /, "", $5); print $5 }')
[ "${found:-0}" -ge 1 ] 2>/dev/null || fail "no copy found in the multi-object frames"
if command -v gnuplot >/dev/null; then
  for png in detection_vs_occlusion rotation_error_histogram translation_error_histogram error_vs_distance \
      error_vs_view_elevation error_vs_view_azimuth detection_vs_features; do
    [ -s "$tmp/out/plots/$png.png" ] || fail "plot $png.png missing"
  done
fi
echo "evaluate_test: passed ($correct correct in the quick synthetic suite)"
