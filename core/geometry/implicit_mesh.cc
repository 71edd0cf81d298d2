#include "core/geometry/implicit_mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace scape {
namespace {

constexpr double kMaxCells = 64.0 * 1024 * 1024;
// Interpolation parameters are kept this far from the ends of a grid edge.
constexpr double kMinEdgeFraction = 1e-3;

// Offset (0 or 1 per axis) of cube corner `c`: bit 0 is x, bit 1 is y, bit 2 is z.
Eigen::Vector3i CornerOffset(int c) { return {c & 1, (c >> 1) & 1, (c >> 2) & 1}; }

// The 6 Freudenthal tetrahedra of the unit cube, as corner codes: each walks from corner 0 to
// corner 7 along the axes in one order, so any two of its corners differ by a 0/1 offset.
constexpr std::array<std::array<int, 4>, 6> kTets = {{
    {0, 1, 3, 7},
    {0, 1, 5, 7},
    {0, 2, 3, 7},
    {0, 2, 6, 7},
    {0, 4, 5, 7},
    {0, 4, 6, 7},
}};

// Sign of det(b − a, c − a, d − a) for cube corners a, b, c, d (exact, integer).
int Orientation(int a, int b, int c, int d) {
  const Eigen::Vector3i pa = CornerOffset(a);
  const Eigen::Vector3i u = CornerOffset(b) - pa, v = CornerOffset(c) - pa,
                        w = CornerOffset(d) - pa;
  const int det = u.dot(v.cross(w));
  return det > 0 ? 1 : -1;
}

class Polygonizer {
 public:
  Polygonizer(const Eigen::Vector3d& origin, double cell, const std::array<int64_t, 3>& n,
              const std::vector<double>& values)
      : origin_(origin), cell_(cell), n_(n), values_(values) {}

  // Emits the triangles of the cube whose lowest corner is grid point (i, j, k).
  void Cube(int64_t i, int64_t j, int64_t k) {
    std::array<int64_t, 8> index;
    std::array<double, 8> value;
    int inside = 0;
    for (int c = 0; c < 8; ++c) {
      index[c] = Index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
      value[c] = values_[index[c]];
      if (value[c] < 0) inside |= 1 << c;
    }
    if (inside == 0 || inside == 0xff) return;
    for (const auto& tet : kTets) {
      int mask = 0;
      for (int q = 0; q < 4; ++q) mask |= ((inside >> tet[q]) & 1) << q;
      const int count = __builtin_popcount(mask);
      if (count == 0 || count == 4) continue;
      auto edge = [&](int qa, int qb) { return EdgeVertex(tet[qa], tet[qb], index, value); };
      if (count == 1 || count == 3) {
        // The corner alone on its side, then the others in an even permutation.
        const int lone = count == 1 ? __builtin_ctz(mask) : __builtin_ctz(~mask & 0xf);
        static constexpr int kEven[4][4] = {{0, 1, 2, 3}, {1, 0, 3, 2}, {2, 0, 1, 3}, {3, 0, 2, 1}};
        const int* o = kEven[lone];
        // (lone→o1, lone→o2, lone→o3) faces away from `lone` when the tetrahedron is positive.
        const int s =
            Orientation(tet[o[0]], tet[o[1]], tet[o[2]], tet[o[3]]) * (count == 1 ? 1 : -1);
        const int v1 = edge(o[0], o[1]), v2 = edge(o[0], o[2]), v3 = edge(o[0], o[3]);
        if (s > 0) {
          Emit(v1, v2, v3);
        } else {
          Emit(v1, v3, v2);
        }
      } else {
        // Inside corners a, b and outside corners c, d, in an even permutation.
        static constexpr int kPairs[6][4] = {{0, 1, 2, 3}, {0, 2, 3, 1}, {0, 3, 1, 2},
                                             {1, 2, 0, 3}, {1, 3, 2, 0}, {2, 3, 0, 1}};
        const int* o = nullptr;
        for (const auto& p : kPairs) {
          if (mask == ((1 << p[0]) | (1 << p[1]))) o = p;
        }
        const int s = Orientation(tet[o[0]], tet[o[1]], tet[o[2]], tet[o[3]]);
        // The quad ac → ad → bd → bc faces outward when the tetrahedron is positive.
        const int ac = edge(o[0], o[2]), ad = edge(o[0], o[3]);
        const int bd = edge(o[1], o[3]), bc = edge(o[1], o[2]);
        std::array<int, 4> quad = {ac, ad, bd, bc};
        if (s < 0) std::swap(quad[1], quad[3]);
        // Split along the shorter diagonal.
        if ((vertices_[quad[0]] - vertices_[quad[2]]).squaredNorm() <=
            (vertices_[quad[1]] - vertices_[quad[3]]).squaredNorm()) {
          Emit(quad[0], quad[1], quad[2]);
          Emit(quad[0], quad[2], quad[3]);
        } else {
          Emit(quad[1], quad[2], quad[3]);
          Emit(quad[1], quad[3], quad[0]);
        }
      }
    }
  }

