#!/usr/bin/env bash
# `scape bench register --quick` on MakeHuman (../shared/makehuman): the keys the benchmark
# promises, and that the kinematic consensus beats the pairwise registrations overall and on the
# large posture differences while staying above the floor (a target's own body registered to it);
# the shape controls meet their requests and keep a leg-length change out of the head, chest and
# arms better than the unrestricted map; the holes' fill stays near the true surface.
# Skips (exit 77, which ctest reports as skipped), saying so, without the MakeHuman data.
set -euo pipefail
scape=${1:?usage: bench_register_cli_test.sh PATH_TO_SCAPE SHARED_DIR}
shared=${2:?usage: bench_register_cli_test.sh PATH_TO_SCAPE SHARED_DIR}
if [ ! -d "$shared/makehuman" ]; then
  echo "bench_register_cli: skipped: MakeHuman data not found at $shared/makehuman"
  exit 77
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$scape" --log-level warn bench register --quick --makehuman-data "$shared/makehuman" \
  --out "$dir/b" > /dev/null 2> "$dir/bench.log" || { cat "$dir/bench.log"; exit 1; }
test -s "$dir/b/best_pair.png" && test -s "$dir/b/worst_pair.png"
test -s "$dir/b/controls.png" && test -s "$dir/b/holes.png"
python3 - "$dir/b/bench_register.json" <<'PY'
import json, sys
b = json.load(open(sys.argv[1]))
for key in ("correspondence_error_mm", "correspondence_error_p95_mm",
            "pairwise_correspondence_error_mm", "large_posture_correspondence_error_mm",
            "large_posture_pairwise_correspondence_error_mm", "floor_correspondence_error_mm",
            "registration_seconds", "hole_fill_error_mm", "template_fill_error_mm",
            "control_length_error_mm", "control_girth_error_mm", "control_weight_error_kg",
            "control_leak_mm", "unrestricted_control_leak_mm"):
    assert key in b and b[key] > 0, (key, b.get(key))
assert b["control_length_error_mm"] <= 5 and b["control_girth_error_mm"] <= 10, b
assert b["control_weight_error_kg"] <= 1, b
assert b["control_leak_mm"] < b["unrestricted_control_leak_mm"], b
assert b["hole_fill_error_mm"] < 10, b
assert 5500 < b["target_vertices"] < 7500, b["target_vertices"]
assert b["correspondence_error_mm"] < b["pairwise_correspondence_error_mm"], b
assert b["large_posture_correspondence_error_mm"] < b["large_posture_pairwise_correspondence_error_mm"], b
assert b["floor_correspondence_error_mm"] < b["correspondence_error_mm"], b
assert b["correspondence_error_mm"] < 15, b["correspondence_error_mm"]
print("consensus %.2f mm, pairwise %.2f mm, floor %.2f mm" % (
    b["correspondence_error_mm"], b["pairwise_correspondence_error_mm"],
    b["floor_correspondence_error_mm"]))
PY
echo "bench_register_cli: ok"
