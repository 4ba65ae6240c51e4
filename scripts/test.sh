#!/usr/bin/env bash
# Sets up (if needed), builds and runs the whole test suite: every CTest
# test of the Release build, then (when no ctest arguments are given) the
# unit-test subset under AddressSanitizer + UndefinedBehaviorSanitizer and
# each fuzz target for a short, fixed time (docs/RELIABILITY.md).
#   scripts/test.sh [ctest arguments, e.g. -R camera]
#   SCM_SKIP_SANITIZE=1 scripts/test.sh     the Release tests only
#   SCM_FUZZ_SECONDS=N                      seconds per fuzz target (20)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
(cd "${SCM_BUILD_DIR:-build}" && ctest --output-on-failure -j "$(nproc)" "$@")
if [ $# -eq 0 ] && [ "${SCM_SKIP_SANITIZE:-0}" != "1" ]; then
  echo "test: sanitizer build (scripts/sanitize.sh --quick)" >&2
  scripts/sanitize.sh --quick
  echo "test: fuzzing, ${SCM_FUZZ_SECONDS:-20} s per target (scripts/fuzz.sh)" >&2
  scripts/fuzz.sh "${SCM_FUZZ_SECONDS:-20}"
fi
