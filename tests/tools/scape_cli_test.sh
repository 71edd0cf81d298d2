#!/usr/bin/env bash
# End-to-end check of the `scape` tool: write a tube model, inspect it, synthesize a posed body.
set -euo pipefail
scape=${1:?usage: scape_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$scape" tube-model --out "$dir/m.scape" --rings 30 --segments 20 --parts 4 --betas 3 > "$dir/tube.json"
grep -q '"vertices": 602' "$dir/tube.json"
"$scape" info --model "$dir/m.scape" > "$dir/info.json"
grep -q '"pose_dofs": 9' "$dir/info.json"
"$scape" synthesize --model "$dir/m.scape" --random-pose 3 --betas 1,-1 --out "$dir/body.ply" > "$dir/body.json"
grep -q '"vertices": 602' "$dir/body.json"
test -s "$dir/body.ply"
head -c 3 "$dir/body.ply" | grep -q ply
# Bad input: a clear message and a non-zero exit.
if "$scape" synthesize --model "$dir/m.scape" --body-pose 1,2 2> "$dir/err.txt"; then
  echo "expected failure for a short body_pose"; exit 1
fi
grep -q 'body_pose has 2 values' "$dir/err.txt"
if "$scape" info --model "$dir/nothing.scape" 2> "$dir/err2.txt"; then echo "expected failure"; exit 1; fi
grep -q 'nothing.scape: cannot open' "$dir/err2.txt"
# Databases, learning and previews: a small procedural database through a folder.
"$scape" database --source procedural --poses 12 --subjects 10 --out "$dir/db" > "$dir/db.json"
grep -q '"pose_meshes": 12' "$dir/db.json"
test -s "$dir/db/database.json" && test -s "$dir/db/shape/0009.ply"
"$scape" learn --database "$dir/db" --out "$dir/learned.scape" --report "$dir/report.json" \
  --holdout-every 4 > /dev/null 2> "$dir/learn.log"
for key in heldout_pose_vertex_error_mm heldout_shape_vertex_error_mm baseline_pose_vertex_error_mm \
  components seconds; do
  grep -q "\"$key\"" "$dir/report.json" || { echo "report lacks $key"; exit 1; }
done
grep -q 'shape deformations' "$dir/learn.log"  # progress on the terminal
"$scape" info --model "$dir/learned.scape" > "$dir/learned_info.json"
grep -q '"pose_dofs": 32' "$dir/learned_info.json"
# Each DOF is listed as body_pose names it, with its axis in the body frame and its limits.
python3 - "$dir/learned_info.json" <<'PY'
import json, sys
info = json.load(open(sys.argv[1]))
dofs = [d for j in info["joints"] for d in j["dofs"]]
assert [d["index"] for d in dofs] == list(range(32)), dofs
knee = next(d for d in dofs if d["name"] == "l_shin.x")
assert knee["axis"] == [1.0, 0.0, 0.0] and knee["min_deg"] < knee["max_deg"] <= 0.0 + 1e-9, knee
assert all(abs(sum(a * a for a in d["axis"]) - 1) < 1e-9 for d in dofs), dofs
PY
"$scape" synthesize --model "$dir/learned.scape" --betas 1 --out "$dir/learned.ply" > /dev/null
# Intuitive shape controls, learned with the model: a body asked for by its height and weight
# measures so; bad requests are named.
python3 - "$dir/learned_info.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["controls"]
assert set(c) == {"height", "weight", "arm_length", "leg_length", "shoulder_width", "chest_girth",
                  "waist_girth", "hip_girth"}, c
assert c["weight"]["unit"] == "kg" and 1.4 < c["height"]["mean"] < 2.0, c
PY
height=$(python3 -c 'import json,sys; c=json.load(open(sys.argv[1]))["controls"]; print(round(c["height"]["mean"] + 1.5 * c["height"]["stddev"], 3))' "$dir/learned_info.json")
"$scape" synthesize --model "$dir/learned.scape" --measure "height=$height" --out "$dir/tall.ply" \
  > "$dir/tall.json"
python3 - "$dir/tall.json" "$height" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
h = d["controls"]["height"]
assert h["given"] and abs(h["measured"] - float(sys.argv[2])) < 0.005, h
assert not d["controls"]["weight"]["given"] and d["control_map"] == "part_restricted", d
PY
if "$scape" synthesize --model "$dir/learned.scape" --measure shoe=44 2> "$dir/err5.txt"; then
  echo "expected failure"; exit 1
fi
grep -q "'shoe' is not a control" "$dir/err5.txt"
if "$scape" synthesize --model "$dir/learned.scape" --measure height=3.2 2> "$dir/err6.txt"; then
  echo "expected failure"; exit 1
fi
grep -q "height = 3.2 m is outside what the model can make" "$dir/err6.txt"
if "$scape" synthesize --model "$dir/m.scape" --measure height=1.8 2> "$dir/err7.txt"; then
  echo "expected failure"; exit 1
fi
grep -q "the model has none" "$dir/err7.txt"
if "$scape" controls --model "$dir/m.scape" --out "$dir/mc.scape" 2> "$dir/err8.txt"; then
  echo "expected failure"; exit 1
fi
grep -q "m.scape: shape controls: part .* is not one of the human skeleton's" "$dir/err8.txt"
if "$scape" learn --database "$dir/db" --out "$dir/few.scape" --control-samples 5 2> "$dir/err9.txt"; then
  echo "expected failure"; exit 1
fi
grep -q -- "--control-samples: shape controls: samples must be >= 32" "$dir/err9.txt"
"$scape" controls --model "$dir/learned.scape" --out "$dir/relearned.scape" --samples 64 > "$dir/controls.json"
grep -q '"control_samples": 64' "$dir/controls.json"
test -s "$dir/relearned.scape"
"$scape" preview --mesh "$dir/learned.ply" --parts "$dir/learned.scape" --out "$dir/p.png" > /dev/null
head -c 4 "$dir/p.png" | grep -q PNG
"$scape" bench eval --model "$dir/learned.scape" --seconds 0.2 --threads 1 --out "$dir/eval.json" \
  > /dev/null 2>&1
grep -q '"evaluations_per_second"' "$dir/eval.json"
if "$scape" learn --source nothing --out "$dir/x.scape" 2> "$dir/err3.txt"; then echo "expected failure"; exit 1; fi
grep -q 'not a generator' "$dir/err3.txt"
if "$scape" learn --database "$dir/none" --out "$dir/x.scape" 2> "$dir/err4.txt"; then echo "expected failure"; exit 1; fi
grep -q 'database.json' "$dir/err4.txt"
echo "scape_cli: ok"
