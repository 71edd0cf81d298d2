#pragma once

#include <algorithm>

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
  // Per-part shape coefficients, #J by at most K (row j shapes the faces of part j, in the same
  // units as betas; missing columns are 0), which then stand in for betas; empty: every part has
  // betas. The intuitive shape controls' part-restricted map makes them
  // (core/measure/shape_controls.h); a fit never searches them.
  Eigen::MatrixXd part_betas;
};

// An affine subspace of the first n betas that a fit must stay in (measurements known in
// advance): the betas a search proposes count as projector · betas + offset. Empty: none.
struct ShapeConstraint {
  Eigen::MatrixXd projector;  // n by n
  Eigen::VectorXd offset;     // n
  bool empty() const { return offset.size() == 0; }
  // The first n entries of `betas` moved into the subspace (missing ones read as 0); the others
  // kept.
  Eigen::VectorXd Apply(const Eigen::VectorXd& betas) const {
    if (empty()) return betas;
    const Eigen::Index n = offset.size();
    Eigen::VectorXd head = Eigen::VectorXd::Zero(n);
    head.head(std::min(n, betas.size())) = betas.head(std::min(n, betas.size()));
    Eigen::VectorXd out = betas.size() > n ? betas : Eigen::VectorXd(n);
    out.head(n) = projector * head + offset;
    return out;
  }
};

}  // namespace scape
