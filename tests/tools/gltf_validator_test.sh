#!/usr/bin/env bash
# The animated glTF binary `scape fit` writes (motion.glb), checked by the Khronos glTF-Validator
# (tools/gltf_validator, installed by scripts/setup.sh from the npm registry): no error and no
# warning, one animation of morph targets over the model's vertices and faces; and the validator
# does catch a broken file. Skips (exit 77) with a message when node or the validator is absent.
set -euo pipefail
source "$(dirname "$0")/../testing/tube_capture.sh"
scape=${1:?usage: gltf_validator_test.sh PATH_TO_SCAPE SOURCE_DIR}
src=${2:?}
validate="$src/tools/gltf_validator/validate.js"
if ! command -v node > /dev/null || [[ ! -d $src/tools/gltf_validator/node_modules/gltf-validator ]]; then
  echo "gltf_validator_test: SKIP: no node or no validator in tools/gltf_validator (scripts/setup.sh installs it)"
  exit 77
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "gltf_validator_test: FAIL: $*" >&2; exit 1; }

tube_model "$scape" "$dir"
tube_capture "$scape" "$dir" cap 3
"$scape" --log-level warn fit --model "$dir/tube.scape" --capture "$dir/cap" --out "$dir/fit" \
  --particles 30 --layers 4 --track-particles 20 --track-layers 2 > /dev/null
"$scape" info --model "$dir/tube.scape" > "$dir/info.json"

node "$validate" "$dir/fit/motion.glb" > "$dir/report.json" || fail "the validator: $(cat "$dir/report.json")"
/usr/bin/python3 - "$dir/report.json" "$dir/info.json" <<'PY' || fail "report: $(cat "$dir/report.json")"
import json, sys
r, model = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert r["errors"] == 0 and r["warnings"] == 0, r["messages"]
i = r["info"]
assert i["version"] == "2.0" and i["generator"] == "scape", i
assert i["animationCount"] == 1 and i["hasMorphTargets"] and i["hasDefaultScene"], i
assert i["totalVertexCount"] == model["vertices"], (i, model["vertices"])
assert i["totalTriangleCount"] == model["faces"], (i, model["faces"])
print("gltf_validator_test: %s: %d vertices, %d triangles, 0 errors, 0 warnings (validator %s)"
      % ("motion.glb", i["totalVertexCount"], i["totalTriangleCount"], r["validator"]))
PY

# A file cut short: the validator reports it, and validate.js exits 1.
head -c 2000 "$dir/fit/motion.glb" > "$dir/cut.glb"
set +e; node "$validate" "$dir/cut.glb" > "$dir/cut.json"; code=$?; set -e
[[ $code -eq 1 ]] || fail "a cut glb: exit $code ($(cat "$dir/cut.json"))"
grep -q '"errors":[1-9]' "$dir/cut.json" || fail "a cut glb: no error reported: $(cat "$dir/cut.json")"
echo "gltf_validator_test: ok"
