#!/usr/bin/env bash
# End-to-end check of `scape register scan` and `scape database add`: a body of a small procedural
# model, turned and written as a scan in millimetres with +Y up, registered back into the model's
# correspondence and added to the database the model was learned from; bad input gets a message
# naming what is wrong.
set -euo pipefail
scape=${1:?usage: register_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$scape" database --source procedural --poses 12 --subjects 10 --out "$dir/db" > /dev/null
"$scape" learn --database "$dir/db" --out "$dir/m.scape" --components 4 > /dev/null 2>&1
vertices=$("$scape" info --model "$dir/m.scape" | python3 -c 'import json,sys; print(json.load(sys.stdin)["vertices"])')
"$scape" synthesize --model "$dir/m.scape" --betas 0.8,-0.5 --global-orient 0,0,2 \
  --out "$dir/body.obj" > /dev/null
# The scan: millimetres, file axes (y, z, x) of the model's (x, y, z): +Y up.
python3 - "$dir/body.obj" "$dir/scan_mm.obj" <<'PY'
import sys
out = open(sys.argv[2], "w")
for line in open(sys.argv[1]):
    if line.startswith("v "):
        x, y, z = (float(t) for t in line.split()[1:4])
        out.write("v %.4f %.4f %.4f\n" % (1000 * y, 1000 * z, 1000 * x))
    elif line.startswith("f "):
        out.write(line)
PY
# Millimetres without a unit: refused, naming the file and the unit.
if "$scape" register scan --model "$dir/m.scape" --scan "$dir/scan_mm.obj" --up y \
    --out "$dir/r" 2> "$dir/err.txt"; then
  echo "expected failure for a scan in millimetres without --unit"; exit 1
fi
grep -q 'scan_mm.obj' "$dir/err.txt" && grep -q 'give its unit' "$dir/err.txt"
"$scape" register scan --model "$dir/m.scape" --scan "$dir/scan_mm.obj" --unit mm --up y \
  --betas 4 --out "$dir/r" > "$dir/r.json"
for f in registered.ply model_fit.ply distance.csv registration.png registration.json; do
  test -s "$dir/r/$f" || { echo "missing $f"; exit 1; }
done
head -c 4 "$dir/r/registration.png" | grep -q PNG
python3 - "$dir/r/registration.json" "$dir/r/distance.csv" "$vertices" <<'PY'
import csv, json, sys
r = json.load(open(sys.argv[1]))
n = int(sys.argv[3])
assert r["vertices"] == n, (r["vertices"], n)
assert r["distance_mean_mm"] < 3.0, r
assert r["matched_fraction"] > 0.9, r
assert abs(r["heading_deg"] - 120) < 1e-6, r  # the start nearest the body's 115 degrees
rows = list(csv.DictReader(open(sys.argv[2])))
assert len(rows) == n and set(rows[0]) == {"vertex", "distance_mm", "matched"}, rows[0]
PY
# A unit given wrong (1 m per unit for millimetres) leaves no overlap: refused, naming the scan.
if "$scape" register scan --model "$dir/m.scape" --scan "$dir/scan_mm.obj" --unit 1 --up y \
    --out "$dir/r3" 2> "$dir/err6.txt"; then
  echo "expected failure for a scan 1000 times too large"; exit 1
fi
grep -q 'scan_mm.obj: the scan and the model do not overlap' "$dir/err6.txt"
# Landmarks out of range name the entry.
echo '{"landmarks": [{"source_vertex": 50000, "target_vertex": 1}]}' > "$dir/lm.json"
if "$scape" register scan --model "$dir/m.scape" --scan "$dir/scan_mm.obj" --unit mm --up y \
    --landmarks "$dir/lm.json" --out "$dir/r2" 2> "$dir/err2.txt"; then
  echo "expected failure for a landmark out of range"; exit 1
fi
grep -q 'landmark 0: source_vertex 50000' "$dir/err2.txt"
# `register` without a subcommand still needs its capture.
if "$scape" register --out "$dir/x" 2> "$dir/err3.txt"; then echo "expected failure"; exit 1; fi
grep -q -- '--capture and --out are required' "$dir/err3.txt"

# database add: the registered scan goes into the database (aligned onto the template); a mesh of
# another template does not, nor the same subject and pose twice.
"$scape" database add --database "$dir/db" --mesh "$dir/r/registered.ply" --subject scan_01 \
  > "$dir/add.json"
grep -q '"shape_meshes": 11' "$dir/add.json"
test -s "$dir/db/shape/scan_01_rest.ply"
"$scape" tube-model --out "$dir/tube.scape" --rings 30 --segments 16 --parts 3 --betas 3 > /dev/null
"$scape" synthesize --model "$dir/tube.scape" --out "$dir/tube.obj" > /dev/null
if "$scape" database add --database "$dir/db" --mesh "$dir/tube.obj" --subject tube \
    2> "$dir/err4.txt"; then echo "expected failure for another topology"; exit 1; fi
grep -q 'not in the correspondence' "$dir/err4.txt"
if "$scape" database add --database "$dir/db" --mesh "$dir/r/registered.ply" --subject scan_01 \
    2> "$dir/err5.txt"; then echo "expected failure for a duplicate"; exit 1; fi
grep -q 'already holds' "$dir/err5.txt"
echo "register_cli: ok"
