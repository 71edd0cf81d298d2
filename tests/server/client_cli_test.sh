#!/usr/bin/env bash
# scape-client against a scaped subprocess on an ephemeral loopback port: info, stream and fit
# (outputs in the layout of `scape fit`, readable by `scape evaluate`), jobs, render, the exit
# codes scripts rely on; the daemon's Prometheus endpoint read by curl and parsed by the
# Prometheus client library's parser, and its JSON log lines with each frame's session and frame.
set -euo pipefail
source "$(dirname "$0")/../testing/tube_capture.sh"
scape=${1:?usage: client_cli_test.sh SCAPE SCAPED SCAPE_CLIENT}
scaped=${2:?}
client=${3:?}
tmp=$(mktemp -d)
pid=
cleanup() {
  [[ -n $pid ]] && kill -9 "$pid" 2> /dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "client_cli_test: FAIL: $*" >&2; exit 1; }
expect_code() {  # expect_code CODE command...
  local want=$1; shift
  set +e; "$@" > /dev/null 2> "$tmp/err"; local got=$?; set -e
  [[ $got -eq $want ]] || fail "exit $got (want $want): $* ($(cat "$tmp/err"))"
}

tube_model "$scape" "$tmp"
tube_capture "$scape" "$tmp" cap 3
mport=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$scaped" --model "$tmp/tube.scape" --listen-address 127.0.0.1:0 --port-file "$tmp/port" \
  --worker-threads 1 --log-format json --metrics-address "127.0.0.1:$mport" 2> "$tmp/log" &
pid=$!
for _ in $(seq 600); do [[ -s $tmp/port ]] && break; sleep 0.1; done
[[ -s $tmp/port ]] || fail "scaped wrote no port file"
c=("$client" --server "127.0.0.1:$(cat "$tmp/port")")
search=(--particles 40 --layers 5 --track-particles 24 --track-layers 3 --threads 1)

"${c[@]}" info | grep -q '"betas": 3' || fail "info"
"${c[@]}" health | grep -q " SERVING$" || fail "health"
expect_code 4 "$client" --server "127.0.0.1:$(cat "$tmp/port")" --server 127.0.0.1:1 health
"${c[@]}" stream --capture "$tmp/cap" --out "$tmp/s" "${search[@]}" --overlays \
  --no-progress > "$tmp/s.json" 2> /dev/null
[[ $(wc -l < "$tmp/s/frames.jsonl") -eq 3 ]] || fail "stream: frames.jsonl"
for f in meshes/000000.ply meshes/000002.ply motion.bvh overlays/000001/cam00.png summary.json; do
  [[ -s $tmp/s/$f ]] || fail "stream: no $f"
done
grep -q '"mpjpe_mm"' "$tmp/s.json" || fail "stream: no accuracy against the ground truth"
# On a terminal (util-linux's `script`): the progress line with the frames, the evaluations per
# second and the time left, the per-frame lines above it.
script -q -e -c "$(printf '%q ' "${c[@]}" stream --capture "$tmp/cap" "${search[@]}") > /dev/null" \
  "$tmp/tty.txt" > /dev/null || fail "stream on a terminal: $(cat "$tmp/tty.txt")"
tr '\r' '\n' < "$tmp/tty.txt" > "$tmp/tty.lines"
grep -q '^stream.*\[#*-*\] 1/3 frames  [0-9]* evaluations/s  [0-9]*:[0-9][0-9] left' "$tmp/tty.lines" \
  || fail "stream: no progress line: $(head -c 2000 "$tmp/tty.lines")"
grep -q '^stream.*\[#*\] 3/3 frames' "$tmp/tty.lines" || fail "stream: no complete progress line"
# The same JSON lines as `scape fit`: `scape evaluate` reads them.
"$scape" evaluate --capture "$tmp/cap" --fits "$tmp/s/frames.jsonl" --model "$tmp/tube.scape" \
  > /dev/null || fail "scape evaluate cannot read the client's frames.jsonl"

