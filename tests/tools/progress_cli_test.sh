#!/usr/bin/env bash
# The progress line of long `scape` work: drawn in place on a terminal (a pseudo-terminal from
# util-linux's `script`) with the frames done, the evaluations per second and the time left;
# nothing of it when stderr is a pipe or a file, or with --no-progress; stdout's JSON unchanged.
set -euo pipefail
source "$(dirname "$0")/../testing/tube_capture.sh"
scape=${1:?usage: progress_cli_test.sh PATH_TO_SCAPE}
command -v script > /dev/null || { echo "progress_cli_test: no 'script' (util-linux) to make a terminal"; exit 1; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "progress_cli_test: FAIL: $*" >&2; exit 1; }

tube_model "$scape" "$dir"
tube_capture "$scape" "$dir" cap 3
fit=("$scape" fit --model "$dir/tube.scape" --capture "$dir/cap" --particles 30 --layers 4
     --track-particles 20 --track-layers 2 --threads 1)

# On a terminal: the line, redrawn in place, ends complete; the log lines went above it.
script -q -e -c "$(printf '%q ' "${fit[@]}" --out "$dir/tty") > $dir/tty.json" "$dir/tty.txt" \
  > /dev/null || fail "scape fit on a terminal: $(cat "$dir/tty.txt")"
tr '\r' '\n' < "$dir/tty.txt" > "$dir/tty.lines"
grep -q '^fit \[#*-*\] 1/3 frames  [0-9]* evaluations/s  [0-9]*:[0-9][0-9] left' "$dir/tty.lines" \
  || fail "no progress line with the time left: $(head -c 2000 "$dir/tty.lines")"
grep -q '^fit \[#*\] 3/3 frames  [0-9]* evaluations/s  [0-9]*:[0-9][0-9] in all' "$dir/tty.lines" \
  || fail "no complete progress line: $(head -c 2000 "$dir/tty.lines")"
grep -q 'frame 2: precision' "$dir/tty.lines" || fail "the log lines are missing"

# Not a terminal: no progress at all, the same log lines.
"${fit[@]}" --out "$dir/pipe" > "$dir/pipe.json" 2> "$dir/pipe.err" || fail "scape fit: $(cat "$dir/pipe.err")"
if grep -q $'\r' "$dir/pipe.err" || grep -q 'evaluations/s' "$dir/pipe.err"; then
  fail "progress drawn into a file: $(head -c 2000 "$dir/pipe.err")"
fi
grep -q 'frame 2: precision' "$dir/pipe.err" || fail "the log lines are missing without a terminal"
# stdout's summary is the same either way (its timings and folders aside).
/usr/bin/python3 - "$dir/tty.json" "$dir/pipe.json" <<'PY' || fail "the summaries differ"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for s in (a, b):
    for k in [k for k in s if "second" in k or k in ("out", "evaluations_per_second")]:
        s.pop(k)
assert a == b, (a, b)
PY

# --no-progress on a terminal: none either.
script -q -e -c "$(printf '%q ' "$scape" --no-progress "${fit[@]:1}" --out "$dir/quiet") > /dev/null" \
  "$dir/quiet.txt" > /dev/null || fail "scape --no-progress fit: $(cat "$dir/quiet.txt")"
if grep -q 'evaluations/s' "$dir/quiet.txt"; then fail "--no-progress drew progress"; fi

# scape learn: its long stages, each with its share done.
script -q -e -c "$(printf '%q ' "$scape" learn --source procedural --poses 6 --subjects 4 \
  --out "$dir/m.scape") > /dev/null" "$dir/learn.txt" > /dev/null \
  || fail "scape learn on a terminal: $(cat "$dir/learn.txt")"
tr '\r' '\n' < "$dir/learn.txt" | grep -q '^learn: .* \[#*-*\] *[0-9]*%' \
  || fail "no learn progress: $(head -c 2000 "$dir/learn.txt")"
echo "progress_cli_test: ok"
