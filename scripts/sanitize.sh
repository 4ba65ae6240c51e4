#!/usr/bin/env bash
# Builds siftcloud with AddressSanitizer, LeakSanitizer and
# UndefinedBehaviorSanitizer (clang; the SCM_SANITIZE / SCM_FUZZ CMake
# options) into build-sanitize/ and runs the unit tests there. Any sanitizer
# report fails the test it happens in.
#   scripts/sanitize.sh            every unit test (the slow end-to-end tests
#                                  are not part of a sanitizer build)
#   scripts/sanitize.sh --quick    the subset CI runs: common/, the
#                                  builder's file readers and small units,
#                                  the detector's units, the fuzz regressions
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
if [ "${1:-}" = "--quick" ]; then quick=1; shift; fi
source scripts/sanitize_config.sh
san_configure
start=$(date +%s)
if [ "$quick" = 1 ]; then
  # The subset is the CMake target scm_sanitize_quick (CMakeLists.txt).
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)" --target scm_sanitize_quick
else
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)"
fi
echo "sanitize: built in $(( $(date +%s) - start )) s" >&2
cd "$SAN_BUILD_DIR"
if [ "$quick" = 1 ]; then
  regex="^($(paste -sd'|' sanitize_quick_tests.txt))\$"
  ctest --output-on-failure -j "$(nproc)" -R "$regex" "$@"
else
  ctest --output-on-failure -j "$(nproc)" "$@"
fi
