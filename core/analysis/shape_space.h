#pragma once

// Linear shape spaces and their quality (seed: posture-invariant-shape-analysis §3.3 and §4.3).
// Two spaces of one database in correspondence:
//   - the posture-invariant space: PCA on each mesh's local coordinates and scale,
//     [ω_1¹ ω_1² ω_1³ … ω_n³ s] (core/analysis/local_coordinates.h), no alignment needed;
//   - the standard space: PCA on the vertex coordinates [x_1 y_1 z_1 … z_n] after generalized
//     Procrustes analysis (rotations and translations onto the running mean).
// A space's weights are normalized (each axis scaled to unit variance, as the seed's §3.3).
//
// Quality, after Styner et al. (the seed's [23]), for k = 1 … K components of m samples:
//   compactness   C(k) = Σ_{i<=k} λ_i / Σ_i λ_i, its standard error sqrt(2/m) · C(k) (each
//                 eigenvalue's sampling error is λ·sqrt(2/m));
//   generalization G(k): each sample left out in turn, the space learned from the others, the
//                 distance between the sample and its projection onto the first k axes; the mean
//                 over samples, standard error σ/sqrt(m − 1);
//   specificity   S(k): random shapes drawn uniformly in the normalized weights of the first k
//                 axes (each in [−√3, √3], unit variance), the distance of each to its nearest
//                 sample; the mean, standard error σ/sqrt(n).
// Distances are the space's own (ShapeDistance): the mean vertex distance for the standard space
// (metres), the root mean square of the local coordinates' differences for the posture-invariant
// one (metres of Laplace offset, its scale entry included as one more coordinate).

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace scape {

struct ShapeSpace {
  Eigen::VectorXd mean;       // D
  Eigen::MatrixXd axes;       // D × K, orthonormal columns, by descending variance
  Eigen::VectorXd variances;  // K, λ_1 >= λ_2 >= … > 0
  double total_variance = 0;  // Σ of every eigenvalue of the samples' covariance

  int NumComponents() const { return static_cast<int>(variances.size()); }
  // The normalized weights of x on the first k axes: a_iᵀ(x − mean)/√λ_i.
  Eigen::VectorXd Weights(const Eigen::VectorXd& x, int k) const;
  // mean + Σ_i w_i √λ_i a_i over w's entries.
  Eigen::VectorXd FromWeights(const Eigen::VectorXd& w) const;
  // The projection of x onto the first k axes (FromWeights(Weights(x, k))).
  Eigen::VectorXd Project(const Eigen::VectorXd& x, int k) const;
};

// PCA of the rows of `samples` (m × D, m >= 2), keeping at most `max_components` (>= 1) axes of
// non-zero variance. InvalidArgument for fewer than two samples or non-finite entries.
absl::StatusOr<ShapeSpace> LearnShapeSpace(const Eigen::MatrixXd& samples, int max_components);

// Generalized Procrustes analysis: each mesh rotated and translated onto the mean of all, until
// the mean moves less than 1e-9 of its size or after `iterations` rounds. The first mesh's frame
// is kept (the mean starts as it). Meshes must share their vertex count (InvalidArgument).
absl::StatusOr<std::vector<Vertices>> GeneralizedProcrustes(const std::vector<Vertices>& meshes,
                                                            int iterations = 20);

// A distance between two feature vectors of a space.
using ShapeDistance = std::function<double(const Eigen::VectorXd&, const Eigen::VectorXd&)>;
// The mean vertex distance between two vectors of flattened vertices (x y z per vertex).
double MeanVertexDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b);
// The root mean square of the entries' differences.
double RootMeanSquareDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b);

struct QualityCurve {
  std::vector<double> value, standard_error;  // index k − 1
};
struct ShapeSpaceQuality {
  QualityCurve compactness, generalization, specificity;
};
struct QualityOptions {
  int max_components = 20;        // K, >= 1 (capped at m − 2, what a left-out space can hold)
  int specificity_samples = 200;  // random shapes per k, >= 1
  uint64_t seed = 1;
  int threads = 2;  // >= 1; `distance` is called from all of them
};
// The three measures of the rows of `samples` (m >= 3) for k = 1 … K.
absl::StatusOr<ShapeSpaceQuality> MeasureQuality(const Eigen::MatrixXd& samples,
                                                 const ShapeDistance& distance,
                                                 const QualityOptions& options = {});

}  // namespace scape
