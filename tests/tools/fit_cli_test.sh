#!/usr/bin/env bash
# End-to-end check of `scape fit`, `scape evaluate` and `scape capture import` on a small learned
# model and a capture rendered from it: the output files, the accuracy against the ground truth,
# and bad input (exit 2 with a message naming it).
set -euo pipefail
scape=${1:?usage: fit_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

"$scape" learn --source procedural --poses 12 --subjects 10 --out "$dir/m.scape" > /dev/null 2>&1
"$scape" synth --model "$dir/m.scape" --motion walk --frames 2 --ring 4 --width 160 --height 120 \
  --out "$dir/cap" > /dev/null
search=(--particles 40 --layers 6 --track-particles 30 --track-layers 3 --betas 2 --refine-sweeps 1)
"$scape" --log-level warn fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/fit" \
  "${search[@]}" --cold-restarts 1 --report --format obj > "$dir/fit.json"
# --report: the page, with the overlays it implies; the animated glTF and the measurements' CSV.
grep -q 'id="chart-precision"' "$dir/fit/report.html"
test -s "$dir/fit/overlays/000000/cam00.png"
head -c 4 "$dir/fit/motion.glb" | grep -q glTF
head -1 "$dir/fit/measurements.csv" | grep -q '^frame,timestamp_s,height,'
[ "$(wc -l < "$dir/fit/measurements.csv")" -eq 3 ]
# What it prints is the summary it writes.
python3 - "$dir/fit.json" "$dir/fit/summary.json" "$dir/cap" "$dir/fit" <<'PY'
import json, sys
printed, written = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert printed == written, (printed, written)
assert written["capture"] == sys.argv[3] and written["out"] == sys.argv[4], written
assert written["frames"] == 2 and "failed_frames" not in written, written
PY

# The search is deterministic for a seed: the same fit again writes the same frames, timings
# aside; another --seed searches other particles.
strip_times() {
  python3 -c '
import json, sys
for line in open(sys.argv[1]):
    f = json.loads(line)
    f.pop("seconds")
    print(json.dumps(f, sort_keys=True))' "$1"
}
"$scape" --log-level warn fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/again" \
  "${search[@]}" --cold-restarts 1 --format obj --posture-invariant-shape 2 > /dev/null
# ... with the sequence's posture-invariant shape: its mesh, and its measurements near the fitted
# shape's own (the summary's, in the T-pose), spread over the frames.
[ -s "$dir/again/posture_invariant_shape.ply" ] || { echo "no posture_invariant_shape.ply"; exit 1; }
python3 - "$dir/again/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
p = s["posture_invariant_shape"]
assert p["frames"] == 2 and p["mesh"] == "posture_invariant_shape.ply", p
for name in ("height", "leg_length", "waist_girth", "hip_girth"):
    assert abs(p["measurements"][name] - s["measurements"][name]) < 0.03, (name, p, s["measurements"])
    assert 0 <= p["spread"][name] < 0.03, (name, p)
assert 0 <= p["variation_mm"] < 20 and p["seconds"] > 0, p
PY
[ "$(strip_times "$dir/fit/frames.jsonl")" = "$(strip_times "$dir/again/frames.jsonl")" ] \
  || { echo "the same fit twice differs"; exit 1; }
cmp -s "$dir/fit/meshes/000001.obj" "$dir/again/meshes/000001.obj" \
  || { echo "the same fit twice wrote different meshes"; exit 1; }
cmp -s "$dir/fit/motion.bvh" "$dir/again/motion.bvh" || { echo "different BVHs"; exit 1; }

# A height known in advance (the model's mean + 1 sd, not the subject's): every frame's shape keeps
# it; an unknown control is refused.
known=$("$scape" info --model "$dir/m.scape" | python3 -c 'import json,sys; c=json.load(sys.stdin)["controls"]["height"]; print(round(c["mean"] + c["stddev"], 3))')
"$scape" --log-level warn fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/known" \
  "${search[@]}" --cold-restarts 1 --known "height=$known" > /dev/null
python3 - "$dir/known/frames.jsonl" "$known" <<'PY'
import json, sys
for line in open(sys.argv[1]):
    h = json.loads(line)["measurements"]["height"]
    assert abs(h - float(sys.argv[2])) < 0.01, (h, sys.argv[2])
PY
if "$scape" fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/bad" --known shoe=44 \
    2> "$dir/known_err.txt"; then
  echo "expected failure for an unknown control"; exit 1
fi
grep -q "known: shape controls: 'shoe' is not a control" "$dir/known_err.txt"

# The cold frame alone (frame 0), fitted with more or less of the search: each part of it costs
# evaluations, and without kinematic jumps or with fewer headings the frame costs fewer.
mkdir -p "$dir/cap0/frames"
cp "$dir/cap/rig.json" "$dir/cap0/"
cp -r "$dir/cap/frames/000000" "$dir/cap0/frames/"
cold_fit() {  # cold_fit NAME FLAGS...: fits cap0 into $dir/cold_NAME
  local name=$1; shift
  "$scape" --log-level warn fit --model "$dir/m.scape" --capture "$dir/cap0" \
    --out "$dir/cold_$name" "${search[@]}" --format obj "$@" > /dev/null
}
cold_fit base --cold-restarts 1
cold_fit restarts --cold-restarts 2
cold_fit no_jumps --cold-restarts 1 --no-jumps
cold_fit one_round --cold-restarts 1 --jump-rounds 1
cold_fit headings --cold-restarts 1 --headings 2 --heading-branches 1
python3 - "$dir" <<'PY'
import json, sys
d = sys.argv[1]
def frame(name):
    lines = open(d + "/cold_" + name + "/frames.jsonl").read().splitlines()
    assert len(lines) == 1, (name, lines)
    return json.loads(lines[0])
base = frame("base")
assert not base["tracked"], base
# A second whole fit of the cold frame (its own seeds) searches as much again; the lower cost
# of the two wins.
restarts = frame("restarts")
assert restarts["evaluations"] > 1.5 * base["evaluations"], (restarts, base)
assert restarts["cost"] <= base["cost"] + 1e-12, (restarts["cost"], base["cost"])
# Jumps are tried after the search and kept only where they lower the cost.
no_jumps = frame("no_jumps")
assert no_jumps["evaluations"] < base["evaluations"], (no_jumps, base)
assert base["cost"] <= no_jumps["cost"] + 1e-12, (base["cost"], no_jumps["cost"])
# One round of jumps tries no more than two.
one_round = frame("one_round")
assert one_round["evaluations"] <= base["evaluations"], (one_round, base)
assert base["cost"] <= one_round["cost"] + 1e-12, (base["cost"], one_round["cost"])
# Fewer heading hypotheses through the first stages, fewer evaluations.
headings = frame("headings")
assert headings["evaluations"] < base["evaluations"], (headings, base)
for f in (base, restarts, no_jumps, one_round, headings):
    assert 0 < f["precision"] <= 1 and 0 < f["recall"] <= 1 and f["cost"] > 0, f
PY
test "$(wc -l < "$dir/fit/frames.jsonl")" -eq 2
for key in '"betas"' '"body_pose"' '"global_orient"' '"transl"' '"joints"' '"measurements"' \
  '"height"' '"views"' '"precision"' '"recall"' '"evaluations"' '"seconds"'; do
  grep -q "$key" "$dir/fit/frames.jsonl" || { echo "frames.jsonl lacks $key"; exit 1; }
done
test -s "$dir/fit/meshes/000001.obj"
test -s "$dir/fit/overlays/000000/cam03.png"
grep -q '^HIERARCHY' "$dir/fit/motion.bvh"
grep -q '^Frames: 2' "$dir/fit/motion.bvh"
grep -q '"mpjpe_mm"' "$dir/fit.json"
grep -q '"vertex_error_mm"' "$dir/fit/summary.json"
# The fit explains most of the silhouettes even with this small search.
python3 - "$dir/fit/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["precision"] > 0.6 and s["recall"] > 0.6, s
# Frame 1 is tracked from frame 0: the tracked-frame figures are that frame's own.
frames = [json.loads(l) for l in open(sys.argv[1].replace("summary.json", "frames.jsonl"))]
assert s["tracked_frames"] == 1 and frames[1]["tracked"] and not frames[0]["tracked"], s
assert s["evaluations_per_tracked_frame"] == frames[1]["evaluations"], s
assert abs(s["seconds_per_tracked_frame"] - frames[1]["seconds"]) < 1e-9, s
# The others were fitted cold: here frame 0 alone.
assert s["cold_frames"] == 1 and s["evaluations_per_cold_frame"] == frames[0]["evaluations"], s
assert abs(s["seconds_per_cold_frame"] - frames[0]["seconds"]) < 1e-9, s
# The capture's truth knows each frame's pose: the heading error and the flips are reported.
assert 0 <= s["accuracy"]["heading_error_deg"] <= 180 and s["accuracy"]["flips"] in (0, 1, 2), s
PY

# Evaluating the JSON lines again gives the same accuracy; rescored against the silhouettes, each
# body costs what the fit said it did, and a body moved off costs more.
"$scape" evaluate --model "$dir/m.scape" --capture "$dir/cap" --fits "$dir/fit/frames.jsonl" \
  --out "$dir/acc.json" --rescore > /dev/null
python3 - "$dir/fit/frames.jsonl" "$dir/moved.jsonl" <<'PY'
import json, sys
with open(sys.argv[2], "w") as out:
    for line in open(sys.argv[1]):
        f = json.loads(line)
        f["transl"][0] += 0.05
        out.write(json.dumps(f) + "\n")
PY
"$scape" evaluate --model "$dir/m.scape" --capture "$dir/cap" --fits "$dir/moved.jsonl" \
  --out "$dir/moved_acc.json" --rescore > /dev/null
python3 - "$dir/acc.json" "$dir/fit/summary.json" "$dir/fit/frames.jsonl" "$dir/moved_acc.json" <<'PY'
import json, sys
acc, summary = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))["accuracy"]
fits = [json.loads(l) for l in open(sys.argv[3])]
moved = json.load(open(sys.argv[4]))
for f, fit, m in zip(acc["per_frame"], fits, moved["per_frame"]):
    r = f["rescored"]
    assert abs(r["cost"] - fit["cost"]) < 1e-9, (r, fit["cost"])
    assert abs(r["precision"] - fit["precision"]) < 1e-9 and abs(r["recall"] - fit["recall"]) < 1e-9
    assert m["rescored"]["cost"] > r["cost"] and m["rescored"]["precision"] < r["precision"], (m, r)
