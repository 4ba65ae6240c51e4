#!/usr/bin/env bash
# Exit codes and messages of the command-line tools (0 ok, 1 failure with a
# message naming the file, 2 usage error).
#   tests/cli_test.sh SCM_BUILD SCM_INFO SCM_SYNTH SCM_DETECT SCM_EVAL SCM_BOARD \
#                     SCM_FUZZ_SEEDS SCM_CALIBRATION
set -u
BUILD_TOOL="$1" INFO_TOOL="$2" SYNTH_TOOL="$3" DETECT_TOOL="$4" EVAL_TOOL="$5"
BOARD_TOOL="$6" SEEDS_TOOL="$7" CALIB_TOOL="$8"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0 passed=0

expect() {  # expect CODE MESSAGE_FRAGMENT -- command...
  local code="$1" fragment="$2"; shift 3
  local out rc
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" -ne "$code" ]; then
    echo "FAIL: '$*' exited $rc, expected $code"; echo "$out" | tail -n 3; failures=$((failures + 1)); return
  fi
  if [ -n "$fragment" ] && ! grep -qF -- "$fragment" <<<"$out"; then
    echo "FAIL: '$*' output lacks '$fragment'"; echo "$out" | tail -n 3; failures=$((failures + 1)); return
  fi
  passed=$((passed + 1))
}

mkdir -p "$tmp/empty"
echo "not an image" > "$tmp/empty/notes.txt"
printf 'garbage' > "$tmp/bad.scm"