# A take in two chunks (the second from the first's shape, 2 frames of overlap): one result per
# frame, in order, and the overlap compared in the summary.
tube_capture "$scape" "$tmp" take 10
"${c[@]}" stream --capture "$tmp/take" --out "$tmp/t" "${search[@]}" --chunks 2 --overlap 2 \
  --no-progress --no-meshes > "$tmp/t.json" 2> /dev/null || fail "stream --chunks"
/usr/bin/python3 - "$tmp/t.json" "$tmp/t/frames.jsonl" <<'PY' || fail "stream --chunks: $(cat "$tmp/t.json")"
import json, sys
summary = json.load(open(sys.argv[1]))
frames = [json.loads(l)["frame"] for l in open(sys.argv[2])]
assert frames == list(range(10)), frames
assert summary["chunks"] == [[0, 5], [3, 10]], summary["chunks"]
assert len(summary["overlap_max_joint_distance_m"]) == 1
assert summary["accuracy"]["mpjpe_mm"] < 50, summary["accuracy"]
PY
expect_code 2 "${c[@]}" stream --capture "$tmp/take" --chunks 2 --posture-invariant-shape 3 --no-progress
# The same take as two separate runs, one chunk each (a Kubernetes Indexed Job's pods), stitched:
# the same frames as the run that fitted both chunks at once (the search is deterministic).
for k in 1 0; do
  "${c[@]}" stream --capture "$tmp/take" --out "$tmp/chunk$k" "${search[@]}" --chunks 2 --overlap 2 \
    --chunk $k --no-progress > "$tmp/chunk$k.json" 2> /dev/null || fail "stream --chunk $k"
done
grep -q '"end": 10' "$tmp/chunk1.json" || fail "stream --chunk 1: $(cat "$tmp/chunk1.json")"
"${c[@]}" stitch --capture "$tmp/take" --out "$tmp/st" --no-meshes "$tmp/chunk1/chunk.jsonl" \
  "$tmp/chunk0/chunk.jsonl" > "$tmp/st.json" 2> /dev/null || fail "stitch: $(cat "$tmp/st.json")"
/usr/bin/python3 - "$tmp/t" "$tmp/st" "$tmp/st.json" <<'PY' || fail "stitch differs from --chunks"
import json, sys
def frames(d):
    out = []
    for line in open(d + "/frames.jsonl"):
        f = json.loads(line)
        f.pop("seconds")
        out.append(f)
    return out
a, b = frames(sys.argv[1]), frames(sys.argv[2])
assert [f["frame"] for f in b] == list(range(10)), [f["frame"] for f in b]
assert a == b, "the stitched take's frames differ from the run of both chunks at once"
summary = json.load(open(sys.argv[3]))
assert summary["chunks"] == [[0, 5], [3, 10]], summary["chunks"]
assert len(summary["overlap_max_joint_distance_m"]) == 1, summary
PY
# A chunk missing, or given twice, is named; nothing is written.
expect_code 2 "${c[@]}" stitch --out "$tmp/st2" "$tmp/chunk1/chunk.jsonl"
grep -q "no chunk 0\|the take has 2 chunks, 1 were given" "$tmp/err" || fail "stitch of one chunk: $(cat "$tmp/err")"
expect_code 2 "${c[@]}" stitch --out "$tmp/st2" "$tmp/chunk0/chunk.jsonl" "$tmp/chunk0/chunk.jsonl"
grep -q "chunk 0 is given twice" "$tmp/err" || fail "stitch of a chunk twice: $(cat "$tmp/err")"
[[ ! -e $tmp/st2 ]] || fail "a refused stitch wrote $tmp/st2"
expect_code 2 "${c[@]}" stream --capture "$tmp/take" --chunks 2 --chunk 2 --out "$tmp/c2" --no-progress
expect_code 2 "${c[@]}" stream --capture "$tmp/take" --chunks 2 --chunk 0 --no-progress

"${c[@]}" fit --capture "$tmp/cap" --out "$tmp/f" "${search[@]}" --no-meshes > /dev/null 2>&1
[[ $(wc -l < "$tmp/f/frames.jsonl") -eq 3 ]] || fail "fit: frames.jsonl"
[[ -s $tmp/f/motion.bvh && ! -e $tmp/f/meshes/000000.ply ]] || fail "fit: --no-meshes"

