#include "core/body/skeleton.h"

#include <Eigen/LU>
#include <Eigen/QR>

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/body/rotation.h"

namespace scape {

absl::StatusOr<Skeleton> Skeleton::Create(std::vector<Joint> joints) {
  const int n = static_cast<int>(joints.size());
  if (n == 0) return absl::InvalidArgumentError("skeleton: no joints");
  std::set<std::string> names;
  for (int j = 0; j < n; ++j) {
    const Joint& jt = joints[j];
    const std::string who = absl::StrCat("skeleton: joint ", j, " '", jt.name, "'");
    if (jt.name.empty())
      return absl::InvalidArgumentError(absl::StrCat("skeleton: joint ", j, " has no name"));
    if (!names.insert(jt.name).second) {
      return absl::InvalidArgumentError(absl::StrCat(who, ": duplicate name"));
    }
    if (jt.parent < -1 || jt.parent >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat(who, ": parent index ", jt.parent, " out of range [-1, ", n, ")"));
    }
    if ((jt.parent == -1) != (j == 0)) {
      return absl::InvalidArgumentError(
          absl::StrCat(who, j == 0 ? ": the first joint must be the root (parent -1)"
                                   : ": only the first joint may be a root (parent -1)"));
    }
    if (!jt.rest_position.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(who, ": rest_position is not finite"));
    }
    if (!jt.frame.allFinite() ||
        (jt.frame.transpose() * jt.frame - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        jt.frame.determinant() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(who, ": frame is not a rotation matrix"));
    }
    if (j == 0 && !jt.dofs.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(who, ": the root has no DOFs (global_orient rotates it)"));
    }
    for (size_t d = 0; d < jt.dofs.size(); ++d) {
      const JointDof& dof = jt.dofs[d];
      if (dof.axis < 0 || dof.axis > 2) {
        return absl::InvalidArgumentError(
            absl::StrCat(who, ": dof ", d, " axis ", dof.axis, " not in {0,1,2}"));
      }
      if (!std::isfinite(dof.min_angle) || !std::isfinite(dof.max_angle) ||
          dof.min_angle > dof.max_angle) {
        return absl::InvalidArgumentError(absl::StrCat(who, ": dof ", d, " limits [", dof.min_angle,
                                                       ", ", dof.max_angle, "] invalid"));
      }
    }
  }
  // Cycles: following parents from any joint must reach the root within n steps.
  for (int j = 0; j < n; ++j) {
    int cur = j;
    for (int steps = 0; cur != -1; ++steps) {
      if (steps > n) {
        return absl::InvalidArgumentError(absl::StrCat("skeleton: joint ", j, " '", joints[j].name,
                                                       "' is on a cycle of parents"));
      }
      cur = joints[cur].parent;
    }
  }
  for (int j = 1; j < n; ++j) {
    if (joints[j].parent >= j) {
      return absl::InvalidArgumentError(absl::StrCat("skeleton: joint ", j, " '", joints[j].name,
                                                     "' is listed before its parent ",
                                                     joints[j].parent));
    }
  }
  Skeleton s;
  s.joints_ = std::move(joints);
  s.children_.assign(n, {});
  s.dof_offset_.assign(n, 0);
  for (int j = 0; j < n; ++j) {
    if (j > 0) s.children_[s.joints_[j].parent].push_back(j);
    s.dof_offset_[j] = s.num_pose_dofs_;
    s.num_pose_dofs_ += static_cast<int>(s.joints_[j].dofs.size());
  }
  return s;
}

std::string Skeleton::DofName(int i) const {
  for (int j = 0; j < NumJoints(); ++j) {
    const int local = i - dof_offset_[j];
    if (local >= 0 && local < static_cast<int>(joints_[j].dofs.size())) {
      return absl::StrCat(joints_[j].name, ".", std::string(1, "xyz"[joints_[j].dofs[local].axis]));
    }
  }
  return absl::StrCat("dof", i);
}

int Skeleton::FindJoint(const std::string& name) const {
  for (int j = 0; j < NumJoints(); ++j) {
    if (joints_[j].name == name) return j;
  }
  return -1;
}

std::vector<int> Skeleton::AdjacentJoints(int p) const {
  std::vector<int> out;
  if (p != 0) out.push_back(p);
  out.insert(out.end(), children_[p].begin(), children_[p].end());
  return out;
}

Eigen::Matrix3d Skeleton::LocalRotation(int j, const Eigen::VectorXd& body_pose) const {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  const Joint& jt = joints_[j];
  for (size_t d = 0; d < jt.dofs.size(); ++d) {
    r = r * AxisRotation(jt.dofs[d].axis, body_pose[dof_offset_[j] + static_cast<int>(d)]);
  }
  if (jt.frame.isIdentity(0.0)) return r;
  return jt.frame * r * jt.frame.transpose();
}

