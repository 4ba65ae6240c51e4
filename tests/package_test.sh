#!/usr/bin/env bash
# The installed C++ API: `cmake --install` into a temporary prefix, build
# examples/detect_api against it with find_package(siftcloud), and run the
# example on a model and a frame rendered here.
#   tests/package_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$1" src="$2"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
test -f "$tmp/prefix/lib/cmake/siftcloud/siftcloudConfig.cmake"
test -f "$tmp/prefix/include/siftcloud/detector/detector.h"
# Only the public headers: internals stay in the source tree.
for internal in common/sift.h common/cli.h common/text_tree.h detector/p3p.h \
                detector/posit.h detector/timing.h; do
  if [ -e "$tmp/prefix/include/siftcloud/$internal" ]; then
    echo "package test: internal header $internal was installed" >&2
    exit 1
  fi
done
# Every project header an installed header includes is installed too.
inc="$tmp/prefix/include/siftcloud"
while read -r header; do
  for dep in $(sed -nE 's|^#include "((common\|detector)/[^"]+)".*|\1|p' "$header"); do
    if [ ! -f "$inc/$dep" ]; then
      echo "package test: ${header#"$inc"/} includes $dep, which is not installed" >&2
      exit 1
    fi
  done
done < <(find "$inc" -name '*.h')
test -x "$tmp/prefix/bin/scm-detect"
cmake -S "$src/examples/detect_api" -B "$tmp/example" \
  -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$tmp/example" -j2 >/dev/null
example="$tmp/example/detect_example"

synth="$build/tests/synth/scm-synth"
"$synth" turntable --out "$tmp/train" --views 24 --elevations 30 --masks \
  --plain-background >/dev/null
"$synth" frames --out "$tmp/frames" --count 1 --max-distractors 0 --max-elevation 35 \
  --min-elevation 25 --seed 3 >/dev/null
"$tmp/prefix/bin/scm-build" --images "$tmp/train" --masks "$tmp/train/masks" \
  --camera "$tmp/train/camera.yaml" --out "$tmp/m.scm" >/dev/null 2>&1
out=$("$example" "$tmp/m.scm" "$tmp/frames/camera.yaml" "$tmp/frames/frame_0000.png")
echo "$out"
grep -q "inliers" <<<"$out"
# Bad input: a clear error and exit code 1.
set +e
err=$("$example" "$tmp/missing.scm" "$tmp/frames/camera.yaml" "$tmp/frames/frame_0000.png" 2>&1)
rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "missing.scm" <<<"$err"
echo "package test: passed"
