#pragma once

// A coarse level of detail of a mesh whose vertices follow the full mesh: each coarse vertex is a
// fixed barycentric combination of the three vertices of the full-mesh triangle nearest to it, so
// that any deformation of the full mesh (a synthesized body) carries the coarse mesh along. Used
// to render cheap silhouettes in the early layers of the annealed search.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "absl/status/statusor.h"

#include "core/geometry/mesh.h"

namespace scape {

struct LevelOfDetail {
  Faces faces;  // #F_lod by 3, counter-clockwise seen from outside
  // #V_lod by #V_full, three barycentric weights per row (non-negative, summing to 1).
  Eigen::SparseMatrix<double, Eigen::RowMajor> weights;

  int NumVertices() const { return static_cast<int>(weights.rows()); }
  // Coarse vertices of a deformed full mesh (#V_full by 3) into `out` (#V_lod by 3).
  void Apply(const Vertices& full, Vertices* out) const;
};

// Remeshes `full` (closed manifold) isotropically to about `target_faces` triangles, projecting
// onto the full surface, and binds every coarse vertex to its nearest full triangle. The coarse
// mesh has the full mesh's topology. Errors: target_faces outside [100, #F_full], a non-manifold
// input.
absl::StatusOr<LevelOfDetail> MakeLevelOfDetail(const TriMesh& full, int target_faces);

// Closest point on triangle (a, b, c) to p, with its barycentric coordinates (u, v, w) for a, b, c.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric);

}  // namespace scape
