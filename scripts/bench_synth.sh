#!/usr/bin/env bash
# Rendering speed of the synthetic renderer (640x480), Google Benchmark.
# The issue's bound is "well under 100 ms per frame"; the table prints the
# measured figure beside it as a ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null 2>&1 || { echo "bench_synth: scripts/setup.sh failed; run it to see why" >&2; exit 1; }
BIN="${SCM_BUILD_DIR:-build}/tests/synth/scm_synth_benchmark"
out=$(mktemp)
trap 'rm -f "$out"' EXIT
"$BIN" --benchmark_format=json --benchmark_out="$out" --benchmark_out_format=json >/dev/null
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo
printf '| %-18s | %14s | %12s | %16s |\n' "layout (36 images)" "ms per image" "bound (ms)" "measured / bound"
printf '|%s|%s|%s|%s|\n' "--------------------" "----------------" "--------------" "------------------"
# Extract name and counter with sed: no JSON tool is assumed.
tr -d '\n' < "$out" | grep -o '"name": "BM_[A-Za-z0-9]*36"[^}]*"ms_per_image": [0-9.e+-]*' |
  sed -E 's/"name": "BM_([A-Za-z0-9]*)36".*"ms_per_image": ([0-9.e+-]*)/\1 \2/' |
  awk '{ printf "| %-18s | %14.1f | %12d | %16.2f |\n", $1, $2, 100, $2 / 100 }'
echo
echo "component timings:"
"$BIN" --benchmark_filter='ClutterTexture|MakeBox|RasterizeBox' 2>/dev/null | grep BM_
