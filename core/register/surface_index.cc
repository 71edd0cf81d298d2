#include "core/register/surface_index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <nanoflann.hpp>

#include "absl/strings/str_cat.h"
#include "core/geometry/level_of_detail.h"
#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;

// nanoflann's view of the target's points.
struct PointCloudAdaptor {
  const Vertices* points;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points->rows()); }
  double kdtree_get_pt(size_t i, size_t d) const { return (*points)(static_cast<int>(i), d); }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloudAdaptor>,
                                        PointCloudAdaptor, 3, uint32_t>;

constexpr int kMaxNeighbours = 32;

}  // namespace

struct SurfaceIndex::Impl {
  TargetSurface target;
  // The points the tree holds: a mesh's vertices used by a face (so that every neighbour found has
  // triangles), or all of a cloud's; `tree_index` maps the tree's indices back to the target's.
  Vertices tree_points;
  std::vector<int> tree_index;
  PointCloudAdaptor adaptor{nullptr};
  std::unique_ptr<KdTree> tree;
  Vertices face_normals;                       // #F by 3
  std::vector<std::vector<int>> vertex_faces;  // per point, its faces
  // Per face, bit k set when the edge opposite corner k (between corners k+1 and k+2) is a
  // boundary edge; bit 3 + k when corner k is a boundary vertex.
  std::vector<uint8_t> face_boundary;
  double resolution = 0;

  // The k nearest points (k <= kMaxNeighbours) into idx, as the target's indices; returns their
  // count.
  int Nearest(const Vec3& p, int k, uint32_t* idx) const {
    double d2[kMaxNeighbours];
    const int found = static_cast<int>(tree->knnSearch(p.data(), static_cast<size_t>(k), idx, d2));
    for (int j = 0; j < found; ++j) idx[j] = static_cast<uint32_t>(tree_index[idx[j]]);
    return found;
  }
};

SurfaceIndex::SurfaceIndex(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SurfaceIndex::SurfaceIndex(SurfaceIndex&&) noexcept = default;
SurfaceIndex& SurfaceIndex::operator=(SurfaceIndex&&) noexcept = default;
SurfaceIndex::~SurfaceIndex() = default;

absl::StatusOr<SurfaceIndex> SurfaceIndex::Build(TargetSurface target, const std::string& what) {
  const int n = static_cast<int>(target.points.rows());
  if (n < 4) return absl::InvalidArgumentError(absl::StrCat(what, ": ", n, " points (need >= 4)"));
  if (!target.points.allFinite()) {
    for (int i = 0; i < n; ++i)
      if (!target.points.row(i).allFinite())
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": point ", i, " has a non-finite coordinate"));
  }
  auto impl = std::make_unique<Impl>();
  const int nf = static_cast<int>(target.faces.rows());
  if (nf > 0) {
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        if (target.faces(f, k) < 0 || target.faces(f, k) >= n)
          return absl::InvalidArgumentError(absl::StrCat(what, ": face ", f, " has vertex index ",
                                                         target.faces(f, k), " outside [0, ", n,
                                                         ")"));
    const TriMesh mesh{target.points, target.faces};
    impl->face_normals = FaceNormals(mesh);
    if (target.normals.rows() == 0) target.normals = VertexNormals(mesh);
    impl->vertex_faces = VertexFaces(target.faces, n);
    impl->face_boundary.assign(nf, 0);
    std::vector<uint8_t> boundary_vertex(n, 0);
    double edge_sum = 0;
    const std::vector<EdgeFaces> edges = EdgesWithFaces(target.faces);
    for (const EdgeFaces& e : edges) {
      edge_sum += (target.points.row(e.v0) - target.points.row(e.v1)).norm();
      if (e.f1 >= 0) continue;
      boundary_vertex[e.v0] = boundary_vertex[e.v1] = 1;
      for (int k = 0; k < 3; ++k) {
        const int a = target.faces(e.f0, (k + 1) % 3), b = target.faces(e.f0, (k + 2) % 3);
        if ((a == e.v0 && b == e.v1) || (a == e.v1 && b == e.v0))
          impl->face_boundary[e.f0] |= 1 << k;
      }
    }
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        if (boundary_vertex[target.faces(f, k)]) impl->face_boundary[f] |= 8 << k;
    impl->resolution = edges.empty() ? 0 : edge_sum / static_cast<double>(edges.size());
  } else {
    if (target.normals.rows() != n)
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": a point cloud needs one normal per point (", target.normals.rows(),
                       " for ", n, " points); give a mesh or a cloud with normals"));
    for (int i = 0; i < n; ++i) {
      const double len = target.normals.row(i).norm();
      if (!std::isfinite(len) || len < 1e-12)
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": point ", i, " has a zero or non-finite normal"));
      target.normals.row(i) /= len;
    }
  }
  impl->target = std::move(target);
  // A mesh's vertices count when a face of non-zero area uses them.
  for (int i = 0; i < n; ++i) {
    bool used = nf == 0;
    for (size_t k = 0; !used && k < (nf > 0 ? impl->vertex_faces[i].size() : 0); ++k)
      used = impl->face_normals.row(impl->vertex_faces[i][k]).squaredNorm() > 0;
    if (used) impl->tree_index.push_back(i);
  }
  if (impl->tree_index.size() < 4)
    return absl::InvalidArgumentError(absl::StrCat(what, ": its faces of non-zero area use ",
                                                   impl->tree_index.size(),
                                                   " vertices (need >= 4)"));
  impl->tree_points.resize(impl->tree_index.size(), 3);
  for (size_t k = 0; k < impl->tree_index.size(); ++k)
    impl->tree_points.row(k) = impl->target.points.row(impl->tree_index[k]);
  impl->adaptor.points = &impl->tree_points;
  impl->tree =
      std::make_unique<KdTree>(3, impl->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  if (nf == 0) {
    // Mean spacing: each point's nearest other point, over a sample.
    const int step = std::max(1, n / 2000);
    double sum = 0;
    int count = 0;
    for (int i = 0; i < n; i += step) {
      uint32_t idx[2];
      if (impl->Nearest(impl->target.points.row(i).transpose(), 2, idx) < 2) continue;
      sum += (impl->target.points.row(idx[1]) - impl->target.points.row(i)).norm();
      ++count;
    }
    impl->resolution = count > 0 ? sum / count : 0;
  }
  return SurfaceIndex(std::move(impl));
}

