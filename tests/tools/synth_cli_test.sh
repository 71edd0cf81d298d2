#!/usr/bin/env bash
# End-to-end check of `scape synth`: captures from the procedural generator and from a learned
# model, overlays, and bad input (exit 2 with a message).
set -euo pipefail
scape=${1:?usage: synth_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

# PNG colour type (byte 25 of the file): 0 = greyscale, 2 = RGB.
png_colour_type() { od -An -tu1 -j25 -N1 "$1" | tr -d ' '; }
png_bit_depth() { od -An -tu1 -j24 -N1 "$1" | tr -d ' '; }

# 1. A small procedural-generator capture: 2 frames, 4 cameras (the default ring, 320x240).
"$scape" synth --generator procedural --subjects 1 --frames 2 --out "$dir/cap" \
  --dilate 1 --jitter 1 --blobs 1 --holes 1 --overlays > "$dir/cap.json"
grep -q '"frames": 2' "$dir/cap.json"
grep -q '"cameras": 4' "$dir/cap.json"
test -s "$dir/cap/rig.json"
for f in 000000 000001; do
  for c in cam00 cam01 cam02 cam03; do
    png="$dir/cap/frames/$f/$c.png"
    test -s "$png" || { echo "missing $png"; exit 1; }
    [ "$(png_colour_type "$png")" = 0 ] && [ "$(png_bit_depth "$png")" = 8 ] \
      || { echo "$png is not 8-bit greyscale"; exit 1; }
    [ "$(png_colour_type "$dir/cap/overlays/$f/$c.png")" = 2 ] || { echo "overlay not RGB"; exit 1; }
  done
  test -s "$dir/cap/gt/$f.ply"
done
gt="$dir/cap/ground_truth.json"
for key in '"template_vertices"' '"joints"' '"l_knee"\|"l_shin"' '"vertices_file": "gt/000001.ply"' \
  '"body_pose"' '"dropped_views"' '"source"'; do
  grep -q "$key" "$gt" || { echo "ground truth lacks $key"; exit 1; }
done
if grep -q '"betas"' "$gt"; then echo "generator ground truth should not claim betas"; exit 1; fi
# A second run into the same folder needs --overwrite.
if "$scape" synth --generator procedural --frames 1 --out "$dir/cap" 2> "$dir/err0.txt"; then
  echo "expected a refusal to overwrite"; exit 1
fi
grep -q 'overwrite' "$dir/err0.txt"

# 2. Overlays of any body over any capture: the ground-truth mesh over frame 1.
"$scape" synth overlay --capture "$dir/cap" --frame 1 --out "$dir/ov" > "$dir/ov.json"
grep -q '"precision"' "$dir/ov.json"
test -s "$dir/ov/cam03.png"
"$scape" synth overlay --capture "$dir/cap" --mesh "$dir/cap/gt/000000.ply" --frame 1 \
  --out "$dir/ov0" > /dev/null

# 3. A model-based capture: learn a tiny model, then a walk with a dropped view, and a params file.
"$scape" learn --source procedural --poses 12 --subjects 10 --out "$dir/m.scape" > /dev/null 2>&1
"$scape" synth --model "$dir/m.scape" --motion walk --frames 3 --drop-views cam01 \
  --out "$dir/walk" > "$dir/walk.json"
grep -q '"frames": 3' "$dir/walk.json"
test -s "$dir/walk/frames/000002/cam00.png"
test ! -e "$dir/walk/frames/000002/cam01.png"
grep -q '"betas"' "$dir/walk/ground_truth.json"
grep -q '"cam01"' "$dir/walk/ground_truth.json"
echo '[{"betas": [1.0], "transl": [0.2, 0, 0]}, {"body_pose": []}]' > "$dir/params.json"
"$scape" synth --model "$dir/m.scape" --params "$dir/params.json" --ring 3 --width 160 \
  --height 120 --out "$dir/params_cap" > "$dir/params_cap.json"
grep -q '"frames": 2' "$dir/params_cap.json"
grep -q '"cameras": 3' "$dir/params_cap.json"
"$scape" synth --model "$dir/m.scape" --motion random --frames 2 --rig "$dir/walk/rig.json" \
  --out "$dir/random" > /dev/null

# The ground-truth parameters reproduce a noise-free capture exactly.
if command -v python3 > /dev/null; then
  args=$(python3 -c "
import json, sys
p = json.load(open(sys.argv[1]))['frames'][1]['params']
j = lambda v: ','.join(repr(x) for x in v)
print(f\"--betas={j(p['betas'])} --body-pose={j(p['body_pose'])} --global-orient={j(p['global_orient'])} --transl={j(p['transl'])}\")
" "$dir/walk/ground_truth.json")
  "$scape" synthesize --model "$dir/m.scape" $args --out "$dir/re.ply" > /dev/null
  "$scape" synth overlay --capture "$dir/walk" --frame 1 --mesh "$dir/re.ply" --out "$dir/reov" \
    > "$dir/reov.json"
  [ "$(grep -c '"precision": 1.0' "$dir/reov.json")" = 3 ] || { cat "$dir/reov.json"; exit 1; }
fi
# A database source: one frame per mesh.
"$scape" database --source procedural --poses 2 --subjects 1 --out "$dir/db" > /dev/null
"$scape" synth --database "$dir/db" --frames 0 --out "$dir/dbcap" > "$dir/dbcap.json"
grep -q '"frames": 3' "$dir/dbcap.json"

# 4. Bad input: exit 2 and a message naming the problem.
expect_bad() {
  local pattern=$1; shift
  set +e
  "$scape" "$@" > /dev/null 2> "$dir/err.txt"
  local rc=$?
  set -e
  [ "$rc" = 2 ] || { echo "expected exit 2 from: $*  (got $rc)"; cat "$dir/err.txt"; exit 1; }
  grep -q "scape: error: .*$pattern" "$dir/err.txt" \
    || { echo "expected '$pattern' from: $*"; cat "$dir/err.txt"; exit 1; }
}
expect_bad 'not a generator' synth --generator nothing --out "$dir/x"
expect_bad 'exactly one source' synth --out "$dir/x"
expect_bad 'ring' synth --generator procedural --ring 0 --out "$dir/x"
expect_bad 'cam09' synth --model "$dir/m.scape" --drop-views cam09 --out "$dir/x"
expect_bad 'erode_px' synth --model "$dir/m.scape" --erode -1 --out "$dir/x"
expect_bad 'motion "dance"' synth --model "$dir/m.scape" --motion dance --out "$dir/x"
expect_bad 'body_pose' synth --model "$dir/m.scape" --params <(echo '[{"body_pose": [1, 2]}]') --out "$dir/x"
expect_bad 'rig.json' synth overlay --capture "$dir/none" --out "$dir/x"
cv_size_bad="$dir/walk/frames/000000/cam02.png"
cp "$dir/params_cap/frames/000000/cam00.png" "$cv_size_bad"  # 160x120 into a 320x240 camera
expect_bad 'cam02' synth overlay --capture "$dir/walk" --out "$dir/x"
echo "synth_cli: ok"
