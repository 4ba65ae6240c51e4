#!/usr/bin/env bash
# The README's third command: the Python module installed by pip into a
# virtual environment, offline (--no-build-isolation, Debian's numpy through
# --system-site-packages), from a copy of the build folder's configuration,
# then imported from elsewhere.
#   tests/python_install_test.sh BUILD_DIR SOURCE_DIR PYTHON
set -euo pipefail
BUILD="$1" SRC="$2" PYTHON="$3"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$PYTHON" -m venv --system-site-packages "$tmp/venv"
# pip builds in the source tree; SCM_BUILD_DIR keeps it to the test's
# build folder, which only links the module again.
(cd "$SRC" && SCM_BUILD_DIR="$BUILD" PIP_NO_INDEX=1 \
   "$tmp/venv/bin/pip" install -q --no-build-isolation . ) > "$tmp/pip.log" 2>&1 || {
  cat "$tmp/pip.log"; echo "FAIL: pip install"; exit 1; }
cd "$tmp"
"$tmp/venv/bin/python" - <<'PY'
import pathlib, sys
import siftcloud
where = pathlib.Path(siftcloud.__file__).resolve()
assert "venv" in where.parts, where
assert (where.parent / "__init__.pyi").exists() and (where.parent / "py.typed").exists()
try:
    siftcloud.load_model("no_such_model.scm")
except RuntimeError as e:
    assert "no_such_model.scm" in str(e), e
else:
    sys.exit("FAIL: no error for a missing model")
camera = siftcloud.Camera(600, 600, 319.5, 239.5, 640, 480)
assert camera.matrix()[0, 0] == 600
print("installed:", where.parent)
PY
echo "python install test: passed"
