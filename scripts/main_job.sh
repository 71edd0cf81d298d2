#!/usr/bin/env bash
# The main job on the embedded default model: writes the model, synthesizes a posed body and prints it.
# (Until the procedural body and the daemon land, the default model is the built-in tube model.)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SCAPE_BUILD_DIR:-build}
OUT=${SCAPE_OUT:-out}
mkdir -p "$OUT"
"$BUILD_DIR/tools/scape" tube-model --out "$OUT/default.scape" --parts 5
"$BUILD_DIR/tools/scape" synthesize --model "$OUT/default.scape" --body-pose 0.9,0,0,0,0.5,0,-0.7,0,0,0,0,0 --betas 1.5,-0.5 \
  --out "$OUT/body.ply"
echo "main_job.sh: wrote $OUT/default.scape and $OUT/body.ply"
