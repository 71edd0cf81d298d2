#pragma once

// Posture-invariant local coordinates of meshes in one correspondence (seed:
// posture-invariant-shape-analysis §3.2). Every mesh of a family shares one set of faces, so one
// combinatorial Laplacian L (L_ii = −1, L_ij = 1/deg(i) for the one-ring) gives each vertex its
// Laplace offset
//   Δ_i = (1/deg i) Σ_{j ∈ N1(i)} v_j − v_i
// and Δ_i is expressed in the vertex's local orthonormal frame:
//   f1: the area-weighted vertex normal (the normalized sum of the incident faces' cross products);
//   f2: the edge to the vertex's fixed first neighbour (the lowest-numbered one, the same for the
//       whole family), projected onto the tangent plane and normalized;
//   f3: f1 × f2;
// so Δ_i = ω_i¹ f1 + ω_i² f2 + ω_i³ f3. The ω are unchanged by a rigid motion of a vertex's
// one-ring, hence nearly unchanged by a change of posture, which moves most one-rings rigidly. The
// scale s of a mesh is its mean geodesic distance between vertices (core/analysis/geodesic.h); the
// ω themselves scale with the mesh.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// The connectivity a family of meshes shares: each vertex's one-ring (sorted), its first
// neighbour, and its incident faces.
struct LaplaceTopology {
  Faces faces;
  std::vector<std::vector<int>> neighbours;  // per vertex, ascending; neighbours[i][0] is the first
  std::vector<std::vector<int>> incident;    // per vertex, the faces that hold it

  int NumVertices() const { return static_cast<int>(neighbours.size()); }
  // InvalidArgument when a face holds an index outside [0, num_vertices) or a vertex has no
  // neighbour (an isolated vertex has no frame).
  static absl::StatusOr<LaplaceTopology> Create(const Faces& faces, int num_vertices);
};

// Local coordinates ω, one row (ω¹, ω², ω³) per vertex (#V by 3), metres.
using LocalOffsets = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// A vertex's frame (f1, f2, f3) as the columns of a rotation, from its own position `v`, its first
// neighbour's, and the sum `normal_sum` of its incident faces' cross products. Templated on the
// scalar so that the reconstruction differentiates it with jets. Degenerate input (a zero normal,
// an edge along the normal) gives non-finite values.
template <typename T>
Eigen::Matrix<T, 3, 3> LocalFrame(const Eigen::Matrix<T, 3, 1>& v,
                                  const Eigen::Matrix<T, 3, 1>& first,
                                  const Eigen::Matrix<T, 3, 1>& normal_sum) {
  using std::sqrt;
  const Eigen::Matrix<T, 3, 1> n = normal_sum / sqrt(normal_sum.squaredNorm());
  const Eigen::Matrix<T, 3, 1> e = first - v;
  const Eigen::Matrix<T, 3, 1> tangent = e - n * n.dot(e);
  const Eigen::Matrix<T, 3, 1> t = tangent / sqrt(tangent.squaredNorm());
  Eigen::Matrix<T, 3, 3> f;
  f.col(0) = n;
  f.col(1) = t;
  f.col(2) = n.cross(t);
  return f;
}

// Each vertex's frame of a mesh with `topology`'s faces and vertex count: 3 by 3 per vertex,
// (f1 f2 f3) as columns.
std::vector<Eigen::Matrix3d> LocalFrames(const LaplaceTopology& topology, const Vertices& vertices);

// The Laplace offsets Δ = L·V (#V by 3, metres) of a mesh with the topology's vertex count.
Vertices LaplaceOffsets(const LaplaceTopology& topology, const Vertices& vertices);

// The local coordinates ω of a mesh with `topology`'s faces. InvalidArgument when the vertex count
// differs from the topology's or a frame is degenerate (names the vertex).
absl::StatusOr<LocalOffsets> LocalCoordinates(const LaplaceTopology& topology,
                                              const Vertices& vertices);

}  // namespace scape
