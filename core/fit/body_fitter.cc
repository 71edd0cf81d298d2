#include "core/fit/body_fitter.h"

#include <chrono>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/status_macros.h"

namespace scape {

Eigen::VectorXd ParameterLayout::ToVector(const BodyParams& p) const {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(Size());
  x.segment<3>(0) = p.transl;
  x.segment<3>(3) = p.global_orient;
  if (p.body_pose.size() == num_dofs) x.segment(6, num_dofs) = p.body_pose;
  for (int b = 0; b < std::min<int>(num_betas, static_cast<int>(p.betas.size())); ++b)
    x[6 + num_dofs + b] = p.betas[b];
  return x;
}

BodyParams ParameterLayout::FromVector(const Eigen::VectorXd& x) const {
  BodyParams p;
  p.transl = x.segment<3>(0);
  p.global_orient = x.segment<3>(3);
  p.body_pose = x.segment(6, num_dofs);
  p.betas = x.segment(6 + num_dofs, num_betas);
  return p;
}

absl::Status BodyFitOptions::Validate() const {
  SCAPE_RETURN_IF_ERROR(search.Validate());
  if (betas < 0) return absl::InvalidArgumentError("BodyFitOptions.betas must be >= 0");
  if (!(pose_prior_stddev > 0) || !(prior_weight >= 0))
    return absl::InvalidArgumentError("BodyFitOptions: pose_prior_stddev > 0, prior_weight >= 0");
  if (!(position_stddev > 0) || !(pose_stddev > 0) || !(beta_stddev > 0))
    return absl::InvalidArgumentError("BodyFitOptions: initial spreads must be > 0");
  if (!(coarse_fraction >= 0 && coarse_fraction <= medium_fraction && medium_fraction <= 1))
    return absl::InvalidArgumentError(
        "BodyFitOptions: need 0 <= coarse_fraction <= medium_fraction <= 1");
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Vector3d> SilhouetteCentre(const CameraRig& rig,
                                                 const std::vector<cv::Mat>& masks) {
  if (static_cast<int>(masks.size()) != rig.NumCameras())
    return absl::InvalidArgumentError("silhouette centre: one mask per camera is needed");
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int views = 0;
  for (int v = 0; v < rig.NumCameras(); ++v) {
    if (masks[v].empty()) continue;
    const cv::Moments m = cv::moments(masks[v], true);
    if (m.m00 < 1) continue;
    const Camera& c = rig.cameras[v];
    // The ray through the centroid (distortion ignored: a starting point, refined by the search).
    const Eigen::Vector3d pixel(m.m10 / m.m00, m.m01 / m.m00, 1.0);
    const Eigen::Vector3d d = (c.R.transpose() * c.K.inverse() * pixel).normalized();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * c.Center();
    ++views;
  }
  if (views < 2)
    return absl::FailedPreconditionError(
        "silhouette centre: at least two views with a foreground are needed");
  return Eigen::Vector3d(a.ldlt().solve(b));
}

absl::StatusOr<BodyFit> FitBody(const HypothesisEvaluator& evaluator, const BodyFitOptions& options,
                                const BodyParams* start, const Eigen::Vector3d& centre,
                                const std::atomic<bool>* cancel) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const auto t0 = std::chrono::steady_clock::now();
  const ScapeModel& model = evaluator.synthesizer().model();
  const Skeleton& skel = model.skeleton;
  ParameterLayout layout{skel.NumPoseDofs(), std::min(options.betas, model.NumBetas())};
  const int d = layout.Size(), nd = layout.num_dofs;

  // The space: joint limits, ±3σ betas, a metre around the start, any heading.
  SearchSpace space;
  space.lower = Eigen::VectorXd::Constant(d, -std::numeric_limits<double>::infinity());
  space.upper = -space.lower;
  space.stddev.resize(d);
  for (int j = 1; j < skel.NumJoints(); ++j) {
    for (size_t k = 0; k < skel.joint(j).dofs.size(); ++k) {
      const int i = 6 + skel.DofOffset(j) + static_cast<int>(k);
      space.lower[i] = skel.joint(j).dofs[k].min_angle;
      space.upper[i] = skel.joint(j).dofs[k].max_angle;
    }
  }
  for (int b = 0; b < layout.num_betas; ++b) {
    space.lower[6 + nd + b] = -3;
    space.upper[6 + nd + b] = 3;
  }
  if (start != nullptr) {
    space.mean = layout.ToVector(*start);
    space.stddev.segment<3>(0).setConstant(0.3 * options.position_stddev);
    space.stddev.segment<3>(3).setConstant(0.1);
    space.stddev.segment(6, nd).setConstant(0.3 * options.pose_stddev);
    space.stddev.segment(6 + nd, layout.num_betas).setConstant(0.3 * options.beta_stddev);
  } else {
    BodyParams p;
    p.transl = centre - skel.joint(0).rest_position;
    space.mean = layout.ToVector(p);
    space.stddev.segment<3>(0).setConstant(options.position_stddev);
    space.stddev.segment<3>(3) << 0.05, 0.05, 1.5;  // heading searched
    space.stddev.segment(6, nd).setConstant(options.pose_stddev);
    space.stddev.segment(6 + nd, layout.num_betas).setConstant(options.beta_stddev);
  }
  space.lower.segment<3>(0) = space.mean.segment<3>(0).array() - 1.0;
  space.upper.segment<3>(0) = space.mean.segment<3>(0).array() + 1.0;
  space.mean = space.mean.cwiseMax(space.lower).cwiseMin(space.upper);

  const auto prior = [&](const Eigen::VectorXd& x) {
    const double s2 = options.pose_prior_stddev * options.pose_prior_stddev;
    return options.prior_weight * (0.5 * x.segment(6, nd).squaredNorm() / s2 +
                                   0.5 * x.segment(6 + nd, layout.num_betas).squaredNorm());
  };
  // Coarse to fine: three chained searches.
  const int layers = options.search.layers;
  const int coarse = static_cast<int>(std::lround(options.coarse_fraction * layers));
  const int medium = static_cast<int>(std::lround(options.medium_fraction * layers)) - coarse;
  const int fine = layers - coarse - medium;
  const bool have_lod = evaluator.low_detail() != nullptr;
  const int top = evaluator.NumLevels() - 1;
  struct Stage {
    int layers;
    EvaluationLevel level;
  };
  const Stage stages[] = {{coarse, {std::min(2, top), have_lod}},
                          {medium, {std::min(1, top), have_lod}},
                          {fine, {0, false}}};
  BodyFit fit;
  Eigen::VectorXd best = space.mean;
  uint64_t seed = options.search.seed;
  for (const Stage& stage : stages) {
    if (stage.layers <= 0) continue;
    AnnealedSearchOptions so = options.search;
    so.layers = stage.layers;
    so.seed = seed++;
    if (options.search.time_budget_s > 0) {
      const double used =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      so.time_budget_s = std::max(1e-3, options.search.time_budget_s - used);
    }
    std::atomic<bool> failed{false};
    const auto cost = [&](const Eigen::VectorXd& x) {
      auto c = evaluator.Evaluate(layout.FromVector(x), stage.level);
      if (!c.ok()) {
        failed = true;
        return 1e9;
      }
      return *c + prior(x);
    };
    SCAPE_ASSIGN_OR_RETURN(SearchResult r, AnnealedSearch(cost, space, so, cancel));
    if (failed) return absl::InternalError("fit: an evaluation failed");
    fit.evaluations += r.evaluations;
    best = r.best;
    // The next stage starts from this one's weighted particles (and its best).
    space.mean = r.best;
    space.stddev = r.stddev.cwiseMax(1e-4);
    if (r.stopped) {
      fit.stopped = true;
      break;
    }
  }
  fit.params = layout.FromVector(best);
  SCAPE_ASSIGN_OR_RETURN(fit.cost, evaluator.Evaluate(fit.params, {0, false}, &fit.per_view));
  if (start != nullptr) {
    // Never worse than the starting body (the coarse stages judge at low resolution).
    const BodyParams s = layout.FromVector(layout.ToVector(*start));
    std::vector<SilhouetteScore> per_view;
    SCAPE_ASSIGN_OR_RETURN(const double c, evaluator.Evaluate(s, {0, false}, &per_view));
    if (c < fit.cost) {
      fit.params = s;
      fit.cost = c;
      fit.per_view = per_view;
    }
  }
  fit.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fit;
}

}  // namespace scape
