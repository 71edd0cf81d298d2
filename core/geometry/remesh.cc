#include "core/geometry/remesh.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

constexpr double kMaxOutputFaces = 1 << 24;
constexpr double kPi = 3.14159265358979323846;

// Half-edge h = 3·f + k of face f runs from its corner k to corner k + 1.
int Next(int h) { return h % 3 == 2 ? h - 2 : h + 1; }
int Prev(int h) { return h % 3 == 0 ? h + 2 : h - 1; }

// Interior angle (radians) at p of the triangle (p, q, r).
double Angle(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& r) {
  const Eigen::Vector3d u = q - p, v = r - p;
  return std::atan2(u.cross(v).norm(), u.dot(v));
}

double MinAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return std::min({Angle(a, b, c), Angle(b, c, a), Angle(c, a, b)});
}

// Triangle connectivity as a corner table with explicit twins: corner k of face f holds its
// vertex, half-edge 3·f + k leaves it. Faces and vertices removed by collapses are recycled.
class HalfEdgeMesh {
 public:
  // `mesh` must be a closed manifold with valid indices.
  explicit HalfEdgeMesh(const TriMesh& mesh) {
    pos_.resize(mesh.NumVertices());
    for (int v = 0; v < mesh.NumVertices(); ++v) pos_[v] = mesh.vertices.row(v).transpose();
    out_.assign(mesh.NumVertices(), -1);
    const int nh = 3 * mesh.NumFaces();
    fv_.resize(nh);
    twin_.assign(nh, -1);
    alive_.assign(mesh.NumFaces(), 1);
    std::vector<std::pair<uint64_t, int>> keys(nh);
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int h = 3 * f + k;
        fv_[h] = mesh.faces(f, k);
        out_[fv_[h]] = h;
        keys[h] = {Key(mesh.faces(f, k), mesh.faces(f, (k + 1) % 3)), h};
      }
    }
    std::sort(keys.begin(), keys.end());
    for (int h = 0; h < nh; ++h) {
      const auto it =
          std::lower_bound(keys.begin(), keys.end(), std::make_pair(Key(To(h), From(h)), 0));
      twin_[h] = it->second;  // exists: the mesh is closed
    }
    mark_.assign(pos_.size(), 0);
  }

  TriMesh ToTriMesh() const {
    std::vector<int> index(pos_.size(), -1);
    int nv = 0;
    for (size_t v = 0; v < pos_.size(); ++v) {
      if (out_[v] >= 0) index[v] = nv++;
    }
    int nf = 0;
    for (char a : alive_) nf += a;
    TriMesh mesh;
    mesh.vertices.resize(nv, 3);
    for (size_t v = 0; v < pos_.size(); ++v) {
      if (index[v] >= 0) mesh.vertices.row(index[v]) = pos_[v].transpose();
    }
    mesh.faces.resize(nf, 3);
    int row = 0;
    for (size_t f = 0; f < alive_.size(); ++f) {
      if (!alive_[f]) continue;
      mesh.faces.row(row++) << index[fv_[3 * f]], index[fv_[3 * f + 1]], index[fv_[3 * f + 2]];
    }
    return mesh;
  }

  int NumHalfEdges() const { return static_cast<int>(fv_.size()); }
  int NumVertexSlots() const { return static_cast<int>(pos_.size()); }
  int NumFaceSlots() const { return static_cast<int>(alive_.size()); }
  int NumFaces() const { return NumFaceSlots() - static_cast<int>(free_faces_.size()); }
  bool FaceAlive(int f) const { return alive_[f]; }
  bool VertexAlive(int v) const { return out_[v] >= 0; }
  int From(int h) const { return fv_[h]; }
  int To(int h) const { return fv_[Next(h)]; }
  int Twin(int h) const { return twin_[h]; }
  // Vertex opposite half-edge h in its face.
  int Opposite(int h) const { return fv_[Prev(h)]; }
  int Out(int v) const { return out_[v]; }
  const Eigen::Vector3d& Pos(int v) const { return pos_[v]; }
  Eigen::Vector3d& Pos(int v) { return pos_[v]; }
  double SquaredLength(int h) const { return (pos_[To(h)] - pos_[From(h)]).squaredNorm(); }
  // Twice the area, along the outward normal, of face f.
  Eigen::Vector3d FaceCross(int f) const {
    const Eigen::Vector3d& a = pos_[fv_[3 * f]];
    return (pos_[fv_[3 * f + 1]] - a).cross(pos_[fv_[3 * f + 2]] - a);
  }

  // Total area (m²) of the faces.
  double Area() const {
    double area = 0;
    for (int f = 0; f < NumFaceSlots(); ++f) {
      if (alive_[f]) area += 0.5 * FaceCross(f).norm();
    }
    return area;
  }

  // Calls fn(h) for each half-edge h leaving vertex v (which must be alive).
  template <typename Fn>
  void ForEachOutgoing(int v, Fn&& fn) const {
    const int start = out_[v];
    int h = start;
    do {
      fn(h);
      h = twin_[Prev(h)];
    } while (h != start);
  }

  // The half-edge from a to b, or −1.
  int FindHalfEdge(int a, int b) const {
    int found = -1;
    ForEachOutgoing(a, [&](int h) {
      if (To(h) == b) found = h;
    });
    return found;
  }

  int Valence(int v) const {
    int n = 0;
    ForEachOutgoing(v, [&](int) { ++n; });
    return n;
  }

  // Whether collapsing From(h) into To(h) (which keeps its position) keeps the mesh a manifold
  // of the same topology, creates no edge longer than sqrt(max_sq_length) and turns no face by
  // more than 90°.
  bool CollapseOk(int h, double max_sq_length) const {
    const int t = twin_[h];
    const int a = From(h), b = To(h), c = Opposite(h), d = Opposite(t);
    if (c == d || Valence(c) <= 3 || Valence(d) <= 3) return false;
    // Link condition: a and b share exactly the neighbours c and d.
    ++stamp_;
    ForEachOutgoing(a, [&](int g) { mark_[To(g)] = stamp_; });
    int common = 0;
    ForEachOutgoing(b, [&](int g) { common += mark_[To(g)] == stamp_; });
    if (common != 2) return false;
    const Eigen::Vector3d& pa = pos_[a];
    const Eigen::Vector3d& pb = pos_[b];
    bool ok = true;
    ForEachOutgoing(a, [&](int g) {
      if (!ok) return;
      const int x = To(g), y = Opposite(g);
      if (x == b || y == b) return;  // one of the two removed faces
      const Eigen::Vector3d& px = pos_[x];
      const Eigen::Vector3d& py = pos_[y];
      if ((px - pb).squaredNorm() > max_sq_length) ok = false;
      const Eigen::Vector3d before = (px - pa).cross(py - pa);
      const Eigen::Vector3d after = (px - pb).cross(py - pb);
      if (!(before.dot(after) > 0)) ok = false;
    });
    return ok;
  }

  // Removes From(h) and the two faces of h's edge, joining From(h)'s fan onto To(h).
  void Collapse(int h) {
    const int t = twin_[h];
    const int a = From(h), b = To(h), c = Opposite(h), d = Opposite(t);
    const int o1 = twin_[Next(h)], o2 = twin_[Prev(h)];  // c→b, a→c
    const int p1 = twin_[Next(t)], p2 = twin_[Prev(t)];  // d→a, b→d
    ForEachOutgoing(a, [&](int g) { fv_[g] = b; });
    Link(o1, o2);
    Link(p1, p2);
    KillFace(h / 3);
    KillFace(t / 3);
    out_[a] = -1;
    free_vertices_.push_back(a);
    out_[b] = o2;
    out_[c] = o1;
    out_[d] = p1;
  }

  // Whether the edge of h can be flipped without breaking the manifold (no valence below 3, no
  // duplicate edge).
  bool FlipOk(int h) const {
    const int t = twin_[h];
    const int a = From(h), b = To(h), c = Opposite(h), d = Opposite(t);
    if (c == d || Valence(a) <= 3 || Valence(b) <= 3) return false;
    bool exists = false;
    ForEachOutgoing(c, [&](int g) { exists |= To(g) == d; });
    return !exists;
  }

  // Replaces the edge a–b of h (faces a,b,c and b,a,d) by c–d (faces c,a,d and d,b,c).
  void Flip(int h) {
    const int t = twin_[h];
    const int a = From(h), b = To(h), c = Opposite(h), d = Opposite(t);
    const int o_bc = twin_[Next(h)], o_ca = twin_[Prev(h)];
    const int o_ad = twin_[Next(t)], o_db = twin_[Prev(t)];
    const int f0 = h / 3, f1 = t / 3;
    SetFace(f0, c, a, d);
    SetFace(f1, d, b, c);
    Link(3 * f0, o_ca);
    Link(3 * f0 + 1, o_ad);
    Link(3 * f0 + 2, 3 * f1 + 2);
    Link(3 * f1, o_db);
    Link(3 * f1 + 1, o_bc);
    out_[c] = 3 * f0;
    out_[a] = 3 * f0 + 1;
    out_[d] = 3 * f1;
    out_[b] = 3 * f1 + 1;
  }

  // Whether the edge of h can be split (its two faces have distinct opposite vertices).
  bool SplitOk(int h) const { return Opposite(h) != Opposite(twin_[h]); }

  // Inserts a vertex at the midpoint of h's edge, splitting its two faces in two each.
  void Split(int h) {
    const int t = twin_[h];
    const int a = From(h), b = To(h), c = Opposite(h), d = Opposite(t);
    const int o_bc = twin_[Next(h)], o_ca = twin_[Prev(h)];
    const int o_ad = twin_[Next(t)], o_db = twin_[Prev(t)];
    const int f0 = h / 3, f1 = t / 3;
    const int m = NewVertex(0.5 * (pos_[a] + pos_[b]));
    const int f2 = NewFace(), f3 = NewFace();
    SetFace(f0, a, m, c);
    SetFace(f2, m, b, c);
    SetFace(f1, m, a, d);
    SetFace(f3, b, m, d);
    Link(3 * f0, 3 * f1);
    Link(3 * f0 + 1, 3 * f2 + 2);
    Link(3 * f0 + 2, o_ca);
    Link(3 * f2, 3 * f3);
    Link(3 * f2 + 1, o_bc);
    Link(3 * f1 + 1, o_ad);
    Link(3 * f1 + 2, 3 * f3 + 1);
    Link(3 * f3 + 2, o_db);
    out_[a] = 3 * f0;
    out_[m] = 3 * f0 + 1;
    out_[c] = 3 * f0 + 2;
    out_[b] = 3 * f2 + 1;
    out_[d] = 3 * f1 + 2;
  }

 private:
  static uint64_t Key(int a, int b) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
  }

  void Link(int g, int h) {
    twin_[g] = h;
    twin_[h] = g;
  }

  void SetFace(int f, int a, int b, int c) {
    fv_[3 * f] = a;
    fv_[3 * f + 1] = b;
    fv_[3 * f + 2] = c;
  }

  void KillFace(int f) {
    alive_[f] = 0;
    free_faces_.push_back(f);
  }

  int NewFace() {
    if (!free_faces_.empty()) {
      const int f = free_faces_.back();
      free_faces_.pop_back();
      alive_[f] = 1;
      return f;
    }
    alive_.push_back(1);
    fv_.resize(fv_.size() + 3);
    twin_.resize(twin_.size() + 3);
    return static_cast<int>(alive_.size()) - 1;
  }

  int NewVertex(const Eigen::Vector3d& p) {
    if (!free_vertices_.empty()) {
      const int v = free_vertices_.back();
      free_vertices_.pop_back();
      pos_[v] = p;
      return v;
    }
    pos_.push_back(p);
    out_.push_back(-1);
    mark_.push_back(0);
    return static_cast<int>(pos_.size()) - 1;
  }

  std::vector<Eigen::Vector3d> pos_;
  std::vector<int> out_;     // per vertex slot: a leaving half-edge, −1 when removed
  std::vector<int> fv_;      // per half-edge: its origin vertex (corner table)
  std::vector<int> twin_;    // per half-edge: the opposite half-edge
  std::vector<char> alive_;  // per face slot
  std::vector<int> free_faces_, free_vertices_;
  mutable std::vector<int> mark_;  // per vertex slot, for neighbourhood tests
  mutable int stamp_ = 0;
};

