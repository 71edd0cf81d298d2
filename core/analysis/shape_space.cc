#include "core/analysis/shape_space.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "absl/strings/str_cat.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/parallel_for.h"

namespace scape {
namespace {

// PCA from the Gram matrix `gram` (m × m) of the centred rows `centred` (m × D).
ShapeSpace FromGram(const Eigen::MatrixXd& centred, const Eigen::MatrixXd& gram,
                    const Eigen::VectorXd& mean, int max_components) {
  const int m = static_cast<int>(centred.rows());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram / (m - 1));
  ShapeSpace s;
  s.mean = mean;
  s.total_variance = std::max(0.0, eig.eigenvalues().sum());
  const double floor = 1e-12 * std::max(s.total_variance, 1e-300);
  std::vector<int> keep;
  for (int i = m - 1; i >= 0 && static_cast<int>(keep.size()) < max_components; --i)
    if (eig.eigenvalues()[i] > floor) keep.push_back(i);
  s.axes.resize(centred.cols(), static_cast<Eigen::Index>(keep.size()));
  s.variances.resize(static_cast<Eigen::Index>(keep.size()));
  for (size_t k = 0; k < keep.size(); ++k) {
    const double lambda = eig.eigenvalues()[keep[k]];
    s.variances[k] = lambda;
    s.axes.col(k) = (centred.transpose() * eig.eigenvectors().col(keep[k])).normalized();
  }
  return s;
}

Eigen::VectorXd RowMean(const Eigen::MatrixXd& x) { return x.colwise().mean().transpose(); }

}  // namespace

Eigen::VectorXd ShapeSpace::Weights(const Eigen::VectorXd& x, int k) const {
  k = std::min(k, NumComponents());
  return (axes.leftCols(k).transpose() * (x - mean)).cwiseQuotient(variances.head(k).cwiseSqrt());
}

Eigen::VectorXd ShapeSpace::FromWeights(const Eigen::VectorXd& w) const {
  const int k = std::min<int>(static_cast<int>(w.size()), NumComponents());
  return mean + axes.leftCols(k) * w.head(k).cwiseProduct(variances.head(k).cwiseSqrt());
}

Eigen::VectorXd ShapeSpace::Project(const Eigen::VectorXd& x, int k) const {
  k = std::min(k, NumComponents());
  return mean + axes.leftCols(k) * (axes.leftCols(k).transpose() * (x - mean));
}

absl::StatusOr<ShapeSpace> LearnShapeSpace(const Eigen::MatrixXd& samples, int max_components) {
  if (samples.rows() < 2)
    return absl::InvalidArgumentError(
        absl::StrCat("shape space: needs at least 2 samples, got ", samples.rows()));
  if (max_components < 1)
    return absl::InvalidArgumentError("shape space: max_components must be >= 1");
  if (!samples.allFinite())
    return absl::InvalidArgumentError("shape space: a sample has a non-finite entry");
  const Eigen::VectorXd mean = RowMean(samples);
  const Eigen::MatrixXd centred = samples.rowwise() - mean.transpose();
  return FromGram(centred, centred * centred.transpose(), mean, max_components);
}

absl::StatusOr<std::vector<Vertices>> GeneralizedProcrustes(const std::vector<Vertices>& meshes,
                                                            int iterations) {
  if (meshes.empty()) return absl::InvalidArgumentError("Procrustes: no meshes");
  for (size_t i = 0; i < meshes.size(); ++i)
    if (meshes[i].rows() != meshes[0].rows())
      return absl::InvalidArgumentError(absl::StrCat("Procrustes: mesh ", i, " has ",
                                                     meshes[i].rows(), " vertices, mesh 0 ",
                                                     meshes[0].rows()));
  std::vector<Vertices> aligned = meshes;
  Vertices mean = meshes[0];
  for (int it = 0; it < iterations; ++it) {
    for (size_t i = 0; i < meshes.size(); ++i) {
      aligned[i] = AlignedOnto(meshes[i], mean);
    }
    Vertices next = Vertices::Zero(mean.rows(), 3);
    for (const Vertices& a : aligned) next += a;
    next /= static_cast<double>(aligned.size());
    const double change = (next - mean).norm(),
                 size = (mean.rowwise() - mean.colwise().mean()).norm();
    mean = std::move(next);
    if (change <= 1e-9 * std::max(size, 1e-300)) break;
  }
  return aligned;
}

double MeanVertexDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::Index n = a.size() / 3;
  double sum = 0;
  for (Eigen::Index i = 0; i < n; ++i) sum += (a.segment<3>(3 * i) - b.segment<3>(3 * i)).norm();
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

double RootMeanSquareDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() > 0 ? std::sqrt((a - b).squaredNorm() / static_cast<double>(a.size())) : 0.0;
}

