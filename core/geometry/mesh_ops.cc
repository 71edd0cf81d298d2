#include "core/geometry/mesh_ops.h"

#include <algorithm>
#include <numeric>
#include <unordered_map>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "absl/strings/str_cat.h"

namespace scape {

Rigid3d RigidAlignment(const Vertices& from, const Vertices& to) {
  const Eigen::RowVector3d cf = from.colwise().mean(), ct = to.colwise().mean();
  const Eigen::Matrix3d h = (from.rowwise() - cf).transpose() * (to.rowwise() - ct);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  Rigid3d to_from_from;
  to_from_from.rotation = svd.matrixV() * d * svd.matrixU().transpose();
  to_from_from.translation = ct.transpose() - to_from_from.rotation * cf.transpose();
  return to_from_from;
}

Vertices Transformed(const Rigid3d& b_from_a, const Vertices& v) {
  return (v * b_from_a.rotation.transpose()).rowwise() + b_from_a.translation.transpose();
}

Vertices AlignedOnto(const Vertices& from, const Vertices& to) {
  return Transformed(RigidAlignment(from, to), from);
}

Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> UniqueEdges(const Faces& faces) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(static_cast<size_t>(faces.rows()) * 3);
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = faces(f, c);
      const int b = faces(f, (c + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> out(
      static_cast<Eigen::Index>(edges.size()), 2);
  for (size_t i = 0; i < edges.size(); ++i) out.row(i) << edges[i].first, edges[i].second;
  return out;
}

std::vector<EdgeFaces> EdgesWithFaces(const Faces& faces) {
  // Half-edges sorted by their undirected key pair up the faces on either side.
  struct Half {
    int a, b, f;
  };
  std::vector<Half> halves;
  halves.reserve(3 * static_cast<size_t>(faces.rows()));
  for (int f = 0; f < static_cast<int>(faces.rows()); ++f)
    for (int e = 0; e < 3; ++e) {
      const int a = faces(f, e), b = faces(f, (e + 1) % 3);
      halves.push_back({std::min(a, b), std::max(a, b), f});
    }
  std::sort(halves.begin(), halves.end(), [](const Half& x, const Half& y) {
    return x.a != y.a ? x.a < y.a : x.b != y.b ? x.b < y.b : x.f < y.f;
  });
  std::vector<EdgeFaces> edges;
  for (size_t i = 0; i < halves.size();) {
    size_t j = i + 1;
    while (j < halves.size() && halves[j].a == halves[i].a && halves[j].b == halves[i].b) ++j;
    edges.push_back({halves[i].a, halves[i].b, halves[i].f, j - i >= 2 ? halves[i + 1].f : -1});
    i = j;
  }
  return edges;
}

std::vector<std::vector<int>> VertexAdjacency(const Faces& faces, int num_vertices) {
  std::vector<std::vector<int>> adj(num_vertices);
  const auto edges = UniqueEdges(faces);
  for (Eigen::Index e = 0; e < edges.rows(); ++e) {
    adj[edges(e, 0)].push_back(edges(e, 1));
    adj[edges(e, 1)].push_back(edges(e, 0));
  }
  for (auto& n : adj) std::sort(n.begin(), n.end());
  return adj;
}

std::vector<std::vector<int>> VertexFaces(const Faces& faces, int num_vertices) {
  std::vector<std::vector<int>> incident(num_vertices);
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) incident[faces(f, k)].push_back(static_cast<int>(f));
  return incident;
}

Vertices FaceNormals(const TriMesh& mesh) {
  Vertices n(mesh.NumFaces(), 3);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double len = cr.norm();
    n.row(f) = len > 0 ? Eigen::Vector3d(cr / len) : Eigen::Vector3d::Zero();
  }
  return n;
}

