#include "core/analysis/reconstruct.h"

#include <algorithm>
#include <cmath>

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/jet.h>

#include "absl/strings/str_cat.h"
#include "core/analysis/geodesic.h"

namespace scape {
namespace {

template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;

// Vertex i's residual L·V − Σ_k ω_i^k f_k (3 entries, metres), the positions given by `p(j)`.
template <typename T, typename Position>
Vec3<T> Residual(const LaplaceTopology& topology, const LocalOffsets& omega, int i,
                 const Position& p) {
  Vec3<T> mean = Vec3<T>::Zero();
  for (const int j : topology.neighbours[i]) mean += p(j);
  mean /= T(static_cast<double>(topology.neighbours[i].size()));
  Vec3<T> normal_sum = Vec3<T>::Zero();
  for (const int f : topology.incident[i]) {
    const Vec3<T> a = p(topology.faces(f, 0)), b = p(topology.faces(f, 1)),
                  c = p(topology.faces(f, 2));
    normal_sum += (b - a).cross(c - a);
  }
  const Vec3<T> v = p(i);
  const Eigen::Matrix<T, 3, 3> frame = LocalFrame<T>(v, p(topology.neighbours[i][0]), normal_sum);
  const Vec3<T> w = omega.row(i).transpose().cast<T>();
  return mean - v - frame * w;
}

// The vertices each residual depends on: the vertex, its one-ring and its faces' corners.
std::vector<std::vector<int>> Support(const LaplaceTopology& topology) {
  std::vector<std::vector<int>> support(topology.NumVertices());
  for (int i = 0; i < topology.NumVertices(); ++i) {
    std::vector<int>& s = support[i];
    s.push_back(i);
    s.insert(s.end(), topology.neighbours[i].begin(), topology.neighbours[i].end());
    for (const int f : topology.incident[i])
      for (int k = 0; k < 3; ++k) s.push_back(topology.faces(f, k));
    std::sort(s.begin(), s.end());
    s.erase(std::unique(s.begin(), s.end()), s.end());
  }
  return support;
}

class Energy final : public ceres::FirstOrderFunction {
 public:
  Energy(const LaplaceTopology& topology, const LocalOffsets& omega)
      : topology_(topology), omega_(omega), support_(Support(topology)) {}

  int NumParameters() const override { return 3 * topology_.NumVertices(); }

  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    const int n = topology_.NumVertices();
    const auto at = [x](int j) { return Vec3<double>(x[3 * j], x[3 * j + 1], x[3 * j + 2]); };
    double e = 0;
    if (gradient != nullptr) std::fill(gradient, gradient + 3 * n, 0.0);
    using J = ceres::Jet<double, 3>;
    for (int i = 0; i < n; ++i) {
      const Vec3<double> r = Residual<double>(topology_, omega_, i, at);
      if (!r.allFinite()) return false;
      e += r.squaredNorm();
      if (gradient == nullptr) continue;
      // ∂E/∂v_k += 2 (∂r_i/∂v_k)ᵀ r_i, one jet pass per vertex of the support.
      for (const int k : support_[i]) {
        const auto jet_at = [x, k](int j) {
          Vec3<J> q = Vec3<J>(J(x[3 * j]), J(x[3 * j + 1]), J(x[3 * j + 2]));
          if (j == k)
            for (int a = 0; a < 3; ++a) q[a].v[a] = 1;
          return q;
        };
        const Vec3<J> rj = Residual<J>(topology_, omega_, i, jet_at);
        for (int a = 0; a < 3; ++a)
          gradient[3 * k + a] += 2 * (rj[0].v[a] * r[0] + rj[1].v[a] * r[1] + rj[2].v[a] * r[2]);
      }
    }
    *cost = e;
    return true;
  }

 private:
  const LaplaceTopology& topology_;
  const LocalOffsets& omega_;
  const std::vector<std::vector<int>> support_;
};

}  // namespace

