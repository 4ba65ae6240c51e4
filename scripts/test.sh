#!/usr/bin/env bash
# Sets up (if needed), builds and runs the whole test suite.
#   scripts/test.sh [ctest arguments, e.g. -R camera]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cd "${SCM_BUILD_DIR:-build}"
ctest --output-on-failure -j "$(nproc)" "$@"
