#!/usr/bin/env bash
# End-to-end check of `scape analyze` on a small procedural database (one subject in several poses
# and several subjects at rest): the files it writes, the curves' properties, that the
# posture-invariant space's first component holds more of its variance than the standard one's
# (which the pose set's postures spread), and bad input.
set -euo pipefail
scape=${1:?usage: analyze_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

"$scape" database --source procedural --poses 4 --subjects 8 --out "$dir/db" > /dev/null
"$scape" --log-level warn analyze --database "$dir/db" --out "$dir/a" --components 4 \
  --specificity-samples 20 --scale-sources 4 --preview-components 1 > "$dir/printed.json"
for f in analysis.json compactness.png generalization.png specificity.png \
         components_posture_invariant.png components_standard.png mds_elbow.png; do
  [ -s "$dir/a/$f" ] || { echo "missing $f"; exit 1; }
done
python3 - "$dir/a/analysis.json" "$dir/printed.json" <<'PY'
import json, sys
a, printed = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert a["meshes"] == 12 and printed["meshes"] == 12, (a["meshes"], printed)
for name in ("posture_invariant", "standard"):
    s = a[name]
    c = s["compactness"]["value"]
    assert len(c) == 4 and all(0 < x <= 1 + 1e-12 for x in c), (name, c)
    assert all(c[k] >= c[k - 1] for k in range(1, 4)), (name, c)
    g = s["generalization"]["value"]
    assert all(x > 0 for x in g) and g[-1] < g[0], (name, g)
    assert all(x > 0 for x in s["specificity"]["value"]), (name, s["specificity"])
    assert all(e >= 0 for e in s["generalization"]["standard_error"]), name
    v = s["variances"]
    assert all(v[k] <= v[k - 1] for k in range(1, len(v))), (name, v)
# The standard space's first component is mostly the pose set's posture; the posture-invariant
# one's holds more of its space's variance.
assert a["posture_invariant"]["compactness"]["value"][0] > a["standard"]["compactness"]["value"][0], a
assert len(a["scales"]) == 12 and all(0.2 < s["scale_m"] < 1.5 for s in a["scales"]), a["scales"]
# Components 1..K reach 95 % of the variance somewhere in 1..K+1.
for name in ("posture_invariant", "standard"):
    assert 1 <= a[name]["components_95"] <= 5, (name, a[name]["components_95"])
# The subjects at rest appear once each: no posture spread to measure.
assert a["posture_spread_ratio"] is None and printed["posture_spread_ratio"] is None, a["posture_spread_ratio"]
# Each drawn component's largest joint angle between its -3 and +3 sigma bodies: the standard
# space's first one moves the pose set's joints far more than the posture-invariant one's.
pc = a["component_posture_change"]
assert len(pc["standard"]) == 1 and len(pc["posture_invariant"]) == 1, pc
assert all(0 <= c["largest_joint_angle_deg"] <= 180 for s in pc.values() for c in s), pc
assert pc["standard"][0]["largest_joint_angle_deg"] > pc["posture_invariant"][0]["largest_joint_angle_deg"], pc
PY

# Bad input: a database of too few meshes, and a missing one, exit 2 naming it.
"$scape" database --source procedural --poses 1 --subjects 1 --out "$dir/tiny" > /dev/null
set +e
"$scape" analyze --database "$dir/tiny" --out "$dir/b" 2> "$dir/e1"; rc1=$?
"$scape" analyze --database "$dir/nowhere" --out "$dir/b" 2> "$dir/e2"; rc2=$?
set -e
[ $rc1 -eq 2 ] && grep -q "needs at least 3 meshes, the database has 2" "$dir/e1" \
  || { echo "tiny database: rc $rc1: $(cat "$dir/e1")"; exit 1; }
[ $rc2 -ne 0 ] && grep -q "nowhere" "$dir/e2" \
  || { echo "missing database: rc $rc2: $(cat "$dir/e2")"; exit 1; }
echo "analyze_cli: ok"