Eigen::VectorXd Skeleton::AnglesFor(int j, const Eigen::Matrix3d& local) const {
  const int n = static_cast<int>(joints_[j].dofs.size());
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(num_pose_dofs_), step;
  const auto residual = [&](const Eigen::VectorXd& p) -> Eigen::VectorXd {
    const Eigen::Matrix3d r = LocalRotation(j, p) - local;
    return Eigen::Map<const Eigen::Matrix<double, 9, 1>>(r.data());
  };
  const int o = dof_offset_[j];
  for (int it = 0; it < 50 && n > 0; ++it) {
    step = DofJacobian(j, pose, residual).colPivHouseholderQr().solve(-residual(pose));
    pose.segment(o, n) += step;
    if (step.norm() < 1e-13) break;
  }
  return pose.segment(o, n);
}

Eigen::MatrixXd Skeleton::DofJacobian(
    int j, const Eigen::VectorXd& body_pose,
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f) const {
  const int n = static_cast<int>(joints_[j].dofs.size()), o = dof_offset_[j];
  constexpr double kH = 1e-7;
  Eigen::MatrixXd jac;
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd hi = body_pose, lo = body_pose;
    hi[o + k] += kH;
    lo[o + k] -= kH;
    const Eigen::VectorXd d = (f(hi) - f(lo)) / (2 * kH);
    if (k == 0) jac.resize(d.size(), n);
    jac.col(k) = d;
  }
  return jac;
}

SkeletonPose Skeleton::Pose(const BodyParams& params) const {
  const int n = NumJoints();
  SkeletonPose pose;
  pose.world_rotations.resize(n);
  pose.local_rotations.resize(n);
  pose.joint_positions.resize(n, 3);
  for (int j = 0; j < n; ++j) {
    const Joint& jt = joints_[j];
    if (j == 0) {
      pose.local_rotations[0] = AxisAngleToMatrix(params.global_orient);
      pose.world_rotations[0] = pose.local_rotations[0];
      pose.joint_positions.row(0) = (jt.rest_position + params.transl).transpose();
      continue;
    }
    const int p = jt.parent;
    pose.local_rotations[j] = LocalRotation(j, params.body_pose);
    pose.world_rotations[j] = pose.world_rotations[p] * pose.local_rotations[j];
    const Eigen::Vector3d bone = jt.rest_position - joints_[p].rest_position;
    pose.joint_positions.row(j) =
        pose.joint_positions.row(p) + (pose.world_rotations[p] * bone).transpose();
  }
  return pose;
}

absl::Status Skeleton::CheckParams(const BodyParams& params, int num_betas) const {
  if (params.body_pose.size() != num_pose_dofs_) {
    return absl::InvalidArgumentError(absl::StrCat("body_pose has ", params.body_pose.size(),
                                                   " values; the skeleton has ", num_pose_dofs_,
                                                   " DOFs"));
  }
  if (params.betas.size() > num_betas) {
    return absl::InvalidArgumentError(absl::StrCat(
        "betas has ", params.betas.size(), " values; the model has ", num_betas, " components"));
  }
  if (!params.transl.allFinite()) return absl::InvalidArgumentError("transl is not finite");
  if (!params.global_orient.allFinite())
    return absl::InvalidArgumentError("global_orient is not finite");
  for (int i = 0; i < params.body_pose.size(); ++i) {
    if (!std::isfinite(params.body_pose[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("body_pose[", i, "] (", DofName(i), ") is not finite"));
    }
  }
  for (int i = 0; i < params.betas.size(); ++i) {
    if (!std::isfinite(params.betas[i])) {
      return absl::InvalidArgumentError(absl::StrCat("betas[", i, "] is not finite"));
    }
  }
  if (params.part_betas.size() > 0) {
    if (params.part_betas.rows() != NumJoints() || params.part_betas.cols() > num_betas) {
      return absl::InvalidArgumentError(
          absl::StrCat("part_betas is ", params.part_betas.rows(), " by ", params.part_betas.cols(),
                       "; the model has ", NumJoints(), " parts and ", num_betas, " components"));
    }
    if (!params.part_betas.allFinite())
      return absl::InvalidArgumentError("part_betas is not finite");
  }
  return absl::OkStatus();
}

void Skeleton::ClampToLimits(Eigen::VectorXd* body_pose) const {
  for (int j = 1; j < NumJoints(); ++j) {
    for (size_t d = 0; d < joints_[j].dofs.size(); ++d) {
      double& v = (*body_pose)[dof_offset_[j] + static_cast<int>(d)];
      v = std::clamp(v, joints_[j].dofs[d].min_angle, joints_[j].dofs[d].max_angle);
    }
  }
}

}  // namespace scape