for k in ("mpjpe_mm", "vertex_error_mm", "joint_error_mm"):
    assert json.dumps(acc[k], sort_keys=True) == json.dumps(summary[k], sort_keys=True), (k, acc, summary)
# Per frame, the joints' errors average to the frame's MPJPE; per joint, the frames' to the summary.
for f in acc["per_frame"]:
    e = f["joint_error_mm"]
    assert len(e) >= 10 and abs(sum(e.values()) / len(e) - f["mpjpe_mm"]) < 1e-6, f
for name, v in acc["joint_error_mm"].items():
    per = [f["joint_error_mm"][name] for f in acc["per_frame"]]
    assert abs(sum(per) / len(per) - v) < 1e-6, (name, per, v)
PY

# Registered in 3D to the truth meshes of a capture it made, the model finds its bodies again, and
# their silhouettes explain the views at least as well as the fit's.
"$scape" register --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/reg" --betas 20 \
  > "$dir/reg.json"
"$scape" evaluate --model "$dir/m.scape" --capture "$dir/cap" --fits "$dir/reg/frames.jsonl" \
  --out "$dir/reg_acc.json" > /dev/null
python3 - "$dir/reg/summary.json" "$dir/reg_acc.json" "$dir/fit/frames.jsonl" <<'PY'
import json, sys
reg, acc = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
fits = [json.loads(l) for l in open(sys.argv[3])]
assert reg["frames"] == 2 and len(reg["per_frame"]) == 2, reg
for f, fit in zip(reg["per_frame"], fits):
    assert f["rms_mm"] < 0.5 and f["start_rms_mm"] > f["rms_mm"], f
    # The truth's body is not quite the cost's minimum (pixels): a fit may come in a little under.
    assert f["cost"] <= 1.02 * fit["cost"] and f["precision"] > 0.95 and f["recall"] > 0.95, (f, fit)
