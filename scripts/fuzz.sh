#!/usr/bin/env bash
# Runs every fuzz target of tests/fuzz (libFuzzer, ASan + UBSan) for a while, from its seed corpus
# and what earlier runs here found (build-asan/fuzz-corpus/<target>, never committed). The build is
# scripts/sanitize.sh's (build-asan: clang, SCAPE_FUZZ on); this script makes it when missing.
#   scripts/fuzz.sh [--seconds N (60)] [--jobs J (2)] [TARGET...]
# Prints each target's executions and crashes and the total; exits 1 when any target crashed, with
# the crashing inputs in build-asan/fuzz-artifacts/<target>/ (copy each into
# tests/fuzz/regressions/<target>/ with its fix: every build replays them).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
jobs=2
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    -*) echo "fuzz.sh: unknown option '$1'" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(rig_json rig_opencv rig_text model mask request capture bvh mesh fit_json)
[[ ${#targets[@]} -gt 0 ]] || targets=("${all[@]}")
build=build-asan
if [[ ! -f $build/CMakeCache.txt ]] || ! grep -q "SCAPE_FUZZ:BOOL=ON" "$build/CMakeCache.txt"; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang \
    -DCMAKE_CXX_COMPILER=clang++ -DSCAPE_SANITIZE=address,undefined -DSCAPE_FUZZ=ON \
    > "$build.configure.log" 2>&1 || { cat "$build.configure.log" >&2; exit 1; }
fi
cmake --build "$build" -j"$jobs" --target "${targets[@]/%/_fuzz}" > "$build.fuzz-build.log" 2>&1 \
  || { tail -40 "$build.fuzz-build.log" >&2; echo "fuzz.sh: FAILED: build" >&2; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$PWD/tests/sanitizers/ubsan.supp"
# Inputs larger than the largest seed would only slow a target down (a model file is ~30 KB).
max_len() { case "$1" in model) echo 65536 ;; capture|request) echo 16384 ;; *) echo 8192 ;; esac; }
run_one() {
  local t=$1 corpus=$build/fuzz-corpus/$1 artifacts=$build/fuzz-artifacts/$1
  rm -rf "$artifacts"
  mkdir -p "$corpus" "$artifacts"
  "$build/tests/fuzz/${t}_fuzz" "$corpus" "tests/fuzz/corpus/$t" -max_total_time="$seconds" \
    -max_len="$(max_len "$t")" -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" > "$build/fuzz-$t.log" 2>&1 || true
  local runs crashes
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$build/fuzz-$t.log" | tail -1)
  # Crashes, leaks, timeouts and out-of-memory inputs (not libFuzzer's slow-unit notes); a target
  # that printed no statistics did not run, which counts as a crash too.
  crashes=$(find "$artifacts" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
    -o -name 'oom-*' \) | wc -l)
  [[ -n $runs ]] || crashes=$((crashes + 1))
  printf '%-12s %10s executions %3d crash inputs\n' "$t" "${runs:-?}" "$crashes"
}
export -f run_one max_len
export build seconds
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'run_one {}' | tee "$build/fuzz-summary.txt"
total=$(awk '{s += $2} END {print s + 0}' "$build/fuzz-summary.txt")
crashed=$(awk '$4 > 0' "$build/fuzz-summary.txt" | wc -l)
echo "fuzz.sh: ${#targets[@]} targets, ${seconds} s each: $total executions, $crashed targets crashed"
[[ $crashed -eq 0 ]] || { echo "fuzz.sh: crashing inputs under $build/fuzz-artifacts/" >&2; exit 1; }
