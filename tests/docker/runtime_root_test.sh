#!/usr/bin/env bash
# The runtime image's file set without a container runtime: docker/collect_runtime.sh gathers the
# programs and their libraries into a root, and the programs run chrooted in it as the image's
# non-root user: learn a tube model, serve it (OSMesa renderer, so its dlopen'ed parts are there
# too), answer grpc.health.v1 through a DNS name, stream a synthetic capture and render a body.
# Needs root for chroot and mknod (CI runs as root); skips (77) with a message otherwise.
set -euo pipefail
build=${1:?usage: runtime_root_test.sh BUILD_DIR}
here=$(cd "$(dirname "$0")/../.." && pwd)
if [[ $(id -u) -ne 0 ]]; then
  echo "runtime_root_test: SKIP: needs root (chroot, mknod)"; exit 77
fi
root=$(mktemp -d)
chmod 755 "$root"
pid=
cleanup() {
  [[ -n $pid ]] && kill -9 "$pid" 2> /dev/null || true
  rm -rf "$root"
}
trap cleanup EXIT
fail() { echo "runtime_root_test: FAIL: $*" >&2; exit 1; }
"$here/docker/collect_runtime.sh" "$build" "$root" > /dev/null
mknod -m 666 "$root/dev/null" c 1 3
mknod -m 444 "$root/dev/urandom" c 1 9
run() { HOME=/tmp XDG_CACHE_HOME=/tmp chroot --userspec=10001:10001 "$root" "$@"; }
run /usr/local/bin/scaped --version | grep -q . || fail "scaped --version"
run /usr/local/bin/scape tube-model --out /tmp/tube.scape --rings 30 --segments 20 --parts 3 \
  --betas 3 > /dev/null || fail "scape tube-model"
run /usr/local/bin/scape synth --model /tmp/tube.scape --motion random --frames 3 --width 80 \
  --height 60 --camera-height 1.0 --target-height 0.5 --fov 50 --out /tmp/cap > /dev/null \
  || fail "scape synth"
# chroot execs the daemon: $! is scaped itself.
HOME=/tmp XDG_CACHE_HOME=/tmp chroot --userspec=10001:10001 "$root" /usr/local/bin/scaped \
  --model /tmp/tube.scape --listen-address 127.0.0.1:0 --port-file /tmp/port --renderer osmesa \
  --worker-threads 1 --log-level warn &
pid=$!
for _ in $(seq 600); do [[ -s $root/tmp/port ]] && break; sleep 0.1; done
[[ -s $root/tmp/port ]] || fail "scaped wrote no port file"
port=$(cat "$root/tmp/port")
# Through the name (the name-service modules): its IPv4 address serves (an IPv6 one, when the name
# has one, does not: the daemon listens on 127.0.0.1).
run /usr/local/bin/scape-client --server "localhost:$port" health > "$root/tmp/health" || true
grep -q "^127.0.0.1:$port (localhost:$port) SERVING$" "$root/tmp/health" \
  || fail "health through the name localhost: $(cat "$root/tmp/health")"
c=(/usr/local/bin/scape-client --server "127.0.0.1:$port")
run "${c[@]}" stream --capture /tmp/cap --out /tmp/s --particles 40 --layers 5 \
  --track-particles 24 --track-layers 3 --threads 1 --no-progress > /dev/null 2>&1 || fail "stream"
[[ $(wc -l < "$root/tmp/s/frames.jsonl") -eq 3 ]] || fail "stream: frames.jsonl"
head -1 "$root/tmp/s/frames.jsonl" > "$root/tmp/body.json"
run "${c[@]}" render --rig /tmp/cap/rig.json --body /tmp/body.json --out /tmp/r > /dev/null \
  || fail "render (OSMesa)"
[[ -s $root/tmp/r/cam03.png ]] || fail "render wrote no silhouette"
kill -TERM "$pid"
wait "$pid" || fail "scaped exited $? after SIGTERM"
pid=
echo "runtime_root_test: ok ($(du -sh --exclude=tmp "$root" | cut -f1) runtime root)"