assert acc["vertex_error_mm"] < 0.5 and acc["mpjpe_mm"] < 0.5, acc
# The registered shape is measured (this capture's truth has no stature to compare it with).
assert 1.0 < reg["measurements"]["height"] < 2.5, reg
assert abs(acc["vertex_error_mm"] - reg["accuracy"]["vertex_error_mm"]) < 1e-9, (acc, reg)
PY

# The benchmark, as small as it goes: one held-out subject, two frames, a tiny search. Its rows are
# the floor (registered), then cold and track; an absent MakeHuman model is skipped with a warning.
"$scape" bench fit --model "$dir/m.scape" --makehuman-model "$dir/absent.scape" --quick \
  --subjects 1 --frames 2 --particles 24 --layers 3 --track-particles 12 --track-layers 2 \
  --headings 2 --betas 2 --refine-sweeps 1 --out "$dir/bench" > "$dir/bench.log" 2>&1
grep -q "no MakeHuman model at '$dir/absent.scape'" "$dir/bench.log"
# With neither source there is nothing to run: said so, exit 2.
set +e
"$scape" bench fit --model "" --makehuman-model "" --out "$dir/bench0" 2> "$dir/e0"; rc0=$?
set -e
[ $rc0 -eq 2 ] && grep -q 'nothing to run' "$dir/e0" || { echo "no source: rc $rc0"; cat "$dir/e0"; exit 1; }
# --modes picks rows; an unknown one, or one this run does not have, is refused before any work.
"$scape" bench fit --model "$dir/m.scape" --makehuman-model "" --quick --modes track,registered \
  --subjects 1 --frames 2 --particles 24 --layers 3 --track-particles 12 --track-layers 2 \
  --headings 2 --betas 2 --refine-sweeps 1 --out "$dir/bench_modes" > /dev/null 2>&1
