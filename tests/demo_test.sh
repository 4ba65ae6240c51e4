#!/usr/bin/env bash
# Runs scripts/demo.sh (the README's main command) from an existing build and
# checks that it reaches the end with a score table.
#   tests/demo_test.sh BUILD_DIR
set -u
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
SCM_SKIP_SETUP=1 SCM_BUILD_DIR="$1" scripts/demo.sh "$out/demo" > "$out/log" 2>&1
rc=$?
tail -n 15 "$out/log"
if [ "$rc" -ne 0 ]; then echo "demo.sh exited $rc"; echo "0 passed, 1 failed"; exit 1; fi
for want in "| all " "false detections:" "demo: outputs in"; do
  grep -qF -- "$want" "$out/log" || { echo "demo output lacks '$want'"; echo "0 passed, 1 failed"; exit 1; }
done
echo "1 passed, 0 failed"