expect 2 "--out"              -- "$BUILD_TOOL"
expect 0 "--known-distance"   -- "$BUILD_TOOL" --help
expect 2 ""                   -- "$BUILD_TOOL" --images "$tmp/nowhere" --out "$tmp/m.scm"
expect 2 "exactly one"        -- "$BUILD_TOOL" --out "$tmp/m.scm"
expect 2 "excludes"           -- "$BUILD_TOOL" --images "$tmp/empty" --from-colmap "$tmp/empty" --out "$tmp/m.scm"
expect 1 "no readable images" -- "$BUILD_TOOL" --images "$tmp/empty" --out "$tmp/m.scm"
expect 1 "does not exist"     -- "$BUILD_TOOL" --images "$tmp/empty" --out "$tmp/no/dir/m.scm"
expect 1 "no database.db"     -- "$BUILD_TOOL" --from-colmap "$tmp/empty" --out "$tmp/m.scm"
# The README's --video build gets past the options (here to the file, which
# is no video).
echo "not a video" > "$tmp/walk.mp4"
expect 1 "walk.mp4"           -- "$BUILD_TOOL" --video "$tmp/walk.mp4" --out "$tmp/m.scm"
[ -e "$tmp/m.scm" ] && { echo "FAIL: a failed build left a model behind"; failures=$((failures + 1)); }
# One rule for numeric options: a bad value is exit 2 naming the option.
expect 2 "--fx"               -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx inf --input "$tmp/frames"
expect 2 "--fy"               -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --fy -5 --input "$tmp/frames"
expect 2 "--cx"               -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --cx nan --input "$tmp/frames"
expect 2 "--ratio"            -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --ratio 5 --input "$tmp/frames"
expect 2 "--min-confidence"   -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --min-confidence nan --input "$tmp/frames"
expect 2 "--known-distance"   -- "$BUILD_TOOL" --images "$tmp/empty" --known-distance a.png b.png inf --out "$tmp/m.scm"
expect 2 "--max-reproj-error" -- "$BUILD_TOOL" --images "$tmp/empty" --max-reproj-error nan --out "$tmp/m.scm"
expect 2 "--square-mm"        -- "$BOARD_TOOL" --out "$tmp/b3.png" --square-mm inf
expect 1 "bad.scm: "          -- "$INFO_TOOL" "$tmp/bad.scm"
expect 1 "not found"          -- "$INFO_TOOL" "$tmp/none.scm"
expect 2 ""                   -- "$INFO_TOOL"
# --picture: a PNG, never the model itself, only with a model.
expect 2 "name it .png"       -- "$INFO_TOOL" "$tmp/bad.scm" --picture "$tmp/p.gif"
expect 2 "the model file itself" -- "$INFO_TOOL" "$tmp/bad.scm" --picture "$tmp/bad.scm"
expect 2 "--picture"          -- "$INFO_TOOL" --picture "$tmp/p.png"
expect 1 "bad.scm: "          -- "$INFO_TOOL" "$tmp/bad.scm" --picture "$tmp/p.png"
[ -e "$tmp/p.png" ] && { echo "FAIL: a failed scm-info left a picture"; failures=$((failures + 1)); }
expect 0 "frames"             -- "$SYNTH_TOOL" frames --out "$tmp/frames" --count 2 --negatives 1
# Catalogs: a manifest's problems are exit 1 naming the file; wrong
# combinations of options exit 2.
printf '{"objects": [{"name": "a"}]}' > "$tmp/cat_nomodel.json"
printf '{"objects": [{"name": "a", "model": "bad.scm"}]}' > "$tmp/cat_bad.json"
expect 2 "--catalog"          -- "$DETECT_TOOL" --fx 600 --input "$tmp/frames"
expect 1 "cat_nomodel.json: object 1: no \"model\"" -- "$DETECT_TOOL" --catalog "$tmp/cat_nomodel.json" --fx 600 --input "$tmp/frames"
expect 1 "bad.scm"            -- "$DETECT_TOOL" --catalog "$tmp/cat_bad.json" --fx 600 --input "$tmp/frames"
expect 1 "no model files"     -- "$DETECT_TOOL" --catalog "$tmp/empty" --fx 600 --input "$tmp/frames"
expect 2 "excludes"           -- "$BUILD_TOOL" --catalog "$tmp/cat_bad.json" --out "$tmp/m.scm"
expect 2 "--jobs"             -- "$BUILD_TOOL" --images "$tmp/empty" --jobs 2 --out "$tmp/m.scm"
expect 1 "has no \"images\""  -- "$BUILD_TOOL" --catalog "$tmp/cat_bad.json"
expect 2 "not an object of"   -- "$BUILD_TOOL" --catalog "$tmp/cat_bad.json" --only nobody
expect 1 "1 with a problem"   -- "$INFO_TOOL" --catalog "$tmp/cat_bad.json"
# --only builds the objects it names and no other (both fail here: no
# photos); the table lists only them.
printf '{"objects": [{"name": "a", "model": "a.scm", "images": "empty"}, {"name": "b", "model": "b.scm", "images": "empty"}, {"name": "c", "model": "c.scm", "images": "empty"}]}' > "$tmp/cat_abc.json"
only_out=$("$BUILD_TOOL" --catalog "$tmp/cat_abc.json" --only a 2>/dev/null); only_rc=$?
if [ "$only_rc" -ne 1 ] || ! grep -q '^| a | failed' <<<"$only_out" || grep -q '^| [bc] ' <<<"$only_out"; then
  echo "FAIL: scm-build --catalog --only a (rc $only_rc):"; echo "$only_out"; failures=$((failures + 1))
else
  passed=$((passed + 1))
fi
[ -e "$tmp/a.scm" ] && { echo "FAIL: a failed catalog build left a model"; failures=$((failures + 1)); }
expect 2 "excludes"           -- "$INFO_TOOL" "$tmp/bad.scm" --catalog "$tmp/cat_bad.json"
[ -f "$tmp/frames/scene.json" ] && [ -f "$tmp/frames/camera.yaml" ] && [ -f "$tmp/frames/frame_0002.png" ] ||
  { echo "FAIL: scm-synth frames wrote no scene"; failures=$((failures + 1)); }
expect 2 ""                   -- "$SYNTH_TOOL" frames --out "$tmp/x" --occlusions 2
# Stereo: the rig is the frames' camera, and it needs right frames.
expect 0 "frames"             -- "$SYNTH_TOOL" frames --out "$tmp/stereo" --count 1 --stereo-baseline 60
[ -f "$tmp/stereo/stereo.yaml" ] && [ -f "$tmp/stereo/right/frame_0000.png" ] ||
  { echo "FAIL: scm-synth frames --stereo-baseline wrote no rig or right frame"; failures=$((failures + 1)); }