bool SurfaceIndex::Closest(const Vec3& p, const Vec3& n, double min_cos, SurfaceMatch* match,
                           int neighbours) const {
  const Impl& s = *impl_;
  uint32_t idx[kMaxNeighbours];
  const int found = s.Nearest(p, std::clamp(neighbours, 1, kMaxNeighbours), idx);
  double best = std::numeric_limits<double>::infinity();
  if (s.target.faces.rows() == 0) {
    for (int j = 0; j < found; ++j) {
      const Vec3 nt = s.target.normals.row(idx[j]);
      if (nt.dot(n) < min_cos) continue;
      const Vec3 q = s.target.points.row(idx[j]);
      const double d = (q - p).squaredNorm();
      if (d < best) {
        best = d;
        match->point = q;
        match->normal = nt;
        match->on_boundary = false;
      }
    }
  } else {
    // Each face once: the incident faces of nearby vertices overlap.
    int seen[kMaxNeighbours * 12];
    int num_seen = 0;
    for (int j = 0; j < found; ++j) {
      for (int f : s.vertex_faces[idx[j]]) {
        if (std::find(seen, seen + num_seen, f) != seen + num_seen) continue;
        if (num_seen < kMaxNeighbours * 12) seen[num_seen++] = f;
        const Vec3 nt = s.face_normals.row(f);
        if (nt.squaredNorm() == 0) continue;  // a degenerate (zero-area) face
        if (nt.dot(n) < min_cos) continue;
        Vec3 bary;
        const Vec3 q = ClosestPointOnTriangle(p, s.target.points.row(s.target.faces(f, 0)),
                                              s.target.points.row(s.target.faces(f, 1)),
                                              s.target.points.row(s.target.faces(f, 2)), &bary);
        const double d = (q - p).squaredNorm();
        if (!(d < best)) continue;
        best = d;
        match->point = q;
        match->normal = nt;
        match->face = f;
        match->barycentric = bary;
        // On an edge opposite corner k when bary[k] is 0; at corner k when bary[k] is 1.
        const uint8_t flags = s.face_boundary[f];
        bool rim = false;
        for (int k = 0; k < 3; ++k) {
          if ((flags & (1 << k)) && bary[k] <= 1e-9) rim = true;
          if ((flags & (8 << k)) && bary[k] >= 1 - 1e-9) rim = true;
        }
        match->on_boundary = rim;
      }
    }
  }
  if (!std::isfinite(best)) return false;
  match->distance = std::sqrt(best);
  return true;
}

double SurfaceIndex::Distance(const Vec3& p) const {
  SurfaceMatch m;
  return Closest(p, Vec3::UnitZ(), -2.0, &m) ? m.distance : std::numeric_limits<double>::infinity();
}

const TargetSurface& SurfaceIndex::target() const { return impl_->target; }
bool SurfaceIndex::is_mesh() const { return impl_->target.faces.rows() > 0; }
double SurfaceIndex::resolution() const { return impl_->resolution; }

}  // namespace scape