Vertices VertexNormals(const TriMesh& mesh) {
  Vertices n = Vertices::Zero(mesh.NumVertices(), 3);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    // The cross product's length is twice the area: summing it weights each face by its area.
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) n.row(mesh.faces(f, k)) += cr.transpose();
  }
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    const double len = n.row(v).norm();
    if (len > 0) n.row(v) /= len;
  }
  return n;
}

double SurfaceArea(const TriMesh& mesh) {
  double area = 0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double SignedVolume(const TriMesh& mesh) {
  double six_volume = 0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

Eigen::SparseMatrix<double> CombinatorialLaplacian(const Faces& faces, int num_vertices) {
  const auto edges = UniqueEdges(faces);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<size_t>(edges.rows()) * 4);
  for (Eigen::Index e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    t.emplace_back(a, b, -1.0);
    t.emplace_back(b, a, -1.0);
    t.emplace_back(a, a, 1.0);
    t.emplace_back(b, b, 1.0);
  }
  Eigen::SparseMatrix<double> l(num_vertices, num_vertices);
  l.setFromTriplets(t.begin(), t.end());
  return l;
}

Components ConnectedComponents(const Faces& faces, int num_vertices) {
  // Union-find with path halving.
  std::vector<int> parent(num_vertices);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = find(faces(f, c)), b = find(faces(f, (c + 1) % 3));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  Components out;
  out.label.assign(num_vertices, -1);
  std::vector<int> root_label(num_vertices, -1);
  for (int v = 0; v < num_vertices; ++v) {
    const int r = find(v);
    if (root_label[r] < 0) root_label[r] = out.count++;
    out.label[v] = root_label[r];
  }
  return out;
}

absl::Status CheckClosedManifold(const TriMesh& mesh) {
  // Directed half-edges: each must appear once, and its twin once.
  std::unordered_map<int64_t, int> directed;
  directed.reserve(static_cast<size_t>(mesh.NumFaces()) * 3);
  auto key = [](int a, int b) {
    return (static_cast<int64_t>(a) << 32) | static_cast<uint32_t>(b);
  };
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.faces(f, c), b = mesh.faces(f, (c + 1) % 3);
      if (a == b) return absl::InvalidArgumentError(absl::StrCat("face ", f, " is degenerate"));
      if (++directed[key(a, b)] > 1) {
        return absl::InvalidArgumentError(
            absl::StrCat("edge (", a, ", ", b, ") is traversed twice in the same direction (face ",
                         f, "): non-manifold or inconsistently oriented"));
      }
    }
  }
  for (const auto& [k, count] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffff);
    if (!directed.contains(key(b, a))) {
      return absl::InvalidArgumentError(
          absl::StrCat("edge (", a, ", ", b, ") borders only one face: the mesh has a hole"));
    }
  }
  // Each vertex's incident faces must form one fan (a disk), not several touching at the vertex.
  std::vector<std::vector<int>> vertex_faces(mesh.NumVertices());
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) vertex_faces[mesh.faces(f, c)].push_back(f);
  }
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    const auto& fan = vertex_faces[v];
    if (fan.empty()) continue;
    // Walk around v: from a face (v, a, b) the next face contains (v, b, ·).
    std::unordered_map<int, int> next;  // a -> b for each face (v, a, b)
    for (int f : fan) {
      int c = 0;
      while (mesh.faces(f, c) != v) ++c;
      next[mesh.faces(f, (c + 1) % 3)] = mesh.faces(f, (c + 2) % 3);
    }
    const int start = next.begin()->first;
    int cur = start;
    size_t steps = 0;
    do {
      cur = next[cur];
      ++steps;
    } while (cur != start && steps <= fan.size());
    if (steps != fan.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("vertex ", v, " joins several fans of faces: non-manifold vertex"));
    }
  }
  return absl::OkStatus();
}

int EulerCharacteristic(const Faces& faces, int num_vertices) {
  return num_vertices - static_cast<int>(UniqueEdges(faces).rows()) +
         static_cast<int>(faces.rows());
}

}  // namespace scape
