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

// Closest point on triangle (a, b, c) to p in any dimension (Ericson, Real-Time Collision
// Detection §5.1.5, which needs only dot products), with its barycentric coordinates (u, v, w)
// for a, b, c; a degenerate triangle gives a point on it. `Vector` is an Eigen column vector
// (Eigen::Vector3d, Eigen::VectorXd).
template <class Vector>
Vector ClosestPointOnTriangleN(const Vector& p, const Vector& a, const Vector& b, const Vector& c,
                               Eigen::Vector3d* bary) {
  const Vector ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return *bary = {1, 0, 0}, a;
  const Vector bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return *bary = {0, 1, 0}, b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 - d3 != 0 ? d1 / (d1 - d3) : 0.0;  // 0 only for a degenerate triangle
    *bary = {1 - v, v, 0};
    return a + v * ab;
  }
  const Vector cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return *bary = {0, 0, 1}, c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 - d6 != 0 ? d2 / (d2 - d6) : 0.0;
    *bary = {1 - w, 0, w};
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double sum = (d4 - d3) + (d5 - d6);
    const double w = sum != 0 ? (d4 - d3) / sum : 0.0;
    *bary = {0, 1 - w, w};
    return b + w * (c - b);
  }
  if (va + vb + vc == 0) return *bary = {1, 0, 0}, a;  // degenerate: its corner a
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  *bary = {1 - v - w, v, w};
  return a + ab * v + ac * w;
}

// ClosestPointOnTriangleN in 3D.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric);

}  // namespace scape