  TriMesh Mesh() const {
    TriMesh mesh;
    mesh.vertices.resize(static_cast<Eigen::Index>(vertices_.size()), 3);
    for (size_t v = 0; v < vertices_.size(); ++v) mesh.vertices.row(v) = vertices_[v].transpose();
    mesh.faces.resize(static_cast<Eigen::Index>(faces_.size()), 3);
    for (size_t f = 0; f < faces_.size(); ++f) {
      mesh.faces.row(f) << faces_[f][0], faces_[f][1], faces_[f][2];
    }
    return mesh;
  }

 private:
  int64_t Index(int64_t i, int64_t j, int64_t k) const { return i + n_[0] * (j + n_[1] * k); }

  Eigen::Vector3d Point(int64_t index) const {
    const int64_t i = index % n_[0], j = (index / n_[0]) % n_[1], k = index / (n_[0] * n_[1]);
    return origin_ + cell_ * Eigen::Vector3d(i, j, k);
  }

  // The vertex on the edge between cube corners ca and cb (one inside, one outside).
  int EdgeVertex(int ca, int cb, const std::array<int64_t, 8>& index,
                 const std::array<double, 8>& value) {
    if (ca > cb) std::swap(ca, cb);
    // In a Freudenthal tetrahedron the lower corner's bits are a subset of the upper's: the edge
    // is (lower grid point, direction bits).
    const int64_t key = index[ca] * 8 + (ca ^ cb);
    const auto [it, inserted] = edge_vertex_.try_emplace(key, static_cast<int>(vertices_.size()));
    if (inserted) {
      const double va = value[ca], vb = value[cb];
      const double t = std::clamp(va / (va - vb), kMinEdgeFraction, 1.0 - kMinEdgeFraction);
      const Eigen::Vector3d pa = Point(index[ca]), pb = Point(index[cb]);
      vertices_.push_back(pa + t * (pb - pa));
    }
    return it->second;
  }

  void Emit(int a, int b, int c) { faces_.push_back({a, b, c}); }

  Eigen::Vector3d origin_;
  double cell_;
  std::array<int64_t, 3> n_;
  const std::vector<double>& values_;
  std::unordered_map<int64_t, int> edge_vertex_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<std::array<int, 3>> faces_;
};

}  // namespace

absl::StatusOr<TriMesh> PolygonizeImplicit(
    const std::function<double(const Eigen::Vector3d&)>& field, const Eigen::AlignedBox3d& box,
    double cell_size) {
  if (!field) return absl::InvalidArgumentError("field is empty");
  if (!(cell_size > 0) || !std::isfinite(cell_size)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell_size must be positive and finite, got ", cell_size));
  }
  if (!box.min().allFinite() || !box.max().allFinite()) {
    return absl::InvalidArgumentError("box is not finite");
  }
  const Eigen::Vector3d extent = box.max() - box.min();
  if (!(extent.minCoeff() > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("box is empty: extent (", extent.x(), ", ",
                                                   extent.y(), ", ", extent.z(), ")"));
  }
  std::array<double, 3> cells_d;
  for (int a = 0; a < 3; ++a) cells_d[a] = std::max(1.0, std::ceil(extent[a] / cell_size - 1e-9));
  const double total_cells = cells_d[0] * cells_d[1] * cells_d[2];
  if (!(total_cells <= kMaxCells)) {
    return absl::InvalidArgumentError(
        absl::StrCat("too many cells: ", cells_d[0], " x ", cells_d[1], " x ", cells_d[2], " > ",
                     static_cast<int64_t>(kMaxCells), "; increase cell_size"));
  }
  const std::array<int64_t, 3> n = {static_cast<int64_t>(cells_d[0]) + 1,
                                    static_cast<int64_t>(cells_d[1]) + 1,
                                    static_cast<int64_t>(cells_d[2]) + 1};
  const Eigen::Vector3d origin = box.min();

  std::vector<double> values(static_cast<size_t>(n[0] * n[1] * n[2]));
  size_t index = 0;
  for (int64_t k = 0; k < n[2]; ++k) {
    for (int64_t j = 0; j < n[1]; ++j) {
      const bool jk_boundary = k == 0 || k == n[2] - 1 || j == 0 || j == n[1] - 1;
      for (int64_t i = 0; i < n[0]; ++i, ++index) {
        const Eigen::Vector3d p = origin + cell_size * Eigen::Vector3d(i, j, k);
        const double v = field(p);
        if (!std::isfinite(v)) {
          return absl::InvalidArgumentError(
              absl::StrCat("field is not finite at (", p.x(), ", ", p.y(), ", ", p.z(), ")"));
        }
        if (v <= 0 && (jk_boundary || i == 0 || i == n[0] - 1)) {
          return absl::InvalidArgumentError(
              absl::StrCat("field is negative on the box boundary at (", p.x(), ", ", p.y(), ", ",
                           p.z(), "): value ", v, "; enlarge the box"));
        }
        values[index] = v;
      }
    }
  }

  Polygonizer polygonizer(origin, cell_size, n, values);
  for (int64_t k = 0; k + 1 < n[2]; ++k) {
    for (int64_t j = 0; j + 1 < n[1]; ++j) {
      for (int64_t i = 0; i + 1 < n[0]; ++i) polygonizer.Cube(i, j, k);
    }
  }
  TriMesh mesh = polygonizer.Mesh();
  if (mesh.NumFaces() == 0) {
    return absl::InvalidArgumentError(
        "no surface found: the field is positive at every grid point (cell_size too large?)");
  }
  return mesh;
}

}  // namespace scape
