#include "core/analysis/geodesic.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <random>

#include <Eigen/Core>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"

namespace scape {
namespace {

// The distance at C from fixed A and B (distances da, db) through their triangle, unfolded.
double TriangleUpdate(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                      double da, double db) {
  const double ab = (b - a).norm(), ac = (c - a).norm(), bc = (c - b).norm();
  const double edges = std::min(da + ac, db + bc);
  if (!(ab > 0)) return edges;
  // A = (0, 0), B = (ab, 0), C above the axis, the source below it.
  const double xc = (ac * ac - bc * bc + ab * ab) / (2 * ab);
  const double yc = std::sqrt(std::max(0.0, ac * ac - xc * xc));
  const double xs = (da * da - db * db + ab * ab) / (2 * ab);
  const double ys2 = da * da - xs * xs;
  if (ys2 < 0 || !(yc > 0)) return edges;
  const double ys = -std::sqrt(ys2);
  // Where SC crosses AB.
  const double t = -ys / (yc - ys);
  const double x = xs + t * (xc - xs);
  if (x < 0 || x > ab) return edges;
  return std::min(edges, std::hypot(xc - xs, yc - ys));
}

absl::Status CheckMesh(const TriMesh& mesh) {
  const int n = mesh.NumVertices();
  for (int f = 0; f < mesh.NumFaces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= n)
        return absl::InvalidArgumentError(absl::StrCat("geodesics: face ", f, " holds vertex ",
                                                       mesh.faces(f, k), ", outside [0, ", n, ")"));
  return absl::OkStatus();
}

// Marches from `source` with the faces each vertex is in (`incident`) into `dist`.
void March(const TriMesh& mesh, const std::vector<std::vector<int>>& incident, int source,
           std::vector<double>* dist) {
  const int n = mesh.NumVertices();
  dist->assign(n, std::numeric_limits<double>::infinity());
  std::vector<char> fixed(n, 0);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
  (*dist)[source] = 0;
  heap.emplace(0.0, source);
  const auto point = [&](int i) -> Eigen::Vector3d { return mesh.vertices.row(i).transpose(); };
  while (!heap.empty()) {
    const auto [d, u] = heap.top();
    heap.pop();
    if (fixed[u] || d > (*dist)[u]) continue;
    fixed[u] = 1;
    for (const int f : incident[u]) {
      for (int k = 0; k < 3; ++k) {
        const int w = mesh.faces(f, k);
        if (fixed[w]) continue;
        const int x = mesh.faces(f, 0) + mesh.faces(f, 1) + mesh.faces(f, 2) - u - w;
        double candidate = d + (point(w) - point(u)).norm();
        if (fixed[x] && x != u)
          candidate =
              std::min(candidate, TriangleUpdate(point(u), point(x), point(w), d, (*dist)[x]));
        if (candidate < (*dist)[w]) {
          (*dist)[w] = candidate;
          heap.emplace(candidate, w);
        }
      }
    }
  }
}

}  // namespace

absl::StatusOr<std::vector<double>> GeodesicDistances(const TriMesh& mesh, int source) {
  if (source < 0 || source >= mesh.NumVertices())
    return absl::InvalidArgumentError(absl::StrCat(
        "geodesics: source ", source, " is not a vertex of a mesh of ", mesh.NumVertices()));
  if (absl::Status s = CheckMesh(mesh); !s.ok()) return s;
  std::vector<double> dist;
  March(mesh, VertexFaces(mesh.faces, mesh.NumVertices()), source, &dist);
  return dist;
}

absl::StatusOr<MeanGeodesic> MeanGeodesicDistance(const TriMesh& mesh, int sources, uint64_t seed) {
  const int n = mesh.NumVertices();
  if (sources < 1) return absl::InvalidArgumentError("mean geodesic: sources must be >= 1");
  if (n < 2) return absl::InvalidArgumentError("mean geodesic: the mesh has fewer than 2 vertices");
  if (absl::Status s = CheckMesh(mesh); !s.ok()) return s;
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  const int k = std::min(sources, n);
  if (k < n) {
    std::mt19937_64 rng(seed);
    for (int i = 0; i < k; ++i)
      std::swap(order[i], order[std::uniform_int_distribution<int>(i, n - 1)(rng)]);
  }
  const std::vector<std::vector<int>> incident = VertexFaces(mesh.faces, mesh.NumVertices());
  std::vector<double> means(k), dist;
  for (int s = 0; s < k; ++s) {
    March(mesh, incident, order[s], &dist);
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(dist[i]))
        return absl::InvalidArgumentError(absl::StrCat("mean geodesic: vertex ", i,
                                                       " is not reached from vertex ", order[s],
                                                       " (the mesh has several components)"));
      sum += dist[i];
    }
    means[s] = sum / (n - 1);
  }
  MeanGeodesic out;
  out.sources = k;
  out.mean = std::accumulate(means.begin(), means.end(), 0.0) / k;
  if (k < n && k > 1) {
    double ss = 0;
    for (const double m : means) ss += (m - out.mean) * (m - out.mean);
    out.standard_error = std::sqrt(ss / (k - 1) / k);
  }
  return out;
}

}  // namespace scape
