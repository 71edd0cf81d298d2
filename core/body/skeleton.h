#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"

namespace scape {

// One rotational degree of freedom of a joint: an angle about a body-frame axis, with limits.
struct JointDof {
  int axis = 0;            // 0 = x, 1 = y, 2 = z of the joint's rest frame (= the body frame).
  double min_angle = 0.0;  // radians
  double max_angle = 0.0;  // radians, >= min_angle
};

// A joint of the kinematic tree. Joint j moves rigid part j relative to its parent's part, so parts
// and joints share indices; the root joint (parent −1) carries global_orient and has no DOFs of its
// own.
struct Joint {
  std::string name;
  int parent = -1;
  // Rest position, body frame (+X right, +Y forward, +Z up in the default conventions), metres.
  Eigen::Vector3d rest_position = Eigen::Vector3d::Zero();
  // The joint's rest frame: its columns are the DOF axes x, y, z expressed in the body frame.
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();
  // Euler angles applied in this order: R_local = F · R(axis_0, θ_0) · R(axis_1, θ_1) · … · Fᵀ.
  std::vector<JointDof> dofs;
};

// Per-joint world rotations and 3D positions of a posed rest skeleton.
struct SkeletonPose {
  std::vector<Eigen::Matrix3d> world_rotations;  // #J, world_from_part rotation of each part
  std::vector<Eigen::Matrix3d> local_rotations;  // #J, parent_from_part (root: global_orient)
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> joint_positions;  // #J by 3, world, m
};

// A tree of rigid parts with named joints. Immutable once created; the root is joint 0 and every
// joint is listed after its parent.
class Skeleton {
 public:
  Skeleton() = default;

  // Validates the joints (one root listed first, parents in range and before their children, no
  // cycles, unique non-empty names, finite rest positions, proper rotation frames, axes in {0,1,2},
  // min <= max limits).
  static absl::StatusOr<Skeleton> Create(std::vector<Joint> joints);

  int NumJoints() const { return static_cast<int>(joints_.size()); }
  // Length of body_pose: the DOFs of all non-root joints.
  int NumPoseDofs() const { return num_pose_dofs_; }
  const Joint& joint(int j) const { return joints_[j]; }
  const std::vector<Joint>& joints() const { return joints_; }
  // Index of the joint's first DOF in body_pose.
  int DofOffset(int j) const { return dof_offset_[j]; }
  // "l_knee.x" style name of body_pose entry i.
  std::string DofName(int i) const;
  // Index of the named joint, or −1.
  int FindJoint(const std::string& name) const;
  // Children of joint j, ascending.
  const std::vector<int>& Children(int j) const { return children_[j]; }
  // Joints adjacent to part p: its own joint (unless p is the root) followed by its children's.
  std::vector<int> AdjacentJoints(int p) const;

  // Parent-from-part rotation of non-root joint j for the given body_pose.
  Eigen::Matrix3d LocalRotation(int j, const Eigen::VectorXd& body_pose) const;
  // The inverse: joint j's DOF angles (its #DOF entries of body_pose) whose LocalRotation comes
  // nearest `local` (least squares on the matrix entries, Gauss–Newton from the rest pose), so a
  // rotation described in body axes becomes angles about the joint's own rest frame. Exact for a
  // joint with three DOF axes and a rotation whose Euler angles are within ±90°; not clamped.
  Eigen::VectorXd AnglesFor(int j, const Eigen::Matrix3d& local) const;
  // The derivatives of `f` (a function of body_pose) by joint j's DOF angles at `body_pose`,
  // central differences: one column per DOF, for the Gauss–Newton solves over a joint's angles.
  Eigen::MatrixXd DofJacobian(
      int j, const Eigen::VectorXd& body_pose,
      const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f) const;

  // Forward kinematics of the rigid rest skeleton: part rotations and joint positions in the world.
  // The root rotates by global_orient about its rest position, which then moves by transl.
  // body_pose must have NumPoseDofs() entries (checked by the caller; see CheckParams).
  SkeletonPose Pose(const BodyParams& params) const;

  // Checks body_pose's length and that every value of the parameters is finite; names the field.
  absl::Status CheckParams(const BodyParams& params, int num_betas) const;

  // Clamps body_pose into the joint limits.
  void ClampToLimits(Eigen::VectorXd* body_pose) const;

 private:
  std::vector<Joint> joints_;
  std::vector<int> dof_offset_;
  std::vector<std::vector<int>> children_;
  int num_pose_dofs_ = 0;
};

}  // namespace scape
