#!/usr/bin/env bash
# Builder faults (docs/RELIABILITY.md): the colmap child killed mid-run, the
# output disk full, an unwritable output folder, an image deleted while the
# build runs. Each must end with a clear message and exit code 1, leave the
# previous model byte for byte as it was (and no temporary file beside it),
# and a re-run must resume from the finished stages.
#   tests/builder_faults_test.sh BUILD_DIR
set -u
BUILD="$1"
SCM_BUILD="$BUILD/builder/scm-build"
tmp=$(mktemp -d)
mounted=""
cleanup() {
  [ -n "$mounted" ] && umount "$mounted" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
[ -n "${KEEP:-}" ] && trap - EXIT
failures=0 passed=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { echo "ok: $*"; passed=$((passed + 1)); }

"$BUILD/tests/synth/scm-synth" turntable --out "$tmp/photos" --views 24 \
  --elevations 30 --seed 21 --masks > /dev/null || { echo "render failed"; exit 1; }
common=(--images "$tmp/photos" --masks "$tmp/photos/masks"
        --camera "$tmp/photos/camera.yaml")
mkdir -p "$tmp/out"
"$SCM_BUILD" "${common[@]}" --out "$tmp/out/model.scm" --workspace "$tmp/ws0" \
  > "$tmp/first.log" 2>&1 || { tail -5 "$tmp/first.log"; echo "first build failed"; exit 1; }
sum0=$(sha256sum < "$tmp/out/model.scm")

# The previous model is unchanged and nothing else is left in its folder.
check_untouched() {  # check_untouched WHAT FOLDER
  local what="$1" folder="${2:-$tmp/out}"
  if [ "$(sha256sum < "$folder/model.scm")" != "$sum0" ]; then
    fail "$what: the previous model changed"
  elif [ "$(ls -A "$folder" | grep -v -x -e model.scm -e filler -e lost+found | wc -l)" -ne 0 ]; then
    fail "$what: left files behind: $(ls -A "$folder" | tr '\n' ' ')"
  else
    pass "$what: previous model untouched, nothing left behind"
  fi
}
expect_exit1() {  # expect_exit1 WHAT LOG FRAGMENT RC
  local what="$1" log="$2" fragment="$3" rc="$4"
  if [ "$rc" -ne 1 ]; then
    fail "$what: exit code $rc, expected 1"; tail -3 "$log"
  elif ! grep -qiE -- "$fragment" "$log"; then
    fail "$what: message lacks '$fragment'"; tail -3 "$log"
  else
    pass "$what: exit 1, '$(grep -iE -m1 -- "$fragment" "$log" | cut -c1-150)'"
  fi
}

# A re-run that must succeed and reuse finished stages.
expect_resume() {  # expect_resume WHAT OUT_MODEL LOG STAGE_REUSED
  local what="$1" out="$2" log="$3" stage="$4" rc
  "$SCM_BUILD" "${common[@]}" --out "$out" --workspace "$tmp/ws1" --force \
    > "$log" 2>&1; rc=$?
  if [ "$rc" -eq 0 ] && grep -q "$stage: reusing" "$log"; then
    pass "$what: the re-run reused $(grep -c reusing "$log") stage(s) and wrote the model"
  else
    fail "$what: the re-run exited $rc without reusing $stage"; tail -3 "$log"
  fi
}

# 1. The colmap child killed mid-run.
"$SCM_BUILD" "${common[@]}" --out "$tmp/out/model.scm" --workspace "$tmp/ws1" \
  --force > "$tmp/kill.log" 2>&1 &
pid=$!
killed=""
for _ in $(seq 1 1200); do
  # A working stage (not the version check, `colmap -h`).
  child=$(pgrep -P "$pid" -f "colmap (matches_importer|mapper|.*_matcher)" | head -1)
  if [ -n "$child" ]; then
    killed="$(tr '\0' ' ' < /proc/"$child"/cmdline 2>/dev/null | cut -d' ' -f2)"
    killed="${killed:-colmap}"
    sleep 0.2
    kill -9 "$child" 2>/dev/null
    break
  fi
  sleep 0.05
done
wait "$pid"; rc=$?
if [ -z "$killed" ]; then
  fail "kill colmap: no colmap child seen"
else
  expect_exit1 "kill colmap ($killed)" "$tmp/kill.log" "colmap.*(signal|killed|status)" "$rc"
fi
check_untouched "kill colmap"
expect_resume "kill colmap" "$tmp/out/model.scm" "$tmp/resume.log" features
sum0=$(sha256sum < "$tmp/out/model.scm")

# 2. The output disk full, and 3. an unwritable output folder: a small
# tmpfs when this machine lets the test mount one, else a file-size limit
# (and a read-only folder only for a non-root user, whom it stops).
disk="$tmp/disk"
mkdir -p "$disk"
if [ -z "${SCM_FAULTS_NO_MOUNT:-}" ] && mount -t tmpfs -o size=2m tmpfs "$disk" 2>/dev/null; then
  mounted="$disk"
  cp "$tmp/out/model.scm" "$disk/model.scm"
  model_kb=$(( $(stat -c %s "$disk/model.scm") / 1024 ))
  avail_kb=$(df -k --output=avail "$disk" | tail -1)
  # Leave a quarter of the model's size free.
  fill_kb=$(( avail_kb - model_kb / 4 ))
  [ "$fill_kb" -gt 0 ] && dd if=/dev/zero of="$disk/filler" bs=1k count="$fill_kb" 2>/dev/null
  "$SCM_BUILD" "${common[@]}" --out "$disk/model.scm" --workspace "$tmp/ws1" \
    --force > "$tmp/full.log" 2>&1; rc=$?
  expect_exit1 "disk full" "$tmp/full.log" "no space left" "$rc"
  check_untouched "disk full" "$disk"
  rm -f "$disk/filler"
  # With space again, the re-run reuses every finished stage.
  expect_resume "disk full, space again" "$disk/model.scm" "$tmp/after_full.log" mapping
  cp "$tmp/out/model.scm" "$disk/model.scm"
  mount -o remount,ro "$disk"
  "$SCM_BUILD" "${common[@]}" --out "$disk/model.scm" --workspace "$tmp/ws1" \
    --force > "$tmp/ro.log" 2>&1; rc=$?
  expect_exit1 "read-only folder" "$tmp/ro.log" "read-only file system" "$rc"
  check_untouched "read-only folder" "$disk"
  umount "$disk"; mounted=""
else
  echo "note: cannot mount a tmpfs here; a file-size limit stands in for a full disk"
  cp "$tmp/out/model.scm" "$disk/model.scm"
  limit_kb=$(( $(stat -c %s "$disk/model.scm") / 4096 + 1 ))
  (trap '' XFSZ; ulimit -f "$limit_kb"; exec "$SCM_BUILD" "${common[@]}" \
     --out "$disk/model.scm" --workspace "$tmp/ws1" --force) > "$tmp/full.log" 2>&1; rc=$?
  expect_exit1 "file-size limit" "$tmp/full.log" "file too large" "$rc"
  check_untouched "file-size limit" "$disk"
  if [ "$(id -u)" -ne 0 ]; then
    chmod 555 "$disk"
    "$SCM_BUILD" "${common[@]}" --out "$disk/model.scm" --workspace "$tmp/ws1" \
      --force > "$tmp/ro.log" 2>&1; rc=$?
    chmod 755 "$disk"
    expect_exit1 "unwritable folder" "$tmp/ro.log" "permission denied" "$rc"
    check_untouched "unwritable folder" "$disk"
  fi
fi

# 4. An image deleted while the build runs (after the folder was listed,
# before its features were extracted).
victim=$(ls "$tmp/photos"/*.png | tail -1)
"$SCM_BUILD" "${common[@]}" --out "$tmp/out/model.scm" --workspace "$tmp/ws4" \
  --force > "$tmp/delete.log" 2>&1 &
pid=$!
for _ in $(seq 1 600); do
  grep -q "^images: \|images: [0-9]" "$tmp/delete.log" 2>/dev/null && break
  sleep 0.02
done
rm -f "$victim"
wait "$pid"; rc=$?
expect_exit1 "image deleted" "$tmp/delete.log" "$(basename "$victim").*(not found|disappeared)" "$rc"
check_untouched "image deleted"
"$SCM_BUILD" "${common[@]}" --out "$tmp/out/model.scm" --workspace "$tmp/ws4" \
  --force > "$tmp/after_delete.log" 2>&1; rc=$?
if [ "$rc" -eq 0 ] && grep -q "images: 23" "$tmp/after_delete.log"; then
  pass "image deleted: the re-run built from the 23 photos left"
else
  fail "image deleted: the re-run exited $rc"; tail -3 "$tmp/after_delete.log"
fi

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
