#include "core/geometry/level_of_detail.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/geometry/remesh.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;

// Triangles bucketed by their bounding boxes on a uniform grid, for nearest-triangle queries.
class TriangleGrid {
 public:
  TriangleGrid(const TriMesh& mesh, double cell) : mesh_(mesh), cell_(cell) {
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      Eigen::AlignedBox3d box;
      for (int k = 0; k < 3; ++k) box.extend(Vec3(mesh.vertices.row(mesh.faces(f, k))));
      const Eigen::Vector3i lo = Cell(box.min()), hi = Cell(box.max());
      for (int x = lo.x(); x <= hi.x(); ++x)
        for (int y = lo.y(); y <= hi.y(); ++y)
          for (int z = lo.z(); z <= hi.z(); ++z) cells_[Key({x, y, z})].push_back(f);
    }
  }

  // Nearest triangle and the barycentric coordinates of the nearest point on it.
  int Nearest(const Vec3& p, Vec3* point, Vec3* bary) const {
    const Eigen::Vector3i c = Cell(p);
    double best = std::numeric_limits<double>::infinity();
    int best_f = -1;
    for (int ring = 0; ring < 64; ++ring) {
      for (int x = c.x() - ring; x <= c.x() + ring; ++x)
        for (int y = c.y() - ring; y <= c.y() + ring; ++y)
          for (int z = c.z() - ring; z <= c.z() + ring; ++z) {
            if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != ring)
              continue;
            auto it = cells_.find(Key({x, y, z}));
            if (it == cells_.end()) continue;
            for (int f : it->second) {
              Vec3 b;
              const Vec3 q = ClosestPointOnTriangle(p, mesh_.vertices.row(mesh_.faces(f, 0)),
                                                    mesh_.vertices.row(mesh_.faces(f, 1)),
                                                    mesh_.vertices.row(mesh_.faces(f, 2)), &b);
              const double d = (q - p).squaredNorm();
              if (d < best) {
                best = d;
                best_f = f;
                *point = q;
                *bary = b;
              }
            }
          }
      // Everything within `ring` cells has been seen: a nearer triangle would lie in a cell
      // closer than the best distance.
      if (best_f >= 0 && std::sqrt(best) <= ring * cell_) break;
    }
    return best_f;
  }

 private:
  Eigen::Vector3i Cell(const Vec3& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)),
            static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  static uint64_t Key(const Eigen::Vector3i& c) {
    return (static_cast<uint64_t>(c.x() + (1 << 20)) << 42) |
           (static_cast<uint64_t>(c.y() + (1 << 20)) << 21) |
           static_cast<uint64_t>(c.z() + (1 << 20));
  }

  const TriMesh& mesh_;
  double cell_;
  std::unordered_map<uint64_t, std::vector<int>> cells_;
};

}  // namespace

Vec3 ClosestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                            Vec3* bary) {
  return ClosestPointOnTriangleN<Vec3>(p, a, b, c, bary);
}

void LevelOfDetail::Apply(const Vertices& full, Vertices* out) const { *out = weights * full; }

absl::StatusOr<LevelOfDetail> MakeLevelOfDetail(const TriMesh& full, int target_faces) {
  if (target_faces < 100 || target_faces > full.NumFaces())
    return absl::InvalidArgumentError(absl::StrCat("level of detail: target_faces ", target_faces,
                                                   " must be in [100, ", full.NumFaces(), "]"));
  SCAPE_RETURN_IF_ERROR(CheckClosedManifold(full));
  const double area = SurfaceArea(full);
  // Equilateral triangles of edge L have area √3/4·L²; the remesher's mean edge is about 0.93·L.
  const double edge = 1.07 * std::sqrt(4 * area / (std::sqrt(3.0) * target_faces));
  const TriangleGrid grid(full, std::max(edge, 1e-6));
  const auto project = [&grid](const Vec3& p) {
    Vec3 q, b;
    grid.Nearest(p, &q, &b);
    return q;
  };
  RemeshOptions ro;
  ro.target_edge_length = edge;
  ro.iterations = 10;
  SCAPE_ASSIGN_OR_RETURN(TriMesh coarse, IsotropicRemesh(full, ro, project));
  LevelOfDetail lod;
  lod.faces = coarse.faces;
  std::vector<Eigen::Triplet<double>> trip;
  for (int v = 0; v < coarse.NumVertices(); ++v) {
    Vec3 q, b;
    const int f = grid.Nearest(coarse.vertices.row(v).transpose(), &q, &b);
    for (int k = 0; k < 3; ++k) trip.emplace_back(v, full.faces(f, k), b[k]);
  }
  lod.weights.resize(coarse.NumVertices(), full.NumVertices());
  lod.weights.setFromTriplets(trip.begin(), trip.end());
  return lod;
}

}  // namespace scape
