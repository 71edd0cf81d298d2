#!/usr/bin/env bash
# End-to-end check of the `scape` tool: write a tube model, inspect it, synthesize a posed body.
set -euo pipefail
scape=${1:?usage: scape_cli_test.sh PATH_TO_SCAPE}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$scape" tube-model --out "$dir/m.scape" --rings 30 --segments 20 --parts 4 --betas 3 > "$dir/tube.json"
grep -q '"vertices": 602' "$dir/tube.json"
"$scape" info --model "$dir/m.scape" > "$dir/info.json"
grep -q '"pose_dofs": 9' "$dir/info.json"
"$scape" synthesize --model "$dir/m.scape" --random-pose 3 --betas 1,-1 --out "$dir/body.ply" > "$dir/body.json"
grep -q '"vertices": 602' "$dir/body.json"
test -s "$dir/body.ply"
head -c 3 "$dir/body.ply" | grep -q ply
# Bad input: a clear message and a non-zero exit.
if "$scape" synthesize --model "$dir/m.scape" --body-pose 1,2 2> "$dir/err.txt"; then
  echo "expected failure for a short body_pose"; exit 1
fi
grep -q 'body_pose has 2 values' "$dir/err.txt"
if "$scape" info --model "$dir/nothing.scape" 2> "$dir/err2.txt"; then echo "expected failure"; exit 1; fi
grep -q 'nothing.scape: cannot open' "$dir/err2.txt"
echo "scape_cli: ok"