// Returns false, leaving the mesh valid, when the face count would pass `max_faces`.
bool SplitLongEdges(HalfEdgeMesh& m, double high, int max_faces) {
  const double high_sq = high * high;
  // Splits rewrite faces, moving other edges' half-edges to new slots: each pass lists the long
  // edges by their (stable) vertices first, then splits each once.
  std::vector<std::pair<int, int>> long_edges;
  for (bool changed = true; changed;) {
    changed = false;
    long_edges.clear();
    for (int h = 0; h < m.NumHalfEdges(); ++h) {
      if (m.FaceAlive(h / 3) && m.Twin(h) > h && m.SquaredLength(h) > high_sq) {
        long_edges.emplace_back(m.From(h), m.To(h));
      }
    }
    for (const auto& [a, b] : long_edges) {
      const int h = m.FindHalfEdge(a, b);
      if (h >= 0 && m.SquaredLength(h) > high_sq && m.SplitOk(h)) {
        if (m.NumFaces() + 2 > max_faces) return false;
        m.Split(h);
        changed = true;
      }
    }
  }
  return true;
}

void CollapseShortEdges(HalfEdgeMesh& m, double low, double high) {
  const double low_sq = low * low, high_sq = high * high;
  for (int h = 0; h < m.NumHalfEdges(); ++h) {
    if (!m.FaceAlive(h / 3) || m.Twin(h) < h || m.SquaredLength(h) >= low_sq) continue;
    const int t = m.Twin(h);
    const bool remove_from = m.CollapseOk(h, high_sq);
    const bool remove_to = m.CollapseOk(t, high_sq);
    if (remove_from && remove_to) {
      // Keep the end with the higher valence.
      m.Collapse(m.Valence(m.From(h)) < m.Valence(m.To(h)) ? h : t);
    } else if (remove_from) {
      m.Collapse(h);
    } else if (remove_to) {
      m.Collapse(t);
    }
  }
}

