#pragma once

// The search vector of a fit: [transl (3, metres), global_orient (3, axis-angle), body_pose (#DOF,
// radians), betas (K, units of σ)], and the box the fitter searches in.

#include <Eigen/Core>

#include "core/body/body_params.h"
#include "core/body/skeleton.h"

namespace scape {

struct ParameterLayout {
  // The heading: global_orient's z component, the turn about the up axis of a +Z-up model.
  static constexpr int kHeading = 5;

  int num_dofs = 0;   // #DOF
  int num_betas = 0;  // K
  // Known measurements: the betas a vector holds count as this subspace's (empty: as they are).
  ShapeConstraint shape;
  int Size() const { return 6 + num_dofs + num_betas; }
  // The search vector of a body; a body_pose of another size leaves the angles 0, missing betas 0.
  Eigen::VectorXd ToVector(const BodyParams& p) const;
  // The body of a search vector of Size() entries, its betas moved into `shape`.
  BodyParams FromVector(const Eigen::VectorXd& x) const;
  // The fitter's space: the skeleton's joint limits and betas within ±3σ; the root unbounded.
  void Bounds(const Skeleton& skeleton, Eigen::VectorXd* lower, Eigen::VectorXd* upper) const;
};

}  // namespace scape
