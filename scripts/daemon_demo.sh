#!/usr/bin/env bash
# The daemon's part of the main job: start scaped with the default model on a free
# loopback port, wait until it serves, stream a synthetic capture through scape-client, print the
# accuracy against the capture's ground truth (MPJPE, vertex error when the truth is in the
# model's correspondence, silhouette precision/recall), write overlays, meshes and a BVH, and stop
# scaped with SIGTERM.
#
#   scripts/daemon_demo.sh [BUILD_DIR [OUT_DIR]]     (defaults: build, out)
#
# Uses OUT/default.scape and OUT/capture when they exist (scripts/main_job.sh makes both), else
# makes them. Writes OUT/daemon/ (frames.jsonl, meshes/, motion.bvh, overlays/, summary.json) and
# OUT/daemon/scaped.log. Search flags for scape-client can be given in SCAPE_DEMO_FLAGS (default
# --threads 2: evaluating threads per frame).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${1:-${SCAPE_BUILD_DIR:-build}}
OUT=${2:-${SCAPE_OUT:-out}}
SCAPE="$BUILD_DIR/tools/scape"
SCAPED="$BUILD_DIR/server/scaped"
CLIENT="$BUILD_DIR/client/scape-client"
for b in "$SCAPE" "$SCAPED" "$CLIENT"; do
  [[ -x $b ]] || { echo "daemon_demo.sh: $b is not built" >&2; exit 1; }
done
mkdir -p "$OUT/daemon"
if [[ ! -s $OUT/default.scape ]]; then
  "$SCAPE" learn --source procedural --out "$OUT/default.scape" --report "$OUT/default_report.json" \
    > /dev/null
fi
if [[ ! -s $OUT/capture/rig.json ]]; then
  "$SCAPE" synth --generator procedural --subjects 1 --frames 4 --motion walk --overlays \
    --overwrite --out "$OUT/capture" > /dev/null
fi

# scaped on a port the kernel picks, loopback only.
port_file="$OUT/daemon/scaped.port"
rm -f "$port_file"
"$SCAPED" --model "$OUT/default.scape" --listen-address 127.0.0.1:0 --port-file "$port_file" \
  --shutdown-grace 30 > "$OUT/daemon/scaped.log" 2>&1 &
pid=$!
stop() {
  if [[ -n ${pid:-} ]] && kill -0 "$pid" 2> /dev/null; then kill -TERM "$pid"; wait "$pid" || true; fi
}
trap stop EXIT
for _ in $(seq 1200); do
  [[ -s $port_file ]] && break
  kill -0 "$pid" 2> /dev/null || { cat "$OUT/daemon/scaped.log" >&2; exit 1; }
  sleep 0.1
done
[[ -s $port_file ]] || { echo "daemon_demo.sh: scaped did not start" >&2; exit 1; }
server="127.0.0.1:$(cat "$port_file")"
# Serving: the model info answers (health and reflection are up with it).
for _ in $(seq 100); do
  "$CLIENT" --server "$server" --retries 0 info > "$OUT/daemon/model_info.json" 2> /dev/null && break
  sleep 0.1
done

# shellcheck disable=SC2086
"$CLIENT" --server "$server" stream --capture "$OUT/capture" --out "$OUT/daemon" --overlays \
  --posture-invariant-shape 4 ${SCAPE_DEMO_FLAGS:---threads 2} > "$OUT/daemon/stream_summary.json"

# The accuracy against ground_truth.json, as the client measured it, and the posture-invariant shape
# the daemon made when the session closed.
python3 - "$OUT/daemon/stream_summary.json" << 'EOF' || cat "$OUT/daemon/stream_summary.json"
import json, sys
s = json.load(open(sys.argv[1]))
a = s.get("accuracy", {})
def mm(key):
    return f"{a[key]:.1f} mm" if key in a else "n/a"
print(f"daemon_demo.sh: {s['frames']} frames through scaped at {s['frames_per_second']:.2f} frames/s: "
      f"MPJPE {mm('mpjpe_mm')}, vertex error {mm('vertex_error_mm')}, "
      f"precision {s['precision']:.3f}, recall {s['recall']:.3f}")
p = s.get("posture_invariant_shape")
if p:
    print(f"daemon_demo.sh: the session's posture-invariant shape of {p['frames']} frames: height "
          f"{p['measurements']['height']:.3f} m (spread {1000 * p['spread']['height']:.1f} mm), made "
          f"in {p['seconds']:.1f} s")
EOF

kill -TERM "$pid"
status=0
wait "$pid" || status=$?
pid=
[[ $status -eq 0 ]] || { echo "daemon_demo.sh: scaped exited $status after SIGTERM" >&2; exit 1; }
echo "daemon_demo.sh: wrote $OUT/daemon (frames.jsonl, meshes/, motion.bvh, motion.glb, measurements.csv, overlays/, summary.json)"
