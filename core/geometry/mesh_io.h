#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// An OBJ file's triangles with the group (`g`) or object (`o`) each face was declared under.
struct ObjMesh {
  TriMesh mesh;
  // Names of the groups in order of first appearance; faces before any `g`/`o` line are in "".
  std::vector<std::string> group_names;
  // #F group index of each face into group_names.
  std::vector<int> face_group;
};

// Reads a Wavefront OBJ file: `v` and `f` lines (forms a, a/b, a//c, a/b/c; negative indices
// relative), polygons triangulated as fans; texture, normal, material and smoothing lines ignored.
// Errors name the file, the line and the problem.
absl::StatusOr<ObjMesh> ReadObj(const std::string& path);

// Writes vertices and faces as OBJ with full double precision.
absl::Status WriteObj(const std::string& path, const TriMesh& mesh);

// Reads a PLY file (ascii, binary_little_endian or binary_big_endian 1.0). Takes x, y, z of the
// `vertex` element (any numeric type) and the `vertex_indices`/`vertex_index` list of `face`
// (polygons triangulated as fans); other properties and elements are skipped. Errors name the file
// and the line (ascii, header) or byte offset (binary) of the problem.
absl::StatusOr<TriMesh> ReadPly(const std::string& path);

// Writes PLY, binary little endian (double vertices, int32 indices) or ascii with 17 significant
// digits.
absl::Status WritePly(const std::string& path, const TriMesh& mesh, bool binary = true);

// Reads or writes by the file's extension (.obj or .ply, case-insensitive).
absl::StatusOr<TriMesh> ReadMesh(const std::string& path);
absl::Status WriteMesh(const std::string& path, const TriMesh& mesh);

}  // namespace scape
