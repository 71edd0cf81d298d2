#include "core/register/nonrigid_registration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <Eigen/SparseCholesky>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/parallel_for.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using SpMat = Eigen::SparseMatrix<double>;

// f(i) for i in [0, n) in blocks spread over `threads`.
void ForEachVertex(int n, int threads, const std::function<void(int)>& f) {
  constexpr int kBlock = 256;
  const int blocks = (n + kBlock - 1) / kBlock;
  ParallelFor(blocks, threads, [&](int b) {
    const int end = std::min(n, (b + 1) * kBlock);
    for (int i = b * kBlock; i < end; ++i) f(i);
  });
}

// Uniform Laplacian L = I − D⁻¹A (Eq. 4), #V by #V. Isolated vertices get a zero row.
SpMat UniformLaplacian(const std::vector<std::vector<int>>& adjacency) {
  const int n = static_cast<int>(adjacency.size());
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < n; ++i) {
    if (adjacency[i].empty()) continue;
    t.emplace_back(i, i, 1.0);
    const double w = -1.0 / static_cast<double>(adjacency[i].size());
    for (int j : adjacency[i]) t.emplace_back(i, j, w);
  }
  SpMat l(n, n);
  l.setFromTriplets(t.begin(), t.end());
  return l;
}

// The rotation taking vertex i's rest one ring (edges v_i − v_j) closest onto its deformed one
// (Procrustes).
Mat3 OneRingRotation(const Vertices& rest, const Vertices& now, const std::vector<int>& ring,
                     int i) {
  Mat3 s = Mat3::Zero();
  for (int j : ring) s += (now.row(i) - now.row(j)).transpose() * (rest.row(i) - rest.row(j));
  const Eigen::JacobiSVD<Mat3> svd(s, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 u = svd.matrixU();
  if ((u * svd.matrixV().transpose()).determinant() < 0) u.col(2) = -u.col(2);
  return u * svd.matrixV().transpose();
}

}  // namespace

absl::Status NonrigidOptions::Validate() const {
  for (size_t k = 0; k < stages.size(); ++k) {
    const RegistrationStage& s = stages[k];
    if (!(s.alpha >= 0) || !(s.beta > 0) || !(s.gamma >= 0) || s.iterations < 1)
      return absl::InvalidArgumentError(
          absl::StrCat("registration stage ", k,
                       ": need alpha >= 0, beta > 0, gamma >= 0, iterations >= 1 (got ", s.alpha,
                       ", ", s.beta, ", ", s.gamma, ", ", s.iterations, ")"));
  }
  if (!(max_normal_angle_deg > 0 && max_normal_angle_deg <= 180))
    return absl::InvalidArgumentError(
        absl::StrCat("max_normal_angle_deg ", max_normal_angle_deg, " must be in (0, 180]"));
  if (!(outlier_factor > 0)) return absl::InvalidArgumentError("outlier_factor must be > 0");
  if (!(outlier_floor_m > 0)) return absl::InvalidArgumentError("outlier_floor_m must be > 0");
  if (!(tolerance_m >= 0)) return absl::InvalidArgumentError("tolerance_m must be >= 0");
  if (neighbours < 1 || neighbours > 32)
    return absl::InvalidArgumentError(
        absl::StrCat("neighbours ", neighbours, " must be in [1, 32]"));
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  for (size_t i = 0; i < vertex_weights.size(); ++i)
    if (!(vertex_weights[i] >= 0 && vertex_weights[i] <= 1))
      return absl::InvalidArgumentError(
          absl::StrCat("vertex weight ", i, " is ", vertex_weights[i], ", not in [0, 1]"));
  return absl::OkStatus();
}

std::vector<RegistrationStage> SeedSchedule() {
  std::vector<RegistrationStage> s{{0.0, 1.0, 10.0, 6}};
  for (int k = 0; k < 4; ++k) s.push_back({0.5 * std::pow(200.0, k / 3.0), 1.0, 1.0, 6});
  return s;
}

struct LaplacianDeformer::State {
  TriMesh source;
  std::vector<std::vector<int>> ring;
  SpMat lap, lap_t;
  std::vector<double> ltl_values;  // β = 1 values of LᵀL in `system`'s pattern
  Vertices delta;                  // rest Laplacian coordinates, #V by 3
  SpMat system;                    // LᵀL + I's pattern; values rewritten per step
  std::vector<double*> diagonal;
  Eigen::SimplicialLDLT<SpMat> solver;
  Eigen::VectorXd marker_count;
  Vertices marker_sum;
  Vertices x;
  int threads = 1;
};

LaplacianDeformer::LaplacianDeformer(std::unique_ptr<State> s) : s_(std::move(s)) {}
LaplacianDeformer::LaplacianDeformer(LaplacianDeformer&&) noexcept = default;
LaplacianDeformer& LaplacianDeformer::operator=(LaplacianDeformer&&) noexcept = default;
LaplacianDeformer::~LaplacianDeformer() = default;