// Whether flipping the edge of h (faces a,b,c and b,a,d into c,a,d and d,b,c) keeps both new
// faces turned less than 90° from the mean normal of the old ones.
bool FlipKeepsOrientation(const HalfEdgeMesh& m, int h) {
  const int t = m.Twin(h);
  const Eigen::Vector3d& a = m.Pos(m.From(h));
  const Eigen::Vector3d& b = m.Pos(m.To(h));
  const Eigen::Vector3d& c = m.Pos(m.Opposite(h));
  const Eigen::Vector3d& d = m.Pos(m.Opposite(t));
  const Eigen::Vector3d n0 = (b - a).cross(c - a), n1 = (a - b).cross(d - b);
  const Eigen::Vector3d mean = n0.normalized() + n1.normalized();
  return (a - c).cross(d - c).dot(mean) > 0 && (b - d).cross(c - d).dot(mean) > 0;
}

void EqualizeValences(HalfEdgeMesh& m) {
  for (int h = 0; h < m.NumHalfEdges(); ++h) {
    if (!m.FaceAlive(h / 3) || m.Twin(h) < h) continue;
    const int t = m.Twin(h);
    const int a = m.From(h), b = m.To(h), c = m.Opposite(h), d = m.Opposite(t);
    auto dev = [](int valence) { return (valence - 6) * (valence - 6); };
    const int va = m.Valence(a), vb = m.Valence(b), vc = m.Valence(c), vd = m.Valence(d);
    const int before = dev(va) + dev(vb) + dev(vc) + dev(vd);
    const int after = dev(va - 1) + dev(vb - 1) + dev(vc + 1) + dev(vd + 1);
    if (after < before && m.FlipOk(h) && FlipKeepsOrientation(m, h)) m.Flip(h);
  }
}

