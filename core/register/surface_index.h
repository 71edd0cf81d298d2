#pragma once
// A registration target and its closest-point queries. The target is a triangle mesh (a scan or a
// remeshed body) or a point cloud with normals (no faces). A query returns the closest point of
// the target whose normal lies within a given angle of the query's normal ("compatible" points,
// seed: kinematic-consensus-correspondence §3.2): on a mesh, the closest point on the triangles
// incident to the query's nearest target vertices (a k-d tree over the vertices, nanoflann), so a
// point inside a triangle is found, not only its corners; on a point cloud, the nearest compatible
// point. Matches on a mesh's boundary edges (the rims of holes a scanner left) are flagged, so
// that a registration can ignore them (§3.3).
#include <memory>
#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

// What a registration fits to. Metres, any frame (the source's).
struct TargetSurface {
  Vertices points;   // #P by 3
  Vertices normals;  // #P by 3, outward; empty for a mesh (then computed from its faces)
  Faces faces;       // #F by 3, counter-clockwise seen from outside; empty for a point cloud
};

// The closest compatible point of a query.
struct SurfaceMatch {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // on the target, metres
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // the target's unit normal there
  double distance = 0;                               // from the query, metres
  bool on_boundary = false;  // the point lies on a boundary edge or vertex of the mesh
  int face = -1;             // the mesh triangle holding the point (−1 on a point cloud)
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  // of `point` in `face`'s corners
};

class SurfaceIndex {
 public:
  // Checks the target (at least 4 points, finite coordinates, face indices in range, faces using at
  // least 4 vertices, a point cloud with one non-zero normal per point; a mesh's normals are its
  // faces') and builds the index. Zero-area faces are skipped, and vertices no other face uses are
  // never matched. Errors name `what` (e.g. the scan's file) and the fault.
  static absl::StatusOr<SurfaceIndex> Build(TargetSurface target, const std::string& what);

  SurfaceIndex(SurfaceIndex&&) noexcept;
  SurfaceIndex& operator=(SurfaceIndex&&) noexcept;
  ~SurfaceIndex();

  // The closest point to `p` among those whose normal n_t satisfies n_t · n >= min_cos (n a unit
  // normal; min_cos = −1 accepts every point), searched around the `neighbours` target vertices
  // nearest `p`. False when none of them is compatible. Safe to call from several threads.
  bool Closest(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double min_cos,
               SurfaceMatch* match, int neighbours = 8) const;

  // The distance to the closest point regardless of normals (the distance a map of the fit's
  // error shows), searched around the 8 nearest target vertices like Closest.
  double Distance(const Eigen::Vector3d& p) const;

  const TargetSurface& target() const;
  bool is_mesh() const;
  // Mean edge length of the mesh, or mean nearest-neighbour spacing of the cloud, metres (the
  // scan's resolution).
  double resolution() const;

 private:
  struct Impl;
  explicit SurfaceIndex(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace scape
