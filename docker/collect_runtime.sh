#!/usr/bin/env bash
# Gathers the runtime image's files into ROOT: scape's three programs in ROOT/usr/local/bin and
# every shared library they load at the path it has here (what ldd resolves, plus the name-service
# modules getaddrinfo loads at run time for DNS names), a non-root user, and, with MODEL, the
# default model at ROOT/opt/scape/default.scape. The Dockerfile's runtime stage copies ROOT over
# debian:bookworm-slim; tests/docker runs the programs chrooted in ROOT, so the set is checked
# without a container runtime.
#   docker/collect_runtime.sh BUILD_DIR ROOT [MODEL]
set -euo pipefail
build=${1:?usage: collect_runtime.sh BUILD_DIR ROOT [MODEL]}
root=${2:?usage: collect_runtime.sh BUILD_DIR ROOT [MODEL]}
model=${3:-}
programs=("$build/tools/scape" "$build/server/scaped" "$build/client/scape-client")
for p in "${programs[@]}"; do
  [[ -x $p ]] || { echo "collect_runtime.sh: $p is not built" >&2; exit 1; }
done
mkdir -p "$root/usr/local/bin" "$root/opt/scape" "$root/etc" "$root/tmp" "$root/dev"
# The merged /usr layout of Debian, first: /lib, /lib64 (and the like) point into /usr.
for d in /lib /lib32 /lib64 /libx32 /bin /sbin; do
  if [[ -L $d && ! -e $root$d ]]; then
    ln -s "$(readlink "$d")" "$root$d"
    mkdir -p "$root/usr/$(basename "$(readlink "$d")")"
  fi
done
chmod 1777 "$root/tmp"
install -m 755 "${programs[@]}" "$root/usr/local/bin/"
# The loader and every library, at their paths (symlinks resolved to the files they name).
libs=$(for p in "${programs[@]}"; do ldd "$p"; done |
  awk '$2 == "=>" && $3 ~ /^\// {print $3} $1 ~ /^\// {print $1}' | sort -u)
# getaddrinfo's modules (dlopen'ed, so ldd does not list them).
[[ -n $libs ]] || { echo "collect_runtime.sh: ldd listed no libraries" >&2; exit 1; }
libc_dir=$(dirname "$(echo "$libs" | grep '/libc\.so\.6$' | head -1)")
nss=$(ls "$libc_dir"/libnss_dns.so.2 "$libc_dir"/libnss_files.so.2 2> /dev/null || true)
for lib in $libs $nss; do
  mkdir -p "$root$(dirname "$lib")"
  cp -L "$lib" "$root$lib"
done
if [[ -n $model ]]; then install -m 644 "$model" "$root/opt/scape/default.scape"; fi
# A non-root user for the daemon, and the files name lookups read.
printf 'root:x:0:0:root:/root:/bin/sh\nscape:x:10001:10001:scape:/opt/scape:/sbin/nologin\n' \
  > "$root/etc/passwd"
printf 'root:x:0:\nscape:x:10001:\n' > "$root/etc/group"
printf 'hosts: files dns\n' > "$root/etc/nsswitch.conf"
printf '127.0.0.1 localhost\n::1 localhost\n' > "$root/etc/hosts"
echo "collect_runtime.sh: $(ls "$root/usr/local/bin" | wc -l) programs, $(echo "$libs $nss" | wc -w) libraries into $root ($(du -sh "$root" | cut -f1))"
