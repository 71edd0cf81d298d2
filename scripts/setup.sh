#!/usr/bin/env bash
# Installs what scape needs from Debian's packages, configures and builds it (Release, -j2), then runs
# the main job on the embedded default model. Idempotent: a second run only rebuilds what changed.
#   scripts/setup.sh            install, build, run the main job
#   scripts/setup.sh --no-run   install and build only (what scripts/test.sh uses)
# Environment: SCAPE_BUILD_DIR (default build), SCAPE_CMAKE_ARGS (extra -D options).
#
# Libraries beyond the fixed set, each replacing code we would otherwise write by hand:
#   libcli11-dev        command-line parsing for scape, scaped and scape-client
#   nlohmann-json3-dev  JSON manifests, reports and results
#   libmetis-dev        METIS nested-dissection ordering: least fill for the synthesis factorization
#   libceres-dev        Ceres' L-BFGS gradient solver and its jets (the shape analysis' reconstruction)
#   libtomlplusplus-dev TOML parsing: Pose2Sim's Calib.toml calibrations
#   libtinygltf-dev     glTF 2.0 binaries: the animated results Blender and browsers open
#   python3-grpcio python3-protobuf python3-numpy python3-pil
#                       the Python client (client/python) and its generated stubs; PIL decodes and
#                       encodes its PNG masks
#   chromium            headless browser: the test that opens the fit report page
#   libcpp-httplib-dev  HTTP server of the daemon's Prometheus endpoint (and the tests' client)
#   curl python3-prometheus-client
#                       the tests scrape that endpoint as operators do and parse it with
#                       Prometheus' own parser
#   python3-kubernetes python3-yaml openssl
#                       the offline check of docker/k8s against the Kubernetes API's schema, and
#                       the certificates of its TLS daemon
#   nodejs npm          the Khronos glTF-Validator (npm's gltf-validator, pinned in
#                       tools/gltf_validator/package-lock.json) that checks motion.glb in the tests
set -euo pipefail
cd "$(dirname "$0")/.."

run_main_job=1
for arg in "$@"; do
  case "$arg" in
    --no-run) run_main_job=0 ;;
    *) echo "setup.sh: unknown argument '$arg' (expected --no-run)" >&2; exit 2 ;;
  esac
done

fail() { echo "setup.sh: FAILED: $*" >&2; exit 1; }

PACKAGES=(
  build-essential cmake pkg-config git
  libeigen3-dev libopencv-dev libosmesa6-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libspdlog-dev libabsl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libcli11-dev libmetis-dev libceres-dev
  libtomlplusplus-dev libtinygltf-dev libnanoflann-dev
  python3-grpcio python3-protobuf python3-numpy python3-pil
  chromium
  libcpp-httplib-dev curl python3-prometheus-client
  python3-kubernetes python3-yaml openssl
  nodejs
)
# npm comes with some builds of nodejs (NodeSource's) and as its own package with Debian's.
command -v npm > /dev/null || PACKAGES+=(npm)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup.sh: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || fail "need root (or sudo) to install: ${missing[*]}"
    SUDO=sudo
  fi
  $SUDO apt-get update -qq || fail "apt-get update"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" \
    || fail "apt-get install ${missing[*]}"
fi

BUILD_DIR=${SCAPE_BUILD_DIR:-build}
# shellcheck disable=SC2086  # SCAPE_CMAKE_ARGS is a list of -D options
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release ${SCAPE_CMAKE_ARGS:-} > "$BUILD_DIR.configure.log" 2>&1 \
  || { cat "$BUILD_DIR.configure.log" >&2; fail "cmake configure (log: $BUILD_DIR.configure.log)"; }
cmake --build "$BUILD_DIR" -j2 || fail "build"
echo "setup.sh: built into $BUILD_DIR/"

# The glTF validator the tests run, as its lock file pins it; without the registry its test skips.
validator=tools/gltf_validator
if [ ! -f "$validator/node_modules/.package-lock.json" ] \
    || [ "$validator/package-lock.json" -nt "$validator/node_modules/.package-lock.json" ]; then
  (cd "$validator" && npm ci --no-audit --no-fund --loglevel=error > /dev/null) \
    || echo "setup.sh: warning: could not install the glTF validator from the npm registry" \
            "(its test will skip)" >&2
fi

if [ "$run_main_job" -eq 1 ]; then
  scripts/main_job.sh || fail "main job"
fi
