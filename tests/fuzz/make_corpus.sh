#!/usr/bin/env bash
# (Re)makes the seed corpus of every fuzz target into tests/fuzz/corpus/<target>/ from inputs the
# project makes itself (a tube model, a tiny synthetic capture and its fit) and a few hand-written
# files. Run it after a format changes; the fuzzers grow their own corpora from these.
#   tests/fuzz/make_corpus.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../../build}
scape=$build/tools/scape
out=$here/corpus
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sep=$'\n--8<--\n'
rm -rf "$out"
mkdir -p "$out"/{rig_json,rig_opencv,rig_text,model,mask,request,capture,bvh,mesh,fit_json}

"$scape" tube-model --out "$out/model/tube_small.scape" --rings 4 --segments 4 --parts 2 \
  --betas 1 > /dev/null
"$scape" tube-model --out "$tmp/tube.scape" --rings 12 --segments 10 --parts 3 --betas 3 > /dev/null
"$scape" synth --model "$tmp/tube.scape" --motion random --frames 2 --width 32 --height 24 \
  --camera-height 1.0 --target-height 0.5 --fov 50 --out "$tmp/cap" > /dev/null
"$scape" --log-level warn fit --model "$tmp/tube.scape" --capture "$tmp/cap" --out "$tmp/fit" \
  --particles 20 --layers 3 --track-particles 10 --track-layers 2 > /dev/null

cp "$tmp/cap/rig.json" "$out/rig_json/rig.json"
printf '{"cameras": [{"name": "c", "width": 4, "height": 3, "K": [1,0,2,0,1,1,0,0,1], "dist": [0,0,0,0,0], "R": [1,0,0,0,1,0,0,0,1], "t": [0,0,1]}]}' \
  > "$out/rig_json/one_camera.json"
cat > "$tmp/intri.yml" <<'YML'
%YAML:1.0
---
names:
   - "cam00"
K_cam00: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 40., 0., 16., 0., 40., 12., 0., 0., 1. ]
dist_cam00: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
H_cam00: 24
W_cam00: 32
YML
cat > "$tmp/extri.yml" <<'YML'
%YAML:1.0
---
names:
   - "cam00"
R_cam00: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
T_cam00: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 3. ]
YML
{ cat "$tmp/intri.yml"; printf '%s' "$sep"; cat "$tmp/extri.yml"; } > "$out/rig_opencv/pair.txt"
printf '\x00cam0 40 0 16 0 0 40 12 0 0 0 1 3\ncam1 40 0 16 0 40 12 0 0 1 1 0 0 0 1 0 0 0 1 0 0 3\n' \
  > "$out/rig_text/projection.txt"
printf '\x01[cam_01]\nname = "cam_01"\nsize = [32.0, 24.0]\nmatrix = [[40.0, 0.0, 16.0], [0.0, 40.0, 12.0], [0.0, 0.0, 1.0]]\ndistortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, 0.0]\ntranslation = [0.0, 0.0, 3.0]\nfisheye = false\n\n[metadata]\nadjusted = false\n' \
  > "$out/rig_text/calib.toml"
cp "$tmp/cap/frames/000000/cam00.png" "$out/mask/cam00.png"
cp "$tmp/cap/frames/000001/cam02.png" "$out/mask/cam02.png"
{ cat "$tmp/cap/rig.json"; printf '%s' "$sep"; cat "$tmp/cap/ground_truth.json"; printf '%s' "$sep";
  cat "$tmp/cap/frames/000000/cam00.png"; printf '%s' "$sep"; cat "$tmp/cap/frames/000001/cam01.png"; } \
  > "$out/capture/capture.txt"
cp "$tmp/fit/motion.bvh" "$out/bvh/motion.bvh"
{ printf '\x01'; cat "$tmp/fit/meshes/000000.ply"; } > "$out/mesh/binary.ply"
printf '\x00v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 2 4 3\n' > "$out/mesh/quad.obj"
printf '\x01ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
  > "$out/mesh/ascii.ply"
head -1 "$tmp/fit/frames.jsonl" > "$out/fit_json/frame.json"
printf '{"betas": [0.5], "body_pose": [], "global_orient": [0, 0, 0.1], "transl": [0, 0, 1]}' \
  > "$out/fit_json/body.json"
# A FitRequest of the capture's two frames, through the Python stubs the build generated.
PYTHONPATH=$build/client/python/gen /usr/bin/python3 - "$tmp/cap" "$out/request/fit_request.bin" <<'PY'
import json, os, sys
from scape.v1 import fitting_service_pb2 as pb
cap, out = sys.argv[1:3]
rig = json.load(open(os.path.join(cap, "rig.json")))
r = pb.FitRequest()
for c in rig["cameras"]:
    m = r.rig.cameras.add()
    m.name, m.width, m.height = c["name"], c["width"], c["height"]
    m.K.extend(c["K"]); m.R.extend(c["R"]); m.t.extend(c["t"]); m.dist.extend(c.get("dist", []))
r.options.cold.particles = 20
r.start.transl.extend([0, 0, 0.1])
for i, f in enumerate(sorted(os.listdir(os.path.join(cap, "frames")))):
    frame = r.frames.add()
    frame.index, frame.timestamp_s = i, i / 30
    for png in sorted(os.listdir(os.path.join(cap, "frames", f))):
        frame.views[png[:-4]] = open(os.path.join(cap, "frames", f, png), "rb").read()
open(out, "wb").write(r.SerializeToString())
PY
echo "make_corpus.sh: $(find "$out" -type f | wc -l) seeds, $(du -sh "$out" | cut -f1)"
