#include "core/fit/parameter_layout.h"

#include <algorithm>
#include <limits>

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
  p.betas = shape.Apply(x.segment(6 + num_dofs, num_betas));
  return p;
}

void ParameterLayout::Bounds(const Skeleton& skeleton, Eigen::VectorXd* lower,
                             Eigen::VectorXd* upper) const {
  *lower = Eigen::VectorXd::Constant(Size(), -std::numeric_limits<double>::infinity());
  *upper = -*lower;
  for (int j = 1; j < skeleton.NumJoints(); ++j) {
    for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k) {
      const int i = 6 + skeleton.DofOffset(j) + static_cast<int>(k);
      (*lower)[i] = skeleton.joint(j).dofs[k].min_angle;
      (*upper)[i] = skeleton.joint(j).dofs[k].max_angle;
    }
  }
  lower->tail(num_betas).setConstant(-3);
  upper->tail(num_betas).setConstant(3);
}

}  // namespace scape