python3 -c 'import json, sys; rows = json.load(open(sys.argv[1]))["results"]; assert [r["mode"] for r in rows] == ["registered", "track"], rows' "$dir/bench_modes/bench_fit.json"
set +e
"$scape" bench fit --model "$dir/m.scape" --makehuman-model "" --modes track,bogus \
  --out "$dir/bench_bad" 2> "$dir/e1"; rc1=$?
"$scape" bench fit --model "$dir/m.scape" --makehuman-model "" --quick --modes cold_plain \
  --out "$dir/bench_none" 2> "$dir/e2"; rc2=$?
set -e
[ $rc1 -eq 2 ] && grep -q "'bogus' is not one of registered, cold, track" "$dir/e1" \
  || { echo "bad mode: rc $rc1"; cat "$dir/e1"; exit 1; }
[ $rc2 -eq 2 ] && grep -q "selects no row of this run" "$dir/e2" \
  || { echo "no row: rc $rc2"; cat "$dir/e2"; exit 1; }
python3 - "$dir/bench/bench_fit.json" <<'PY'
import json, sys
rows = json.load(open(sys.argv[1]))["results"]
assert [r["mode"] for r in rows] == ["registered", "cold", "track"], rows
for r in rows:
    assert r["model"] == "default" and r["silhouettes"] == "clean" and r["betas"] == 2, r
    assert r["frames"] == 2 and 0 < r["precision"] <= 1 and 0 < r["recall"] <= 1, r
    for k in ("mpjpe_mm", "vertex_error_mm", "height_error_mm", "joint_error_mm",
              "seconds_per_frame", "evaluations_per_frame"):
        assert k in r, (k, r)