void TangentialRelaxation(HalfEdgeMesh& m, double weight) {
  const int nf = m.NumFaceSlots();
  std::vector<Eigen::Vector3d> cross(nf), centroid(nf);
  std::vector<double> area(nf, 0.0);
  for (int f = 0; f < nf; ++f) {
    if (!m.FaceAlive(f)) continue;
    cross[f] = m.FaceCross(f);
    area[f] = cross[f].norm();
    centroid[f] = (m.Pos(m.From(3 * f)) + m.Pos(m.From(3 * f + 1)) + m.Pos(m.From(3 * f + 2))) / 3;
  }
  std::vector<Eigen::Vector3d> moved(m.NumVertexSlots());
  for (int v = 0; v < m.NumVertexSlots(); ++v) {
    if (!m.VertexAlive(v)) continue;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
    double total = 0;
    m.ForEachOutgoing(v, [&](int h) {
      const int f = h / 3;
      sum += area[f] * centroid[f];
      total += area[f];
      normal += cross[f];
    });
    const Eigen::Vector3d& p = m.Pos(v);
    moved[v] = p;
    const double normal_norm = normal.norm();
    if (!(total > 0) || !(normal_norm > 0)) continue;
    const Eigen::Vector3d n = normal / normal_norm;
    Eigen::Vector3d offset = sum / total - p;
    offset -= n * n.dot(offset);
    moved[v] = p + weight * offset;
  }
  for (int v = 0; v < m.NumVertexSlots(); ++v) {
    if (m.VertexAlive(v)) m.Pos(v) = moved[v];
  }
}