absl::StatusOr<ShapeSpaceQuality> MeasureQuality(const Eigen::MatrixXd& samples,
                                                 const ShapeDistance& distance,
                                                 const QualityOptions& options) {
  const int m = static_cast<int>(samples.rows());
  if (m < 3)
    return absl::InvalidArgumentError(
        absl::StrCat("shape space quality: needs at least 3 samples, got ", m));
  if (options.max_components < 1 || options.specificity_samples < 1 || options.threads < 1)
    return absl::InvalidArgumentError(
        "shape space quality: max_components, specificity_samples and threads must be >= 1");
  if (!samples.allFinite())
    return absl::InvalidArgumentError("shape space quality: a sample has a non-finite entry");
  const int k_max = std::min(options.max_components, m - 2);
  // One Gram matrix for the space of all samples and every left-out one; centred on the full mean,
  // to keep its digits (re-centring the left-out ones is exact).
  const Eigen::RowVectorXd full_mean = samples.colwise().mean();
  const Eigen::MatrixXd shifted = samples.rowwise() - full_mean;
  const Eigen::MatrixXd raw_gram = shifted * shifted.transpose();
  const ShapeSpace full = FromGram(shifted, raw_gram, full_mean.transpose(), k_max);
  ShapeSpaceQuality q;
  const auto finish = [](const std::vector<double>& values, double divisor, QualityCurve* curve,
                         int k) {
    double mean = 0;
    for (const double v : values) mean += v;
    mean /= static_cast<double>(values.size());
    double ss = 0;
    for (const double v : values) ss += (v - mean) * (v - mean);
    const double sd = values.size() > 1 ? std::sqrt(ss / (values.size() - 1)) : 0.0;
    curve->value[k] = mean;
    curve->standard_error[k] = sd / divisor;
  };
  for (QualityCurve* c : {&q.compactness, &q.generalization, &q.specificity}) {
    c->value.assign(k_max, 0.0);
    c->standard_error.assign(k_max, 0.0);
  }
  // Compactness.
  double cumulative = 0;
  for (int k = 0; k < k_max; ++k) {
    cumulative += k < full.NumComponents() ? full.variances[k] : 0.0;
    q.compactness.value[k] = full.total_variance > 0 ? cumulative / full.total_variance : 1.0;
    q.compactness.standard_error[k] = std::sqrt(2.0 / m) * q.compactness.value[k];
  }
  // Generalization: the Gram matrix re-centred for each left-out sample; the left-out space's
  // axes from the samples' products with its eigenvectors (no copy of the other samples).
  const Eigen::RowVectorXd total = samples.colwise().sum();
  // Each sample as a contiguous vector (a row of the column-major matrix is strided).
  std::vector<Eigen::VectorXd> vectors(m);
  for (int i = 0; i < m; ++i) vectors[i] = samples.row(i).transpose();
  std::vector<std::vector<double>> errors(k_max, std::vector<double>(m));
  const auto leave_out = [&](int j) {
    std::vector<int> rows;
    for (int i = 0; i < m; ++i)
      if (i != j) rows.push_back(i);
    Eigen::MatrixXd gram(m - 1, m - 1);
    for (int a = 0; a < m - 1; ++a)
      for (int b = 0; b < m - 1; ++b) gram(a, b) = raw_gram(rows[a], rows[b]);
    const Eigen::VectorXd row_sum = gram.rowwise().mean();
    const double grand = row_sum.mean();
    // Centred Gram: G − r 1ᵀ − 1 rᵀ + t.
    gram = (gram.colwise() - row_sum).rowwise() - row_sum.transpose();
    gram.array() += grand;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram / (m - 2));
    const double floor = 1e-12 * std::max(eig.eigenvalues().sum(), 1e-300);
    // The kept eigenvectors, spread back to all m rows (row j zero).
    std::vector<int> keep;
    for (int i = m - 2; i >= 0 && static_cast<int>(keep.size()) < k_max; --i)
      if (eig.eigenvalues()[i] > floor) keep.push_back(i);
    Eigen::MatrixXd u = Eigen::MatrixXd::Zero(m, static_cast<Eigen::Index>(keep.size()));
    for (size_t k = 0; k < keep.size(); ++k)
      for (int a = 0; a < m - 1; ++a) u(rows[a], k) = eig.eigenvectors()(a, keep[k]);
    const Eigen::VectorXd mean = ((total - samples.row(j)) / (m - 1.0)).transpose();
    // Axes: Σ_i u_i (x_i − mean) = Xᵀu − (Σ u) mean, normalized.
    Eigen::MatrixXd axes = samples.transpose() * u;
    for (Eigen::Index k = 0; k < axes.cols(); ++k) {
      axes.col(k) -= u.col(k).sum() * mean;
      axes.col(k).normalize();
    }
    const Eigen::VectorXd& x = vectors[j];
    const Eigen::VectorXd coefficients = axes.transpose() * (x - mean);
    Eigen::VectorXd projection = mean;
    for (int k = 0; k < k_max; ++k) {
      if (k < axes.cols()) projection += coefficients[k] * axes.col(k);
      errors[k][j] = distance(x, projection);
    }
  };
  ParallelFor(m, options.threads, leave_out);
  for (int k = 0; k < k_max; ++k) finish(errors[k], std::sqrt(m - 1.0), &q.generalization, k);
  // Specificity: the random weights drawn in order (the same for any number of threads).

  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(-std::sqrt(3.0), std::sqrt(3.0));
  for (int k = 0; k < k_max; ++k) {
    std::vector<Eigen::VectorXd> weights(options.specificity_samples);
    for (Eigen::VectorXd& w : weights) {
      w.resize(k + 1);
      for (int i = 0; i <= k; ++i) w[i] = uniform(rng);
    }
    std::vector<double> nearest(options.specificity_samples);
    ParallelFor(options.specificity_samples, options.threads, [&](int r) {
      const Eigen::VectorXd shape = full.FromWeights(weights[r]);
      double best = std::numeric_limits<double>::infinity();
      for (int i = 0; i < m; ++i) best = std::min(best, distance(shape, vectors[i]));
      nearest[r] = best;
    });
    finish(nearest, std::sqrt(static_cast<double>(options.specificity_samples)), &q.specificity, k);
  }
  return q;
}

}  // namespace scape
