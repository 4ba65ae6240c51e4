#!/usr/bin/env bash
# Runs every libFuzzer target (fuzz/) for SECONDS each (default 60) on the
# sanitizer build (build-sanitize/, clang + AddressSanitizer +
# UndefinedBehaviorSanitizer), starting from the seed corpus the project
# generates (scm-fuzz-seeds) and the saved regression inputs. Prints a
# table; exits 1 when a target found a crash, naming the input, which then
# belongs in fuzz/regressions/<target>/ with the fix.
#   scripts/fuzz.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(model calibration colmap_model colmap_database)
fi
source scripts/sanitize_config.sh
san_configure
if [ $# -eq 0 ]; then
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)" --target scm_fuzz_all
else
  build_targets=(scm-fuzz-seeds)
  for t in "${targets[@]}"; do build_targets+=("scm_fuzz_$t"); done
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)" --target "${build_targets[@]}"
fi

work="$SAN_BUILD_DIR/fuzz_work"
rm -rf "$work/seeds" "$work/artifacts"
mkdir -p "$work"
"$SAN_BUILD_DIR/fuzz/scm-fuzz-seeds" "$work/seeds"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT

status=0
rows=()
for t in "${targets[@]}"; do
  corpus="$work/corpus/$t"
  mkdir -p "$corpus" "$work/artifacts/$t"
  log="$work/$t.log"
  echo "fuzz: $t for ${seconds} s" >&2
  set +e
  # No leak checking inside the fuzzer loop (leaks are checked by the unit
  # tests); one input may use at most 2 GiB and 10 s.
  TMPDIR="$scratch" ASAN_OPTIONS="detect_leaks=0:$ASAN_OPTIONS" \
    "$SAN_BUILD_DIR/fuzz/scm_fuzz_$t" -max_total_time="$seconds" \
    -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    -artifact_prefix="$work/artifacts/$t/" \
    "$corpus" "$work/seeds/$t" "fuzz/regressions/$t" > "$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  found=$(find "$work/artifacts/$t" -type f | wc -l)
  rows+=("| $t | $seconds | $runs | $(find "$corpus" -type f | wc -l) | $found |")
  if [ "$rc" -ne 0 ] || [ "$found" -ne 0 ]; then
    status=1
    echo "fuzz: $t FAILED (exit $rc); log $log; inputs:" >&2
    find "$work/artifacts/$t" -type f >&2
    grep -m1 -A12 'ERROR:\|runtime error' "$log" >&2 || tail -20 "$log" >&2
  fi
done
echo
echo "| target | seconds | inputs run | corpus | crashes |"
echo "|---|---:|---:|---:|---:|"
printf '%s\n' "${rows[@]}"
exit $status