absl::Status Project(HalfEdgeMesh& m, const SurfaceProjection& project) {
  for (int v = 0; v < m.NumVertexSlots(); ++v) {
    if (!m.VertexAlive(v)) continue;
    const Eigen::Vector3d p = project(m.Pos(v));
    if (!p.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("projection returned a non-finite point for (",
                                                     m.Pos(v).x(), ", ", m.Pos(v).y(), ", ",
                                                     m.Pos(v).z(), ")"));
    }
    m.Pos(v) = p;
  }
  return absl::OkStatus();
}

// Flips edges whose opposite angles sum to more than 180° (not locally Delaunay) when the flip
// raises the smaller minimum angle of the two faces and keeps the surface unfolded.
void DelaunayFlips(HalfEdgeMesh& m, int max_passes) {
  for (int pass = 0; pass < max_passes; ++pass) {
    int flips = 0;
    for (int h = 0; h < m.NumHalfEdges(); ++h) {
      if (!m.FaceAlive(h / 3) || m.Twin(h) < h) continue;
      const int t = m.Twin(h);
      const Eigen::Vector3d& a = m.Pos(m.From(h));
      const Eigen::Vector3d& b = m.Pos(m.To(h));
      const Eigen::Vector3d& c = m.Pos(m.Opposite(h));
      const Eigen::Vector3d& d = m.Pos(m.Opposite(t));
      if (Angle(c, a, b) + Angle(d, b, a) <= kPi + 1e-9) continue;
      const double before = std::min(MinAngle(a, b, c), MinAngle(b, a, d));
      const double after = std::min(MinAngle(c, a, d), MinAngle(d, b, c));
      if (after > before && m.FlipOk(h) && FlipKeepsOrientation(m, h)) {
        m.Flip(h);
        ++flips;
      }
    }
    if (flips == 0) break;
  }
}

}  // namespace

absl::Status RemeshOptions::Validate() const {
  if (!(target_edge_length > 0) || !std::isfinite(target_edge_length)) {
    return absl::InvalidArgumentError(
        absl::StrCat("target_edge_length must be positive and finite, got ", target_edge_length));
  }
  if (iterations < 1) {
    return absl::InvalidArgumentError(absl::StrCat("iterations must be >= 1, got ", iterations));
  }
  if (!(relaxation > 0 && relaxation <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("relaxation must be in (0, 1], got ", relaxation));
  }
  return absl::OkStatus();
}

