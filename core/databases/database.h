#pragma once

// A body database: meshes in correspondence with one template (same vertices, same triangles), the
// template's part labels and skeleton, and per mesh its subject, pose, set and optional ground
// truth. SCAPE learning (seed: scape-shape-and-pose-from-images §3) reads a `pose` set (one subject
// in many poses) for the pose regressors and a `shape` set (many subjects in a standard pose) for
// the shape PCA.
//
// On disk a database is a folder with `database.json` and the meshes (PLY or OBJ) it names:
//   {
//     "format": "scape-database", "format_version": 1,
//     "name": "...", "source": "...", "units": "m", "up": [0, 0, 1],
//     "template": {"mesh": "template.ply", "face_parts": [#F part indices],
//                  "joints": [{"name": "pelvis", "parent": -1, "position": [x, y, z],
//                              "frame": [9 values, row-major, optional],
//                              "dofs": [{"axis": 0, "min": -0.5, "max": 1.0}, ...]}, ...],
//                  "skin_weights": [[joint, weight, joint, weight, ...] per vertex] (optional)},
//     "meshes": [{"file": "pose/0001.ply", "subject": "s0", "pose": "walk_3", "set": "pose",
//                 "body_pose": [...], "global_orient": [3], "transl": [3],     (optional)
//                 "measurements": {"height": 1.75, ...}}, ...]                  (optional, SI)
//   }
// Paths are relative to the folder. Errors name the file and the field at fault.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/geometry/mesh.h"

namespace scape {

// Which learning step a mesh feeds.
enum class DatabaseSet {
  kPose,   // the pose subject in one of many poses (pose regressors Q)
  kShape,  // one of many subjects in the standard pose (shape deformations D and their PCA)
};

// One registered mesh of the database.
struct DatabaseMesh {
  std::string file;     // path relative to the folder, also the mesh's name in messages
  std::string subject;  // subject identifier; the pose set has one subject
  std::string pose;     // pose name ("rest" for the standard pose)
  DatabaseSet set = DatabaseSet::kPose;
  Vertices vertices;  // #V by 3, metres, in the template's correspondence, body frame
  // Ground-truth pose in the template skeleton's DOFs when known (generated data).
  std::optional<BodyParams> params;
  // Ground-truth measurements (metres, m³, kg), keyed by name, when known.
  std::map<std::string, double> measurements;
};

struct Database {
  std::string name;    // short identifier, e.g. "procedural"
  std::string source;  // where the data came from, free text
  // The template: mesh in the standard pose (body frame, metres, +Z up, facing +Y), its parts and
  // skeleton. Parts share the skeleton's joint indices.
  TriMesh template_mesh;
  std::vector<int> face_part;  // #F
  std::vector<Joint> joints;   // a valid Skeleton's joints
  // Optional linear-blend skin weights (#V by #J, rows summing to 1), for the skinning baseline.
  Eigen::SparseMatrix<double, Eigen::RowMajor> skin_weights;
  std::vector<DatabaseMesh> meshes;

  // Indices of the meshes of one set, in order.
  std::vector<int> MeshesOf(DatabaseSet set) const;
  // Checks sizes (every mesh has the template's vertex count; face parts and weights match),
  // finite values, a valid skeleton, at least one mesh; names the mesh and field at fault.
  absl::Status Validate() const;
};

// Writes `database.json` and one binary PLY per mesh (its `file`, directories created) into
// `folder`, plus the template as `template.ply`.
absl::Status WriteDatabase(const std::string& folder, const Database& db);

// Reads a database folder: the manifest, the template and every mesh, and validates them. Meshes
// whose triangles differ from the template's are rejected (they are not in correspondence).
absl::StatusOr<Database> ReadDatabase(const std::string& folder);

}  // namespace scape
