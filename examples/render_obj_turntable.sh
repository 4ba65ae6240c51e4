#!/usr/bin/env bash
# Example: render a turntable set of your own OBJ mesh (here the project's
# small house model) with a plain background, plus test frames of it.
#   examples/render_obj_turntable.sh [OBJ] [OUTPUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OBJ="${1:-tests/synth/data/house.obj}"
OUT="${2:-demo_out/house}"
SYNTH="${SCM_BUILD_DIR:-build}/tests/synth/scm-synth"
[ -x "$SYNTH" ] || scripts/setup.sh
"$SYNTH" turntable --object obj --obj "$OBJ" --size 150,150,150 --texture label \
  --views 24 --elevations 20,40 --plain-background --out "$OUT/turntable"
"$SYNTH" frames --object obj --obj "$OBJ" --size 150,150,150 --texture label \
  --count 20 --negatives 5 --occlusions 0,0.3 --out "$OUT/frames"
