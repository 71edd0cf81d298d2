#!/usr/bin/env bash
# Fits the real 20-view capture in ../shared/realdata/thu-wd (one frame of a clothed person; masks
# and a projection-matrix calibration, no ground truth) with the default model: imports it as a
# capture folder at a quarter of the image size (256x192), fits it cold and then polishes the fit
# from its own answer, and prints per-view precision and recall and the measured height. Overlays
# land in $OUT/thu-wd/fit/overlays/000000/<camera>.png (yellow both, red image only, blue body only).
# The data stays in ../shared: nothing made from it is committed.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SCAPE_BUILD_DIR:-build}
OUT=${SCAPE_OUT:-out}
DATA=${SCAPE_THU_WD:-../shared/realdata/thu-wd}
SCAPE="$BUILD_DIR/tools/scape"
if [[ ! -f "$DATA/calibParamsI.txt" ]]; then
  echo "fit_thu_wd.sh: no thu-wd data at $DATA; nothing to do" >&2
  exit 0
fi
# The calibration is in decimetres (libpng's warning about the masks' colour profile is dropped) with the up direction along file (-0.054, -0.916, -0.398).
"$SCAPE" --log-level warn capture import --projections "$DATA/calibParamsI.txt" \
  --masks "$DATA/silhouettes/WD2_{camera}_00020_segmented.png" --width 1024 --height 768 \
  --unit-scale 0.1 --up=-0.054,-0.916,-0.398 --center --scale 0.25 --out "$OUT/thu-wd/capture" \
  > /dev/null 2> >(grep -v 'iCCP: known incorrect sRGB profile' >&2)
"$SCAPE" --log-level warn fit --model "$OUT/default.scape" --capture "$OUT/thu-wd/capture" \
  --out "$OUT/thu-wd/fit" --overlays --particles 200 --layers 10 --track-particles 200 \
  --track-layers 8 --refine-sweeps 2 --track-refine-sweeps 2 > /dev/null
python3 - "$OUT/thu-wd/fit" <<'PY'
import json, sys
d = sys.argv[1]
fit = json.loads(open(d + "/frames.jsonl").readline())
print("thu-wd: %d views, mean precision %.3f, recall %.3f, %d evaluations, %.1f s"
      % (len(fit["views"]), fit["precision"], fit["recall"], fit["evaluations"], fit["seconds"]))
print("  " + "  ".join("%s %.2f/%.2f" % (v["camera"], v["precision"], v["recall"]) for v in fit["views"]))
m = fit["measurements"]
print("  height %.3f m, arm span %.3f m, inside leg %.3f m, chest %.3f m, waist %.3f m, hip %.3f m"
      % (m["height"], m["arm_span"], m["leg_length"], m["chest_girth"], m["waist_girth"], m["hip_girth"]))
print("  overlays in " + d + "/overlays/000000/")
PY