absl::StatusOr<LaplacianDeformer> LaplacianDeformer::Create(
    const TriMesh& source, const std::vector<RegistrationMarker>& markers, int threads) {
  const int n = source.NumVertices();
  if (n < 4 || source.NumFaces() < 1)
    return absl::InvalidArgumentError(absl::StrCat("registration source: ", n, " vertices and ",
                                                   source.NumFaces(), " faces (need a mesh)"));
  for (int i = 0; i < n; ++i)
    if (!source.vertices.row(i).allFinite())
      return absl::InvalidArgumentError(
          absl::StrCat("registration source: vertex ", i, " has a non-finite coordinate"));
  for (int f = 0; f < source.NumFaces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (source.faces(f, k) < 0 || source.faces(f, k) >= n)
        return absl::InvalidArgumentError(absl::StrCat("registration source: face ", f,
                                                       " has vertex index ", source.faces(f, k),
                                                       " outside [0, ", n, ")"));
  for (size_t l = 0; l < markers.size(); ++l) {
    if (markers[l].source_vertex < 0 || markers[l].source_vertex >= n)
      return absl::InvalidArgumentError(absl::StrCat(
          "marker ", l, ": source vertex ", markers[l].source_vertex, " outside [0, ", n, ")"));
    if (!markers[l].target.allFinite())
      return absl::InvalidArgumentError(absl::StrCat("marker ", l, ": non-finite target point"));
  }
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  auto s = std::make_unique<State>();
  s->source = source;
  s->threads = threads;
  s->ring = VertexAdjacency(source.faces, n);
  s->lap = UniformLaplacian(s->ring);
  s->lap_t = s->lap.transpose();
  const SpMat ltl = (s->lap_t * s->lap).pruned();
  s->delta = s->lap * source.vertices;
  // Marker counts and sums per vertex (several markers may share one).
  s->marker_count = Eigen::VectorXd::Zero(n);
  s->marker_sum = Vertices::Zero(n, 3);
  for (const RegistrationMarker& m : markers) {
    s->marker_count[m.source_vertex] += 1;
    s->marker_sum.row(m.source_vertex) += m.target.transpose();
  }
  // The system matrix β·LᵀL + diag(α·w + γ·m + ε): one symbolic analysis, a numeric factorization
  // per step. ε (relative to β) pins what no term holds (the translation of a marker-free,
  // data-free stage; a vertex on no edge) to the current position.
  SpMat identity(n, n);
  identity.setIdentity();
  s->system = ltl + identity;  // the pattern, with every diagonal entry present
  s->system.makeCompressed();
  s->ltl_values.resize(s->system.nonZeros());
  s->diagonal.assign(n, nullptr);
  for (int c = 0, k = 0; c < n; ++c)
    for (SpMat::InnerIterator it(s->system, c); it; ++it, ++k) {
      s->ltl_values[k] = it.value() - (it.row() == c ? 1.0 : 0.0);
      if (it.row() == c) s->diagonal[c] = &it.valueRef();
    }
  s->solver.analyzePattern(s->system);
  s->x = source.vertices;
  return LaplacianDeformer(std::move(s));
}

const Vertices& LaplacianDeformer::vertices() const { return s_->x; }
void LaplacianDeformer::SetVertices(const Vertices& x) {
  if (x.rows() == s_->x.rows()) s_->x = x;
}
const Faces& LaplacianDeformer::faces() const { return s_->source.faces; }

absl::StatusOr<double> LaplacianDeformer::Step(const RegistrationStage& stage,
                                               const Vertices& closest,
                                               const Eigen::VectorXd& weight) {
  State& s = *s_;
  const int n = s.source.NumVertices();
  Vertices rotated(n, 3);  // T_i·δ_i
  ForEachVertex(n, s.threads, [&](int i) {
    rotated.row(i) =
        (OneRingRotation(s.source.vertices, s.x, s.ring[i], i) * s.delta.row(i).transpose())
            .transpose();
  });
  const double eps = 1e-8 * stage.beta;
  double* dst = s.system.valuePtr();
  for (int k = 0; k < s.system.nonZeros(); ++k) dst[k] = stage.beta * s.ltl_values[k];
  Vertices rhs = stage.beta * (s.lap_t * rotated);
  const bool data = stage.alpha > 0;
  if (data && (closest.rows() != n || weight.size() != n))
    return absl::InvalidArgumentError(absl::StrCat("registration step: ", closest.rows(),
                                                   " closest points and ", weight.size(),
                                                   " weights for ", n, " vertices"));
  for (int i = 0; i < n; ++i) {
    const double wd = data ? stage.alpha * weight[i] : 0.0, wm = stage.gamma * s.marker_count[i];
    *s.diagonal[i] += wd + wm + eps;
    if (wd > 0) rhs.row(i) += wd * closest.row(i);
    rhs.row(i) += stage.gamma * s.marker_sum.row(i) + eps * s.x.row(i);
  }
  s.solver.factorize(s.system);
  if (s.solver.info() != Eigen::Success)
    return absl::InternalError("registration: the normal matrix is not positive definite");
  Vertices next(n, 3);
  for (int c = 0; c < 3; ++c) next.col(c) = s.solver.solve(Eigen::VectorXd(rhs.col(c)));
  if (!next.allFinite()) return absl::InternalError("registration: the solve diverged");
  const double move = (next - s.x).rowwise().norm().maxCoeff();
  s.x = std::move(next);
  return move;
}

Vertices MarkerAligned(const Vertices& source, const std::vector<RegistrationMarker>& markers) {
  if (markers.size() < 3) return source;
  Vertices from(markers.size(), 3), to(markers.size(), 3);
  for (size_t l = 0; l < markers.size(); ++l) {
    from.row(l) = source.row(markers[l].source_vertex);
    to.row(l) = markers[l].target.transpose();
  }
  return Transformed(RigidAlignment(from, to), source);
}

absl::StatusOr<NonrigidResult> RegisterNonrigid(const TriMesh& source, const SurfaceIndex& target,
                                                const std::vector<RegistrationMarker>& markers,
                                                const NonrigidOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  SCAPE_RETURN_IF_ERROR(options.Validate());
  SCAPE_ASSIGN_OR_RETURN(LaplacianDeformer deformer,
                         LaplacianDeformer::Create(source, markers, options.threads));
  const int n = source.NumVertices();
  if (!options.vertex_weights.empty() && static_cast<int>(options.vertex_weights.size()) != n)
    return absl::InvalidArgumentError(absl::StrCat(
        "vertex_weights has ", options.vertex_weights.size(), " entries for ", n, " vertices"));
  const std::vector<RegistrationStage> stages =
      options.stages.empty() ? SeedSchedule() : options.stages;
  deformer.SetVertices(MarkerAligned(source.vertices, markers));

  Vertices closest = source.vertices;                 // c_i
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);  // w_i·ω_i
  std::vector<double> match_distance(n, 0.0);
  std::vector<uint8_t> found(n, 0), rim(n, 0);
  const double min_cos = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);

  // Closest compatible points of the current deformation and their weights.
  const auto update_matches = [&] {
    const Vertices& x = deformer.vertices();
    const Vertices normals = VertexNormals(TriMesh{x, source.faces});
    ForEachVertex(n, options.threads, [&](int i) {
      SurfaceMatch m;
      found[i] = target.Closest(x.row(i).transpose(), normals.row(i).transpose(), min_cos, &m,
                                options.neighbours);
      if (!found[i]) return;
      closest.row(i) = m.point.transpose();
      match_distance[i] = m.distance;
      rim[i] = m.on_boundary;
    });
    std::vector<double> d;
    d.reserve(n);
    for (int i = 0; i < n; ++i)
      if (found[i]) d.push_back(match_distance[i]);
    double threshold = options.outlier_floor_m;
    if (!d.empty()) {
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      threshold = std::max(threshold, options.outlier_factor * d[d.size() / 2]);
    }
    for (int i = 0; i < n; ++i) {
      const bool ok =
          found[i] && match_distance[i] <= threshold && !(options.ignore_boundary && rim[i]);
      weight[i] = ok ? (options.vertex_weights.empty() ? 1.0 : options.vertex_weights[i]) : 0.0;
    }
  };

  NonrigidResult result;
  for (const RegistrationStage& stage : stages) {
    for (int it = 0; it < stage.iterations; ++it) {
      if (stage.alpha > 0) update_matches();
      SCAPE_ASSIGN_OR_RETURN(const double move, deformer.Step(stage, closest, weight));
      ++result.iterations;
      if (move < options.tolerance_m) break;
    }
  }

  update_matches();
  const Vertices& x = deformer.vertices();
  result.distance.resize(n);
  ForEachVertex(n, options.threads,
                [&](int i) { result.distance[i] = target.Distance(x.row(i).transpose()); });
  result.matched.assign(n, 0);
  double sum = 0;
  int count = 0;
  for (int i = 0; i < n; ++i) {
    if (weight[i] <= 0) continue;
    result.matched[i] = 1;
    sum += match_distance[i] * match_distance[i];
    ++count;
  }
  result.rms_m = count > 0 ? std::sqrt(sum / count) : 0;
  double msum = 0;
  for (const RegistrationMarker& m : markers)
    msum += (x.row(m.source_vertex).transpose() - m.target).squaredNorm();
  result.marker_rms_m = markers.empty() ? 0 : std::sqrt(msum / static_cast<double>(markers.size()));
  result.vertices = x;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace scape
