#!/usr/bin/env bash
# Checks the layers (DESIGN.md, "Modules"):
#   1. every direct link between the project's targets (LINK_GRAPH, written by CMake) is allowed by
#      tests/layering/layers.txt, and the thin client reaches neither the learner nor the databases;
#   2. every project header a source includes belongs to a target its own target reaches through
#      the link graph (so an include cannot point up, or sideways past the links);
#   3. core/ and render/ include no gRPC or protobuf header, core/ no GL header.
# usage: check_layering.sh REPO_ROOT LINK_GRAPH
set -u
root=${1:?usage: check_layering.sh REPO_ROOT LINK_GRAPH}
graph=${2:?usage: check_layering.sh REPO_ROOT LINK_GRAPH}
table="$root/tests/layering/layers.txt"
[ -f "$graph" ] || { echo "layering: no link graph at $graph (configure first)"; exit 1; }
status=0

declare -A allowed links
while IFS= read -r line; do
  line=${line%%#*}
  [[ $line == *:* ]] || continue
  allowed[${line%%:*}]=" ${line#*:} "
done < "$table"
while IFS= read -r line; do
  [[ $line == *:* ]] || continue
  links[${line%%:*}]=${line#*:}
done < "$graph"

# 1. Direct links.
for target in "${!links[@]}"; do
  if [ -z "${allowed[$target]+x}" ]; then
    echo "layering: target $target is not in $table"; status=1; continue
  fi
  for dep in ${links[$target]}; do
    [[ ${allowed[$target]} == *" $dep "* ]] || {
      echo "layering: $target links $dep, which layers.txt does not allow"; status=1; }
  done
done
for target in "${!allowed[@]}"; do
  [ -n "${links[$target]+x}" ] || { echo "layering: layers.txt names $target, which CMake does not build"; status=1; }
done

# Everything a target reaches through the link graph, itself included.
reach() {
  local -A seen=()
  local queue=("$1") t
  while [ ${#queue[@]} -gt 0 ]; do
    t=${queue[0]}; queue=("${queue[@]:1}")
    [ -n "${seen[$t]+x}" ] && continue
    seen[$t]=1
    for d in ${links[$t]:-}; do queue+=("$d"); done
  done
  echo " ${!seen[*]} "
}
for banned in scape_learn scape_databases; do
  [[ $(reach scape-client) == *" $banned "* ]] && { echo "layering: scape-client reaches $banned"; status=1; }
done

# The target a source file belongs to.
target_of() {
  case $1 in
    core/*) local m=${1#core/}; echo "scape_${m%%/*}" ;;
    render/*) echo scape_render ;;
    proto/model_io*) echo scape_proto ;;
    proto/*) echo scape_service_proto ;;
    server/scaped_main.cc) echo scaped ;;
    server/*) echo scape_server ;;
    client/client_main.cc) echo scape-client ;;
    client/fit_flags*) echo scape_fit_flags ;;
    client/*) echo scape_client ;;
    tools/*) echo scape ;;
  esac
}

# 2. Includes against the link graph.
cd "$root" || exit 1
declare -A reach_of
while IFS= read -r file; do
  target=$(target_of "$file")
  [ -n "$target" ] || continue
  [ -n "${reach_of[$target]+x}" ] || reach_of[$target]=$(reach "$target")
  while IFS= read -r header; do
    owner=$(target_of "$header")
    [ -n "$owner" ] || continue
    [[ ${reach_of[$target]} == *" $owner "* ]] || {
      echo "layering: $file ($target) includes $header ($owner), which $target does not link"; status=1; }
  done < <(grep -oE '^#include "(core|render|proto|server|client)/[^"]+"' "$file" | sed -E 's/^#include "//; s/"$//')
done < <(find core render proto server client tools -name '*.h' -o -name '*.cc' | sort)

# 3. Foreign headers.
for dir in core render; do
  hits=$(grep -rnE '#include[[:space:]]*[<"](grpc|grpcpp|google/protobuf|scape/v1/)' "$dir" --include='*.h' --include='*.cc' || true)
  if [ -n "$hits" ]; then echo "layering: $dir/ must not include gRPC or protobuf headers:"; echo "$hits"; status=1; fi
done
hits=$(grep -rnE '#include[[:space:]]*[<"](GL/|EGL/|GLES|osmesa|OSMesa)' core --include='*.h' --include='*.cc' || true)
if [ -n "$hits" ]; then echo "layering: core/ must not include GL headers:"; echo "$hits"; status=1; fi

[ $status -eq 0 ] && echo "layering: ok (${#links[@]} targets)"
exit $status