absl::StatusOr<TriMesh> IsotropicRemesh(const TriMesh& mesh, const RemeshOptions& options,
                                        const SurfaceProjection& project) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  if (mesh.NumFaces() == 0) return absl::InvalidArgumentError("mesh has no faces");
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= mesh.NumVertices()) {
        return absl::InvalidArgumentError(absl::StrCat("face ", f, " has vertex index ",
                                                       mesh.faces(f, k), " out of range [0, ",
                                                       mesh.NumVertices(), ")"));
      }
    }
  }
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    if (!mesh.vertices.row(v).allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("vertex ", v, " is not finite"));
    }
  }
  SCAPE_RETURN_IF_ERROR(CheckClosedManifold(mesh));
  const double length = options.target_edge_length;
  const double expected_faces = SurfaceArea(mesh) / (std::sqrt(3.0) / 4 * length * length);
  if (!(expected_faces <= kMaxOutputFaces)) {
    return absl::InvalidArgumentError(absl::StrCat("target_edge_length ", length,
                                                   " would give about ", expected_faces,
                                                   " faces, more than ", kMaxOutputFaces));
  }

  HalfEdgeMesh m(mesh);
  const double low = 4.0 / 5.0 * length, high = 4.0 / 3.0 * length;
  for (int it = 0; it < options.iterations; ++it) {
    // Bounds memory when a wayward projection inflates the surface: the equilateral face count
    // of the current area must fit, and splitting may go 16 times over it.
    const double area = m.Area();
    const double expected = area / (std::sqrt(3.0) / 4 * length * length);
    const double room = std::min(kMaxOutputFaces, 16 * expected + 2.0 * m.NumFaces());
    if (!(expected <= kMaxOutputFaces) || !SplitLongEdges(m, high, static_cast<int>(room))) {
      return absl::InvalidArgumentError(absl::StrCat(
          "surface area grew to ", area, " m² by iteration ", it, ": too many faces at ",
          "target_edge_length ", length, " (is the projection diverging?)"));
    }
    CollapseShortEdges(m, low, high);
    EqualizeValences(m);
    TangentialRelaxation(m, options.relaxation);
    if (project) SCAPE_RETURN_IF_ERROR(Project(m, project));
  }
  DelaunayFlips(m, 10);

  TriMesh out = m.ToTriMesh();
  const absl::Status manifold = CheckClosedManifold(out);
  if (!manifold.ok()) {
    return absl::InternalError(absl::StrCat("remeshing broke the manifold: ", manifold.message()));
  }
  // Closed meshes: χ = V − E + F = V − F/2.
  const int used_before = [&] {
    std::vector<char> used(mesh.NumVertices(), 0);
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      for (int k = 0; k < 3; ++k) used[mesh.faces(f, k)] = 1;
    }
    return static_cast<int>(std::count(used.begin(), used.end(), 1));
  }();
  if (2 * used_before - mesh.NumFaces() != 2 * out.NumVertices() - out.NumFaces()) {
    return absl::InternalError("remeshing changed the Euler characteristic");
  }
  return out;
}

MeshQuality MeasureMeshQuality(const TriMesh& mesh) {
  MeshQuality q;
  if (mesh.NumFaces() == 0) return q;
  const auto edges = UniqueEdges(mesh.faces);
  std::vector<int> valence(mesh.NumVertices(), 0);
  q.min_edge = std::numeric_limits<double>::infinity();
  double sum = 0;
  for (Eigen::Index e = 0; e < edges.rows(); ++e) {
    const double len = (mesh.vertices.row(edges(e, 0)) - mesh.vertices.row(edges(e, 1))).norm();
    q.min_edge = std::min(q.min_edge, len);
    q.max_edge = std::max(q.max_edge, len);
    sum += len;
    ++valence[edges(e, 0)];
    ++valence[edges(e, 1)];
  }
  q.mean_edge = sum / static_cast<double>(edges.rows());
  q.min_angle_deg = 180;
  double angle_sum = 0;
  int below_20 = 0, below_30 = 0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const double angle = MinAngle(mesh.vertices.row(mesh.faces(f, 0)).transpose(),
                                  mesh.vertices.row(mesh.faces(f, 1)).transpose(),
                                  mesh.vertices.row(mesh.faces(f, 2)).transpose()) *
                         180 / kPi;
    q.min_angle_deg = std::min(q.min_angle_deg, angle);
    angle_sum += angle;
    below_20 += angle < 20;
    below_30 += angle < 30;
  }
  q.mean_min_angle_deg = angle_sum / mesh.NumFaces();
  q.frac_below_20deg = static_cast<double>(below_20) / mesh.NumFaces();
  q.frac_below_30deg = static_cast<double>(below_30) / mesh.NumFaces();
  int used = 0, regular = 0;
  for (int v : valence) {
    if (v == 0) continue;
    ++used;
    regular += v >= 5 && v <= 7;
  }
  q.frac_valence_5_to_7 = used > 0 ? static_cast<double>(regular) / used : 0;
  return q;
}

}  // namespace scape
