#!/usr/bin/env bash
# The main job on the embedded default model: learns the default SCAPE model from the procedural body
# databases (no outside data), then synthesizes a posed, reshaped body from it and draws it.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SCAPE_BUILD_DIR:-build}
OUT=${SCAPE_OUT:-out}
SCAPE="$BUILD_DIR/tools/scape"
mkdir -p "$OUT"
if [[ ! -s "$OUT/default.scape" || "$SCAPE" -nt "$OUT/default.scape" ]]; then
  "$SCAPE" learn --source procedural --out "$OUT/default.scape" --report "$OUT/default_report.json" \
    > /dev/null
fi
# Left elbow bent, right arm lowered, left knee bent; a taller, heavier body than the mean.
"$SCAPE" synthesize --model "$OUT/default.scape" --betas 1.5,-0.8,0.5 \
  --body-pose 0,0,0,0,0,0,0,0,0,-1.2,0,0,0,0,0.9,0,0,0,0,0,0,0,0,-1.0,0,0,0,0,0,0,0,0 \
  --out "$OUT/body.ply"
"$SCAPE" preview --mesh "$OUT/body.ply" --parts "$OUT/default.scape" --out "$OUT/body.png" > /dev/null
# A synthetic 4-camera capture of a fresh generator subject walking, with overlays of the truth.
"$SCAPE" synth --generator procedural --subjects 1 --frames 4 --motion walk --overlays --overwrite \
  --out "$OUT/capture" > /dev/null
# Fit it: the first frame from the silhouettes alone, the others tracked, one shared shape; per-frame
# JSON lines, meshes, overlays, a BVH of the motion, the accuracy against the ground truth, and the
# sequence's posture-invariant shape in the T-pose with its measurements' spread over the frames.
"$SCAPE" --log-level warn fit --model "$OUT/default.scape" --capture "$OUT/capture" \
  --out "$OUT/fit" --overlays --posture-invariant-shape 4 > "$OUT/fit_summary.json"
python3 - "$OUT/fit/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = s.get("accuracy", {})
print("main_job.sh: fitted %d frames, %.1f s and %d evaluations per frame: precision %.3f, recall "
      "%.3f, MPJPE %.1f mm, vertex error %.1f mm, height error %.1f mm"
      % (s["frames"], s["seconds_per_frame"], s["evaluations_per_frame"], s["precision"],
         s["recall"], a.get("mpjpe_mm", float("nan")), a.get("vertex_error_mm", float("nan")),
         a.get("height_error_mm", float("nan"))))
p = s["posture_invariant_shape"]
print("main_job.sh: posture-invariant shape of %d frames: height %.3f m (spread %.1f mm), waist %.3f m "
      "(spread %.1f mm); the frames' shapes differ from it by %.1f +- %.1f mm"
      % (p["frames"], p["measurements"]["height"], 1000 * p["spread"]["height"],
         p["measurements"]["waist_girth"], 1000 * p["spread"]["waist_girth"], p["variation_mm"],
         p["variation_sd_mm"]))
PY
# The same capture through the daemon: scaped on a loopback port, streamed by scape-client, the
# accuracy printed, overlays in $OUT/daemon/overlays, scaped stopped with SIGTERM.
scripts/daemon_demo.sh "$BUILD_DIR" "$OUT"
echo "main_job.sh: learned $OUT/default.scape (report $OUT/default_report.json);" \
  "wrote $OUT/body.ply, $OUT/body.png, a synthetic capture in $OUT/capture and its fit in" \
  "$OUT/fit (frames.jsonl, meshes/, overlays/, motion.bvh, motion.glb, measurements.csv," \
  "posture_invariant_shape.ply) and" \
  "through scaped in $OUT/daemon"
