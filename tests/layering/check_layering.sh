#!/usr/bin/env bash
# Fails when core/ or render/ includes a gRPC or protobuf header, or core/ a GL header (DESIGN.md).
set -u
root=${1:?usage: check_layering.sh REPO_ROOT}
status=0
for dir in core render; do
  [ -d "$root/$dir" ] || continue
  hits=$(grep -rnE '#include[[:space:]]*[<"](grpc|grpcpp|google/protobuf|scape/v1/)' "$root/$dir" --include='*.h' --include='*.cc' --include='*.cpp' || true)
  if [ -n "$hits" ]; then echo "layering: $dir/ must not include gRPC or protobuf headers:"; echo "$hits"; status=1; fi
done
if [ -d "$root/core" ]; then
  hits=$(grep -rnE '#include[[:space:]]*[<"](GL/|EGL/|GLES|osmesa|OSMesa)' "$root/core" --include='*.h' --include='*.cc' || true)
  if [ -n "$hits" ]; then echo "layering: core/ must not include GL headers:"; echo "$hits"; status=1; fi
  # core links only Eigen, absl, spdlog (and OpenCV later): never the proto or render targets.
  if grep -vE '^[[:space:]]*#' "$root/core/CMakeLists.txt" | grep -qE 'scape_proto|scape_render|gRPC|protobuf|OSMesa'; then
    echo "layering: core/CMakeLists.txt links a higher layer"; status=1
  fi
fi
[ $status -eq 0 ] && echo "layering: ok"
exit $status
