#!/usr/bin/env bash
# Fits the real 20-view capture in ../shared/realdata/thu-wd (one frame of a clothed person; masks
# and a projection-matrix calibration, no ground truth) with the default model: imports it as a
# capture folder at a quarter of the image size (256x192) with nothing set by hand (the up
# direction, the unit and the floor found from the data), fits it cold with the default search
# (about 15 s), and prints per-view precision and recall and the measured height. Overlays land in
# $OUT/thu-wd/fit/overlays/000020/<camera>.png (yellow both, red image only, blue body only).
#   scripts/fit_thu_wd.sh              the default search
#   scripts/fit_thu_wd.sh --thorough   200 particles and 2 refinement sweeps in both stages, then a
#                                      polish from its own answer (about half an hour on 2 cores)
# The data stays in ../shared: nothing made from it is committed.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SCAPE_BUILD_DIR:-build}
OUT=${SCAPE_OUT:-out}
DATA=${SCAPE_THU_WD:-../shared/realdata/thu-wd}
SCAPE="$BUILD_DIR/tools/scape"
search=(--cold)
for arg in "$@"; do
  case "$arg" in
    --thorough)
      search=(--particles 200 --layers 10 --track-particles 200 --track-layers 8 --refine-sweeps 2
              --track-refine-sweeps 2) ;;
    *) echo "fit_thu_wd.sh: unknown argument '$arg' (expected --thorough)" >&2; exit 2 ;;
  esac
done
mkdir -p "$OUT"
if [[ ! -f "$DATA/calibParamsI.txt" ]]; then
  echo "fit_thu_wd.sh: no thu-wd data at $DATA; nothing to do" >&2
  exit 0
fi
# (libpng's warning about the masks' colour profile is dropped.)
"$SCAPE" --log-level warn capture import --calibration "$DATA/calibParamsI.txt" \
  --masks "$DATA/silhouettes/WD2_{camera}_{frame:05d}_segmented.png" --scale 0.25 --overwrite \
  --out "$OUT/thu-wd/capture" > "$OUT/thu-wd.import.json" \
  2> >(grep -v 'iCCP: known incorrect sRGB profile' >&2)
python3 - "$OUT/thu-wd.import.json" <<'PY'
import json, sys
w = json.load(open(sys.argv[1]))["world"]
print("thu-wd: imported: up %s (%s), unit %g (%s), subject %.2f m tall"
      % (", ".join("%.3f" % u for u in w["up_in_file"]), w["up_method"], w["unit_scale"],
         w["unit_method"], w["subject_height_m"]))
PY
"$SCAPE" --log-level warn fit --model "$OUT/default.scape" --capture "$OUT/thu-wd/capture" \
  --out "$OUT/thu-wd/fit" --overlays "${search[@]}" > /dev/null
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
print("  overlays in %s/overlays/%06d/" % (d, fit["frame"]))
PY
