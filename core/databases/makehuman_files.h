#pragma once

// Readers of MakeHuman's data files (core/databases/makehuman.h describes the data folder): the
// base mesh (3dobjs/base.obj), shape targets (targets/**/*.target), the default skeleton
// (rigs/default.mhskel), its skin weights (rigs/default_weights.mhw) and the modifier lists
// (modifiers/*_modifiers.json). Everything stays in MakeHuman's frame (+Y up, facing +Z, left +X)
// and units (decimetres); errors name the file and the problem. Internal to the MakeHuman importer.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape::makehuman_internal {

// MakeHuman's length unit in metres: it works in decimetres.
inline constexpr double kMetresPerUnit = 0.1;

// The project's body frame from MakeHuman's (+Y up, facing +Z, left +X): (x, y, z) → (−x, z, y).
Eigen::Matrix3d BodyFromMakeHuman();

// A MakeHuman target: sparse offsets of the base mesh's vertices (MakeHuman frame, decimetres).
struct Target {
  std::vector<int32_t> index;  // vertex indices into the base mesh
  std::vector<float> delta;    // 3 per index: dx, dy, dz
};

// Parses a target file: "index dx dy dz" lines, '#' starting a comment line, every index in
// [0, num_vertices).
absl::StatusOr<Target> ReadTarget(const std::string& path, int num_vertices);

// base.obj: every vertex (body, helper geometry, joint cubes) and the `body` group's triangles,
// which use exactly the vertices 0 … num_body − 1.
struct BaseMesh {
  Vertices vertices;  // #V by 3, all of the file's vertices, MakeHuman frame, decimetres
  Faces faces;        // #F by 3, the body's triangles
  int num_body = 0;   // the body's vertices are the first num_body rows
};

// Reads base.obj; InvalidArgument when the body group is missing, empty or not the first vertices.
absl::StatusOr<BaseMesh> ReadBaseMesh(const std::string& path);

// The skeleton file (default.mhskel): joints as groups of base-mesh vertices, and bones with a head
// joint and a parent.
struct SkeletonFile {
  std::vector<std::vector<int>> joint_vertices;  // per joint, its vertex group (joint cube)
  std::vector<std::string> bone_names;           // every bone after its parent, the root first
  std::vector<int> bone_parent;                  // index into bone_names; −1 for the root
  std::vector<int> bone_head;                    // index into joint_vertices
  std::map<std::string, int> bone_index;         // name → index into bone_names
};

// Reads a skeleton file whose vertex groups index a mesh of `num_vertices` vertices; the bones are
// reordered parents first (breadth first from the single root).
absl::StatusOr<SkeletonFile> ReadSkeletonFile(const std::string& path, int num_vertices);

// Per-vertex skin weights in compressed rows, normalized so that each vertex's sum to 1.
struct SkinWeights {
  std::vector<int> offset;     // #V + 1: vertex v's influences are [offset[v], offset[v + 1])
  std::vector<int> bone;       // bone index of each influence, ascending within a vertex
  std::vector<double> weight;  // weight of each influence, > 0
};

// Reads a weights file (default_weights.mhw) for the bones of `bone_index`: the first `num_body`
// of the mesh's `num_vertices` vertices keep their influences, each must have one.
absl::StatusOr<SkinWeights> ReadSkinWeights(const std::string& path,
                                            const std::map<std::string, int>& bone_index,
                                            int num_body, int num_vertices);

// A modifier other than the macros: a target pair (value in [−1, 1]) or one target ([0, 1]).
struct ModifierDef {
  std::string name;   // "<group>/<target>-<min>|<max>" or "<group>/<target>"
  std::string group;  // "measure", "armslegs", …
  std::string base;   // "<target>", e.g. "l-upperarm-fat"
  std::string minus;  // relative target path for negative values; empty when one-sided
  std::string plus;   // relative target path for positive values (or the single target)
};

// The non-macro modifiers of a data folder whose targets exist there, in the files' order.
struct Modifiers {
  std::vector<ModifierDef> list;
  std::map<std::string, int> index;  // name → index into list
};

// Reads modifiers/modeling_modifiers.json, measurement_modifiers.json and (when present)
// bodyshapes_modifiers.json under `data_dir`, keeping the first definition of each name.
absl::StatusOr<Modifiers> ReadModifiers(const std::string& data_dir);

}  // namespace scape::makehuman_internal
