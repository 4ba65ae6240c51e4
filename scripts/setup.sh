#!/usr/bin/env bash
# Installs every build and run dependency from Debian's archive, then
# configures and builds siftcloud into build/ (Release). Idempotent: packages
# already installed are not fetched again, and the build is incremental.
#
#   scripts/setup.sh            install what is missing, then build
#   SCM_SKIP_BUILD=1 scripts/setup.sh   install only
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  cmake g++ make pkg-config time
  colmap
  libopencv-dev libopencv-contrib-dev
  libceres-dev libeigen3-dev libflann-dev libsqlite3-dev
  nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox
  # The sanitizer and fuzzing build (scripts/sanitize.sh, scripts/fuzz.sh).
  clang libclang-rt-14-dev
  # The Python module (python/) and its tests; pip for the offline install.
  python3-dev pybind11-dev python3-numpy python3-pytest python3-opencv
  python3-pip python3-setuptools python3-wheel python3-venv
  # scm-detect --show's test: a virtual display.
  xvfb
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present" >&2
fi

if [ "${SCM_SKIP_BUILD:-0}" = "1" ]; then
  exit 0
fi

BUILD_DIR="${SCM_BUILD_DIR:-build}"
CMAKE_ARGS=(-DCMAKE_BUILD_TYPE=Release)
# The Python module is built for Debian's interpreter (python3-numpy,
# python3-pytest), whatever python3 comes first on PATH.
if [ -x /usr/bin/python3 ]; then CMAKE_ARGS+=(-DPython_EXECUTABLE=/usr/bin/python3); fi
# CI treats warnings as errors.
if [ "${CI:-}" = "true" ]; then CMAKE_ARGS+=(-DSCM_WERROR=ON); fi
cmake -S . -B "$BUILD_DIR" "${CMAKE_ARGS[@]}" > "$BUILD_DIR.configure.log" 2>&1 || {
  cat "$BUILD_DIR.configure.log" >&2
  echo "setup: cmake configure failed (log above)" >&2
  exit 1
}
rm -f "$BUILD_DIR.configure.log"
cmake --build "$BUILD_DIR" -j "$(nproc)"
echo "setup: built into $BUILD_DIR/" >&2