absl::Status ReconstructOptions::Validate() const {
  if (fixed_point_iterations < 0)
    return absl::InvalidArgumentError("ReconstructOptions.fixed_point_iterations must be >= 0");
  if (lbfgs_iterations < 0)
    return absl::InvalidArgumentError("ReconstructOptions.lbfgs_iterations must be >= 0");
  if (!(function_tolerance > 0))
    return absl::InvalidArgumentError("ReconstructOptions.function_tolerance must be > 0");
  if (std::isnan(scale)) return absl::InvalidArgumentError("ReconstructOptions.scale is NaN");
  if (scale_sources < 1)
    return absl::InvalidArgumentError("ReconstructOptions.scale_sources must be >= 1");
  return absl::OkStatus();
}

double ReconstructionEnergy(const LaplaceTopology& topology, const LocalOffsets& omega,
                            const Vertices& vertices) {
  const auto at = [&vertices](int j) -> Vec3<double> { return vertices.row(j).transpose(); };
  double e = 0;
  for (int i = 0; i < topology.NumVertices(); ++i)
    e += Residual<double>(topology, omega, i, at).squaredNorm();
  return e;
}

absl::StatusOr<ReconstructResult> Reconstruct(const LaplaceTopology& topology,
                                              const LocalOffsets& omega, const Vertices& start,
                                              const ReconstructOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const int n = topology.NumVertices();
  if (omega.rows() != n || start.rows() != n)
    return absl::InvalidArgumentError(absl::StrCat("reconstruct: the topology has ", n,
                                                   " vertices, the local coordinates ",
                                                   omega.rows(), " and the start ", start.rows()));
  ReconstructResult result;
  Vertices v = start;
  result.start_energy = ReconstructionEnergy(topology, omega, v);
  // 1. The fixed point.
  for (int it = 0; it < options.fixed_point_iterations; ++it) {
    const std::vector<Eigen::Matrix3d> frames = LocalFrames(topology, v);
    const Vertices delta = LaplaceOffsets(topology, v);
    Vertices next(n, 3);
    for (int i = 0; i < n; ++i) {
      // d(v_i) = mean − ωf = v_i + Δ_i − ωf.
      const Eigen::RowVector3d d =
          v.row(i) + delta.row(i) - (frames[i] * omega.row(i).transpose()).transpose();
      next.row(i) = 0.5 * v.row(i) + 0.5 * d;
    }
    if (!next.allFinite())
      return absl::InternalError(
          absl::StrCat("reconstruct: a frame degenerated in fixed-point iteration ", it + 1));
    v = std::move(next);
  }
  result.fixed_point_energy = ReconstructionEnergy(topology, omega, v);
  // 2. L-BFGS.
  if (options.lbfgs_iterations > 0) {
    ceres::GradientProblem problem(new Energy(topology, omega));
    ceres::GradientProblemSolver::Options o;
    o.line_search_direction_type = ceres::LBFGS;
    o.max_num_iterations = options.lbfgs_iterations;
    o.function_tolerance = options.function_tolerance;
    o.gradient_tolerance = 1e-14;
    o.parameter_tolerance = 1e-14;
    o.logging_type = ceres::SILENT;
    ceres::GradientProblemSolver::Summary summary;
    Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(v.data(), 3 * n);
    ceres::Solve(o, problem, x.data(), &summary);
    if (!summary.IsSolutionUsable())
      return absl::InternalError(absl::StrCat("reconstruct: L-BFGS failed: ", summary.message));
    v = Eigen::Map<const Vertices>(x.data(), n, 3);
    result.lbfgs_iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  }
  result.energy = ReconstructionEnergy(topology, omega, v);
  // 3. The scale.
  if (options.scale > 0) {
    TriMesh mesh{v, topology.faces};
    const absl::StatusOr<MeanGeodesic> g =
        MeanGeodesicDistance(mesh, options.scale_sources, options.scale_seed);
    if (!g.ok()) return g.status();
    if (!(g->mean > 0))
      return absl::InternalError("reconstruct: the answer collapsed to a point (no scale)");
    result.scale_factor = options.scale / g->mean;
    const Eigen::RowVector3d centroid = v.colwise().mean();
    v = ((v.rowwise() - centroid) * result.scale_factor).rowwise() + centroid;
  }
  result.vertices = std::move(v);
  return result;
}

}  // namespace scape