floor, cold, track = rows
# Registered in 3D to the truth, the model is nearer it than any fit from silhouettes.
assert floor["vertex_error_mm"] < min(cold["vertex_error_mm"], track["vertex_error_mm"]), rows
assert floor["vertex_error_mm"] < 15, floor
assert track["tracked_frames"] == 1 and cold["tracked_frames"] == 0, rows
PY

# Bad input: a capture without frames, an unknown renderer, no rounds of jumps, a corrupt JSON
# line.
mkdir -p "$dir/empty"
cp "$dir/cap/rig.json" "$dir/empty/"
set +e
"$scape" fit --model "$dir/m.scape" --capture "$dir/empty" --out "$dir/x" 2> "$dir/e1"; rc1=$?
"$scape" fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/x" --renderer vulkan \
  2> "$dir/e2"; rc2=$?
"$scape" fit --model "$dir/m.scape" --capture "$dir/cap" --out "$dir/x" --jump-rounds 0 \
  2> "$dir/e6"; rc6=$?
echo '{"frame": 0}' > "$dir/bad.jsonl"
"$scape" evaluate --model "$dir/m.scape" --capture "$dir/cap" --fits "$dir/bad.jsonl" 2> "$dir/e3"
rc3=$?
set -e
[ $rc1 -eq 2 ] && grep -q 'no frames' "$dir/e1" || { echo "empty capture: rc $rc1"; cat "$dir/e1"; exit 1; }
[ $rc2 -eq 2 ] && grep -q 'renderer' "$dir/e2" || { echo "renderer: rc $rc2"; cat "$dir/e2"; exit 1; }
[ $rc6 -eq 2 ] && grep -q 'jump_rounds' "$dir/e6" || { echo "jump rounds: rc $rc6"; cat "$dir/e6"; exit 1; }
[ $rc3 -eq 2 ] && grep -q 'bad.jsonl:1' "$dir/e3" || { echo "bad json: rc $rc3"; cat "$dir/e3"; exit 1; }

# Import: a projection-matrix calibration (one K, dist, [R|t] block per camera) and masks by name.
python3 - "$dir" <<'PY'
import json, sys
d = sys.argv[1]
rig = json.load(open(d + "/cap/rig.json"))
with open(d + "/calib.txt", "w") as f:
    for i, c in enumerate(rig["cameras"]):
        f.write("%d\n" % i)
        K = c["K"]; R = c["R"]; t = c["t"]
        rows = [K[0:3], K[3:6], K[6:9]] if len(K) == 9 else K
        for r in rows: f.write(" ".join(map(str, r)) + "\n")
        f.write("0 0\n")
        Rr = [R[0:3], R[3:6], R[6:9]] if len(R) == 9 else R
        for i in range(3): f.write(" ".join(map(str, Rr[i])) + " " + str(t[i]) + "\n")
PY
mkdir -p "$dir/masks"
i=0
for c in cam00 cam01 cam02 cam03; do cp "$dir/cap/frames/000000/$c.png" "$dir/masks/$i.png"; i=$((i+1)); done
"$scape" capture import --projections "$dir/calib.txt" --masks "$dir/masks/{camera}.png" \
  --width 160 --height 120 --scale 0.5 --out "$dir/imported" > "$dir/imp.json"
grep -q '"masks": 4' "$dir/imp.json"
grep -q '"width": 80' "$dir/imp.json"
test -s "$dir/imported/frames/000000/3.png"
if "$scape" capture import --projections "$dir/calib.txt" --masks "$dir/masks/x.png" --width 160 \
  --height 120 --out "$dir/imp2" 2> "$dir/e4"; then echo "expected a refusal"; exit 1; fi
grep -q 'camera' "$dir/e4"
# A capture without truth meshes has nothing to register to.
if "$scape" register --model "$dir/m.scape" --capture "$dir/imported" --out "$dir/reg2" \
  2> "$dir/e5"; then echo "expected a refusal"; exit 1; fi
grep -q 'no ground_truth.json' "$dir/e5"
echo "fit_cli: ok"
