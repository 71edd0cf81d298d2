#!/usr/bin/env bash
# The sanitizer builds, each in a build folder of its own, and their tests:
#   scripts/sanitize.sh asan   clang with AddressSanitizer + UndefinedBehaviorSanitizer (and the
#                              fuzzers' coverage, so scripts/fuzz.sh reuses the build) into
#                              build-asan; the whole test suite
#   scripts/sanitize.sh tsan   GCC with ThreadSanitizer into build-tsan; the daemon's and the
#                              client's tests (in-process daemons, scaped subprocesses, the CLI)
#   scripts/sanitize.sh        both
# Every report stops the program it is in, so a finding fails its test. Third-party libraries are
# not instrumented; tests/sanitizers/*.supp name the reports that come from inside them.
# Environment: SCAPE_JOBS (default 2).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
jobs=${SCAPE_JOBS:-2}
what=${1:-all}
case "$what" in asan|tsan|all) ;; *) echo "sanitize.sh: expected asan, tsan or nothing, got '$what'" >&2; exit 2 ;; esac

configure() {  # configure DIR ARGS...
  local dir=$1; shift
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release "$@" > "$dir.configure.log" 2>&1 \
    || { cat "$dir.configure.log" >&2; echo "sanitize.sh: FAILED: configure $dir" >&2; exit 1; }
}
seconds() { echo $(( $(date +%s) - $1 )); }

if [[ $what == asan || $what == all ]]; then
  t0=$(date +%s)
  configure build-asan -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DSCAPE_SANITIZE=address,undefined -DSCAPE_FUZZ=ON
  cmake --build build-asan -j"$jobs" > build-asan.build.log 2>&1 \
    || { tail -50 build-asan.build.log >&2; echo "sanitize.sh: FAILED: asan build" >&2; exit 1; }
  built=$(seconds "$t0")
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1"
  export LSAN_OPTIONS="suppressions=$root/tests/sanitizers/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitizers/ubsan.supp"
  (cd build-asan && ctest --output-on-failure -j"$jobs" --timeout 3000) \
    || { echo "sanitize.sh: FAILED: tests under ASan+UBSan" >&2; exit 1; }
  echo "sanitize.sh: ASan+UBSan: whole suite passed (build ${built} s, total $(seconds "$t0") s)"
fi

if [[ $what == tsan || $what == all ]]; then
  t0=$(date +%s)
  configure build-tsan -DSCAPE_SANITIZE=thread
  targets=(server_test scaped_process_test server_unit_test scaped scape-client scape)
  cmake --build build-tsan -j"$jobs" --target "${targets[@]}" > build-tsan.build.log 2>&1 \
    || { tail -50 build-tsan.build.log >&2; echo "sanitize.sh: FAILED: tsan build" >&2; exit 1; }
  built=$(seconds "$t0")
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$root/tests/sanitizers/tsan.supp"
  for t in server_unit_test server_test scaped_process_test; do
    build-tsan/tests/server/$t --gtest_brief=1 \
      || { echo "sanitize.sh: FAILED: $t under TSan" >&2; exit 1; }
  done
  tests/server/client_cli_test.sh build-tsan/tools/scape build-tsan/server/scaped \
    build-tsan/client/scape-client || { echo "sanitize.sh: FAILED: the CLI under TSan" >&2; exit 1; }
  echo "sanitize.sh: TSan: the daemon's and client's tests passed (build ${built} s, total $(seconds "$t0") s)"
fi
