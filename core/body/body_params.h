#pragma once

#include <Eigen/Core>

namespace scape {

// The state of one body, named as in smplx (DESIGN.md).
struct BodyParams {
  // Translation of the root joint from its rest position, world frame, metres.
  Eigen::Vector3d transl = Eigen::Vector3d::Zero();
  // Rotation of the root part about its rest joint position, axis-angle, radians.
  Eigen::Vector3d global_orient = Eigen::Vector3d::Zero();
  // Joint angles of the non-root joints, radians, in the skeleton's DOF order (Skeleton::DofName).
  Eigen::VectorXd body_pose;
  // Shape coefficients in units of each PCA component's standard deviation (prior N(0, I)).
  Eigen::VectorXd betas;
};

}  // namespace scape
