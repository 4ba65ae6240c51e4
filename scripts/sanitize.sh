#!/usr/bin/env bash
# Builds siftcloud with AddressSanitizer and UndefinedBehaviorSanitizer
# (clang; the SCM_SANITIZE / SCM_FUZZ CMake options) into build-sanitize/
# and runs the unit tests there (the slow end-to-end tests are not part of
# that build). Any sanitizer report fails the test it happens in.
#   scripts/sanitize.sh [ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sanitize_config.sh
san_configure
start=$(date +%s)
cmake --build "$SAN_BUILD_DIR" -j "$(nproc)"
echo "sanitize: built in $(( $(date +%s) - start )) s" >&2
cd "$SAN_BUILD_DIR"
ctest --output-on-failure -j "$(nproc)" "$@"