expect 2 "without --camera"   -- "$DETECT_TOOL" --model "$tmp/bad.scm" --stereo "$tmp/stereo/stereo.yaml" --right "$tmp/stereo/right" --camera "$tmp/stereo/camera.yaml" --input "$tmp/stereo"
expect 2 "--right DIR or --side-by-side" -- "$DETECT_TOOL" --model "$tmp/bad.scm" --stereo "$tmp/stereo/stereo.yaml" --input "$tmp/stereo"
expect 2 "--right"            -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --right "$tmp/stereo/right" --input "$tmp/stereo"
expect 2 "excludes"           -- "$DETECT_TOOL" --model "$tmp/bad.scm" --stereo "$tmp/stereo/stereo.yaml" --right "$tmp/stereo/right" --side-by-side --input "$tmp/stereo"
expect 2 ""                   -- "$SYNTH_TOOL"

expect 2 "--model"            -- "$DETECT_TOOL"
expect 2 "--camera"           -- "$DETECT_TOOL" --model "$tmp/bad.scm" --input "$tmp/frames"
expect 1 "bad.scm: "          -- "$DETECT_TOOL" --model "$tmp/bad.scm" --fx 600 --input "$tmp/frames"
expect 1 "not found"          -- "$DETECT_TOOL" --model "$tmp/none.scm" --fx 600 --input "$tmp/frames"
# An output that is an input is refused (exit 2, both named), by file
# identity, not by name; the input is untouched.
cp "$tmp/bad.scm" "$tmp/model_copy.scm"
sum_before=$(cat "$tmp/frames"/*.png "$tmp/model_copy.scm" | md5sum)
expect 2 "is the input"       -- "$DETECT_TOOL" --model "$tmp/model_copy.scm" --fx 600 --input "$tmp/frames" --jsonl "$tmp/./model_copy.scm"
expect 2 "is the input"       -- "$DETECT_TOOL" --model "$tmp/model_copy.scm" --fx 600 --input "$tmp/frames" --overlay "$tmp/frames/."
ln -s "$tmp/frames" "$tmp/frames_link"
expect 2 "is the input"       -- "$DETECT_TOOL" --model "$tmp/model_copy.scm" --fx 600 --input "$tmp/frames" --overlay "$tmp/frames_link"
expect 2 "frame_0001.png"     -- "$DETECT_TOOL" --model "$tmp/model_copy.scm" --fx 600 --input "$tmp/frames" --bop "$tmp/frames/frame_0001.png"
expect 2 "is the input"       -- "$DETECT_TOOL" --model "$tmp/model_copy.scm" --camera "$tmp/frames/camera.yaml" --input "$tmp/frames" --jsonl "$tmp/frames/camera.yaml"
[ "$(cat "$tmp/frames"/*.png "$tmp/model_copy.scm" | md5sum)" = "$sum_before" ] ||
  { echo "FAIL: an output replaced an input"; failures=$((failures + 1)); }
expect 2 ""                   -- "$EVAL_TOOL"
expect 0 "--detections"       -- "$EVAL_TOOL" --help
expect 2 "--no-align"         -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --model "$tmp/bad.scm" --detections "$tmp/frames/scene.json"
expect 2 "--max-rotation"     -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$tmp/bad.scm" --detections "$tmp/frames/scene.json" --max-rotation inf

# The board: scm-board, scm-build --board, scm-synth --board.
expect 0 "print at 100%"      -- "$BOARD_TOOL" --out "$tmp/board.png"
[ -s "$tmp/board.png" ] && grep -q "type: charuco" "$tmp/board.yaml" ||
  { echo "FAIL: scm-board wrote no board"; failures=$((failures + 1)); }
expect 1 "already exists"     -- "$BOARD_TOOL" --out "$tmp/board.png"
expect 2 ".png"               -- "$BOARD_TOOL" --out "$tmp/board.jpg"
expect 2 "marker_mm"          -- "$BOARD_TOOL" --out "$tmp/b2.png" --marker-mm 40
expect 2 ""                   -- "$BOARD_TOOL" --out "$tmp/b2.png" --dictionary DICT_9X9_1
expect 2 "do not fit"         -- "$BOARD_TOOL" --out "$tmp/b2.png" --squares 20,20 --dictionary DICT_4X4_50
expect 1 "not a board file"   -- "$BUILD_TOOL" --images "$tmp/empty" --board "$tmp/frames/scene.json" --out "$tmp/m.scm"
expect 2 "--from-colmap"      -- "$BUILD_TOOL" --from-colmap "$tmp/empty" --board "$tmp/board.yaml" --out "$tmp/m.scm"
expect 2 "sets the scale"     -- "$BUILD_TOOL" --images "$tmp/empty" --board "$tmp/board.yaml" --object-size 100 --out "$tmp/m.scm"
expect 2 "one scale"          -- "$BUILD_TOOL" --images "$tmp/empty" --ring-radius 400 --object-size 100 --out "$tmp/m.scm"
expect 2 "--object-size"      -- "$BUILD_TOOL" --images "$tmp/empty" --object-size 0 --out "$tmp/m.scm"
expect 1 "not a board file"   -- "$SYNTH_TOOL" turntable --out "$tmp/tb" --views 2 --board "$tmp/frames/scene.json"
expect 0 "turntable"          -- "$SYNTH_TOOL" turntable --out "$tmp/tb" --views 2 --board "$tmp/board.yaml"
grep -q '"board"' "$tmp/tb/scene.json" || { echo "FAIL: scene.json lacks the board"; failures=$((failures + 1)); }

# Writes that fail are exit 1 with a message, in every tool; names that are
# not UTF-8 are written validly and losslessly. A valid model without points
# (from the fuzz seeds) runs the detector end to end.
"$SEEDS_TOOL" "$tmp/seeds" > /dev/null 2>&1
seed_model="$tmp/seeds/model/points_0.scm"
mkdir -p "$tmp/odd"
cp "$tmp/frames/frame_0000.png" "$tmp/odd/$(printf 'bad\xff\xfe.png')"
cp "$tmp/frames/frame_0001.png" "$tmp/odd/good.png"
expect 0 "2 frames"           -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/odd" --jsonl "$tmp/odd.jsonl"
[ "$(wc -l < "$tmp/odd.jsonl")" -eq 2 ] && iconv -f UTF-8 -t UTF-8 "$tmp/odd.jsonl" > /dev/null &&
  grep -qF '"frame_hex":"626164fffe2e706e67"' "$tmp/odd.jsonl" ||
  { echo "FAIL: a name that is not UTF-8 was not written validly and losslessly"; failures=$((failures + 1)); }
# (20 frames: the pipe closes long before the last line is written.)
mkdir -p "$tmp/many"
for i in $(seq -w 1 20); do cp "$tmp/frames/frame_0000.png" "$tmp/many/f$i.png"; done
"$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/many" 2>"$tmp/pipe.err" | head -c 10 > /dev/null
rc=${PIPESTATUS[0]}
if [ "$rc" -ne 1 ] || ! grep -q "write failed" "$tmp/pipe.err"; then
  echo "FAIL: scm-detect into a closed pipe exited $rc: $(cat "$tmp/pipe.err")"; failures=$((failures + 1))
else passed=$((passed + 1)); fi
# A full disk: a private copy of /dev/full where one can be made (as root,
# so that a regression cannot replace the system's), else the system's when
# this user cannot replace it.
full="$tmp/full"
mknod -m 666 "$full" c 1 7 2>/dev/null || { [ "$(id -u)" -ne 0 ] && full=/dev/full || full=""; }
"$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --jsonl "$tmp/frames.jsonl" 2>/dev/null
if [ -n "$full" ] && [ -w "$full" ]; then
  expect 1 "write failed"       -- bash -c '"$0" "$1" > "$2"' "$INFO_TOOL" "$seed_model" "$full"
  expect 1 "write failed"       -- bash -c '"$0" --json "$1" > "$2"' "$INFO_TOOL" "$seed_model" "$full"
  expect 1 "write failed"       -- bash -c '"$0" --model "$1" --fx 600 --input "$2" > "$3"' "$DETECT_TOOL" "$seed_model" "$tmp/frames" "$full"
  expect 1 "$full"              -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --jsonl "$full"
  expect 1 "write failed"       -- bash -c '"$0" --truth "$1" --no-align --model "$2" --detections "$3" > "$4"' "$EVAL_TOOL" "$tmp/frames/scene.json" "$seed_model" "$tmp/frames.jsonl" "$full"
  expect 1 "$full"              -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/frames.jsonl" --per-frame "$full"
  [ -c "$full" ] || { echo "FAIL: $full was replaced"; failures=$((failures + 1)); }
fi
# A calibration of another aspect ratio is refused by both tools (the
# detector per frame, naming the sizes); one of another size is rescaled with
# a warning.
sed -e 's/^image_height: 480/image_height: 400/' "$tmp/frames/camera.yaml" > "$tmp/wide.yaml"
sed -e 's/^image_width: 640/image_width: 320/' -e 's/^image_height: 480/image_height: 240/' "$tmp/frames/camera.yaml" > "$tmp/half.yaml"
expect 0 "640x400"            -- "$DETECT_TOOL" --model "$seed_model" --camera "$tmp/wide.yaml" --input "$tmp/frames" --jsonl "$tmp/wide.jsonl"
[ "$(grep -c '"error":.*aspect' "$tmp/wide.jsonl")" -eq 3 ] ||
  { echo "FAIL: frames of another aspect ratio than the calibration were not refused"; failures=$((failures + 1)); }
expect 0 "rescaled"           -- "$DETECT_TOOL" --model "$seed_model" --camera "$tmp/half.yaml" --input "$tmp/frames" --jsonl "$tmp/half.jsonl"
expect 1 "640x400"            -- "$BUILD_TOOL" --images "$tmp/frames" --camera "$tmp/wide.yaml" --out "$tmp/m.scm" --workspace "$tmp/ws_wide"
[ -e "$tmp/ws_wide/database.db" ] && { echo "FAIL: the builder worked before refusing the calibration"; failures=$((failures + 1)); }
# --bop needs each model's object id and millimetres: refused without them
# (exit 2, saying what to give); the scene id from a BOP folder name.
expect 2 "--obj-id points_0=ID" -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --bop "$tmp/r.csv"
expect 2 "--bop-mm-per-unit"  -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --bop "$tmp/r.csv" --obj-id seed=4
mkdir -p "$tmp/bop/000048/rgb" && cp "$tmp/frames/frame_0000.png" "$tmp/bop/000048/rgb/000039.png"
expect 0 "scene_id 48"        -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/bop/000048/rgb" --bop "$tmp/r.csv" --obj-id seed=4 --bop-mm-per-unit 10
[ "$(cat "$tmp/r.csv")" = "scene_id,im_id,obj_id,score,R,t,time" ] ||
  { echo "FAIL: a BOP file without estimates is not the header alone"; failures=$((failures + 1)); }
# Detection lines that match no truth frame (a video's numbered frames) are
# an error, not an all-zero table; --frame-names or --in-truth-order maps them.
sed -e 's/"frame":"frame_000\([0-9]\)\.png"/"frame":"\1"/' "$tmp/frames.jsonl" > "$tmp/video.jsonl"
expect 1 "--frame-names"      -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/video.jsonl"
expect 0 "| total | 3 |"    -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/video.jsonl" --in-truth-order
printf 'frame_0000.png\nframe_0001.png\nframe_0002.png\n' > "$tmp/names.txt"
expect 0 "| total | 3 |"    -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/video.jsonl" --frame-names "$tmp/names.txt"
printf 'frame_0000.png\n' > "$tmp/short.txt"
expect 1 "1 frame names for 3" -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/video.jsonl" --frame-names "$tmp/short.txt"
# --per-frame onto a FIFO is written through it; onto a link, to its target.
mkfifo "$tmp/per_frame.fifo"
timeout 30 cat "$tmp/per_frame.fifo" > "$tmp/fifo.out" &   # bounded: a writer that replaced the FIFO never opens it
expect 0 ""                   -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/frames.jsonl" --per-frame "$tmp/per_frame.fifo"
wait
[ -p "$tmp/per_frame.fifo" ] && grep -q "^frame" "$tmp/fifo.out" ||
  { echo "FAIL: --per-frame replaced a FIFO or wrote nothing through it"; failures=$((failures + 1)); }
echo old > "$tmp/real.csv"; ln -s real.csv "$tmp/link.csv"
expect 0 ""                   -- "$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/frames.jsonl" --per-frame "$tmp/link.csv"
[ -L "$tmp/link.csv" ] && grep -q "^frame" "$tmp/real.csv" ||
  { echo "FAIL: --per-frame replaced a link instead of its target"; failures=$((failures + 1)); }
# A C1 control character (U+009B, CSI) from a file never reaches the terminal.
printf 'x\xc2\x9b2J' > "$tmp/$(printf 'c1\xc2\x9b2J.scm')"
out=$("$INFO_TOOL" "$tmp/$(printf 'c1\xc2\x9b2J.scm')" 2>&1)
if grep -q "$(printf '\xc2\x9b')" <<<"$out" || ! grep -qF 'c1\xc2\x9b2J.scm' <<<"$out"; then
  echo "FAIL: a C1 control reached the terminal: $out"; failures=$((failures + 1))
else passed=$((passed + 1)); fi

# An overlay path with an extension that is no overlay format is refused,
# not made a folder.
expect 2 "x.gif"              -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --overlay "$tmp/x.gif"
[ -e "$tmp/x.gif" ] && { echo "FAIL: --overlay x.gif made a folder"; failures=$((failures + 1)); }
expect 0 "3 frames"           -- "$DETECT_TOOL" --model "$seed_model" --fx 600 --input "$tmp/frames" --overlay "$tmp/runs/2024.05" --jsonl "$tmp/dotted.jsonl"
[ -f "$tmp/runs/2024.05/frame_0000.png" ] || { echo "FAIL: a dotted overlay folder was not written"; failures=$((failures + 1)); }
# --per-frame /dev/stdout goes to standard output with the table, not lost.
out=$("$EVAL_TOOL" --truth "$tmp/frames/scene.json" --no-align --model "$seed_model" --detections "$tmp/frames.jsonl" --per-frame /dev/stdout 2>&1)
if grep -q "^frame," <<<"$out" && grep -q "| total |" <<<"$out"; then passed=$((passed + 1));
else echo "FAIL: --per-frame /dev/stdout lost output: $out" | head -5; failures=$((failures + 1)); fi
# scm-calibration writes the file the other tools read (README's example).
expect 0 "800x600, fx 1441.6" -- "$CALIB_TOOL" --width 800 --height 600 --fx 1441.6 --out "$tmp/c.yaml"
expect 0 "cx 399.5 cy 299.5"  -- "$CALIB_TOOL" --show "$tmp/c.yaml"
expect 1 "already exists"     -- "$CALIB_TOOL" --width 800 --height 600 --fx 1441.6 --out "$tmp/c.yaml"
expect 2 "--height"           -- "$CALIB_TOOL" --fx 1441.6 --out "$tmp/c2.yaml"
expect 2 ".yaml"              -- "$CALIB_TOOL" --width 800 --height 600 --fx 1441.6 --out "$tmp/c.txt"
printf '# COLMAP\n1 SIMPLE_RADIAL 640 480 600 320 240 -0.02\n' > "$tmp/cameras.txt"
expect 0 "cx 319.5 cy 239.5"  -- "$CALIB_TOOL" --from-colmap "$tmp/cameras.txt" --out "$tmp/colmap.yaml"
expect 0 "2 frames"           -- "$DETECT_TOOL" --model "$seed_model" --camera "$tmp/colmap.yaml" --input "$tmp/odd" --jsonl "$tmp/calib.jsonl"
printf '1 FISHEYE 640 480 600 320 240\n' > "$tmp/fisheye.txt"
expect 1 "fisheye.txt:1"      -- "$CALIB_TOOL" --from-colmap "$tmp/fisheye.txt" --out "$tmp/f.yaml"
[ -e "$tmp/f.yaml" ] && { echo "FAIL: a failed conversion left a file"; failures=$((failures + 1)); }

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
