#!/usr/bin/env bash
# Ensures set-up (packages and build), then runs the whole test suite with ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --no-run
BUILD_DIR=${SCAPE_BUILD_DIR:-build}
cd "$BUILD_DIR"
ctest --output-on-failure -j2 "$@"