job=$("${c[@]}" job submit --capture "$tmp/cap" "${search[@]}" --label cli --meshes | \
  sed -n 's/.*"job_id": "\([^"]*\)".*/\1/p')
[[ -n $job ]] || fail "job submit printed no job_id"
"${c[@]}" job watch "$job" --out "$tmp/j" > /dev/null 2>&1 || fail "job watch"
[[ $(wc -l < "$tmp/j/frames.jsonl") -eq 3 ]] || fail "job watch: frames.jsonl"
[[ -s $tmp/j/meshes/000002.ply ]] || fail "job watch: meshes"
"${c[@]}" job list --state succeeded | grep -q "$job" || fail "job list"

head -1 "$tmp/s/frames.jsonl" > "$tmp/body.json"
"${c[@]}" render --rig "$tmp/cap/rig.json" --body "$tmp/body.json" --out "$tmp/r" > /dev/null
[[ -s $tmp/r/cam03.png ]] || fail "render"
# The tube model has no shape controls: measurements are a failed precondition, a bad one bad input.
expect_code 7 "${c[@]}" render --rig "$tmp/cap/rig.json" --measure height=1.8 --out "$tmp/r2"
expect_code 2 "${c[@]}" render --rig "$tmp/cap/rig.json" --measure shoe=44 --out "$tmp/r2"
expect_code 7 "${c[@]}" fit --capture "$tmp/cap" --out "$tmp/f2" "${search[@]}" --known height=1.8

expect_code 3 "${c[@]}" job get j-nope
expect_code 7 "${c[@]}" job cancel "$job"
expect_code 2 "${c[@]}" stream --capture "$tmp/nonexistent" --no-progress
expect_code 2 "${c[@]}" stream --capture "$tmp/cap" --particles 2 --no-progress
expect_code 4 "$client" --server 127.0.0.1:1 --retries 0 info
expect_code 2 "$client" --bogus-flag info

# Prometheus: curl scrapes it, the Prometheus client library parses it.
curl -sf "http://127.0.0.1:$mport/metrics" > "$tmp/metrics" || fail "curl /metrics"
/usr/bin/python3 - "$tmp/metrics" <<'PY' || fail "metrics: $(head -c 2000 "$tmp/metrics")"
import sys
from prometheus_client.parser import text_string_to_metric_families
families = {f.name: f for f in text_string_to_metric_families(open(sys.argv[1]).read())}
for name in ("scaped_requests", "scaped_request_duration_seconds", "scaped_frames",
             "scaped_frame_fit_seconds", "scaped_evaluations", "scaped_sessions_open",
             "scaped_frames_queued", "scaped_build_info"):
    assert name in families, f"no {name}: {sorted(families)}"
ok = sum(s.value for s in families["scaped_frames"].samples if s.labels.get("outcome") == "ok")
assert ok >= 9, f"frames ok {ok}"  # stream, fit and job: 3 frames each
streams = [s for s in families["scaped_requests"].samples
           if s.labels == {"method": "StreamFit", "code": "OK"}]
assert streams and streams[0].value >= 1, streams
assert families["scaped_request_duration_seconds"].type == "histogram"
PY

kill -TERM "$pid"
wait "$pid" || fail "scaped exited $? after SIGTERM"
pid=
# Every log line is a JSON object; a fitted frame's line carries its session and frame as fields.
/usr/bin/python3 - "$tmp/log" <<'PY' || fail "JSON log: $(head -c 2000 "$tmp/log")"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
assert all({"time", "level", "message"} <= l.keys() for l in lines)
frames = [l for l in lines if l.get("rpc") == "StreamFit" and "frame" in l]
assert all(l["session"].startswith("s-") and isinstance(l["seconds"], float) for l in frames)
first = [l["frame"] for l in frames if l["session"] == frames[0]["session"]]
assert first == [0, 1, 2], first  # the first stream's 3 frames
PY
echo "client_cli_test: ok"
