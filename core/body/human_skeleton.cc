#include "core/body/human_skeleton.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "core/body/rotation.h"

namespace scape {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The side a joint of the human naming lies on.
BodySide SideOfName(const std::string& name) {
  if (name.rfind("l_", 0) == 0) return BodySide::kLeft;
  if (name.rfind("r_", 0) == 0) return BodySide::kRight;
  return BodySide::kMidline;
}

JointDof Dof(int axis, double min_deg, double max_deg) {
  return JointDof{axis, min_deg * kDeg, max_deg * kDeg};
}

}  // namespace

std::vector<Joint> HumanJoints(double height) {
  // Proportions of stature (Drillis & Contini segment lengths) for joint heights and widths.
  const double h = height;
  const double hip_z = 0.530 * h, pelvis_z = 0.560 * h, chest_z = 0.630 * h, neck_z = 0.818 * h;
  const double shoulder_z = 0.800 * h, shoulder_x = 0.110 * h, upper_arm = 0.186 * h,
               forearm = 0.146 * h;
  const double hip_x = 0.055 * h, knee_z = 0.285 * h, ankle_z = 0.039 * h;
  const double sign[2] = {-1.0, 1.0};  // left is −X (the body faces +Y, +X is its right)
  std::vector<Joint> j(kNumHumanParts);
  j[kPelvis] = {"pelvis", -1, {0, 0, pelvis_z}, Eigen::Matrix3d::Identity(), {}};
  j[kChest] = {"chest",
               kPelvis,
               {0, 0, chest_z},
               Eigen::Matrix3d::Identity(),
               {Dof(0, -60, 30), Dof(1, -35, 35), Dof(2, -45, 45)}};
  j[kHead] = {"head",
              kChest,
              {0, 0.01 * h, neck_z},
              Eigen::Matrix3d::Identity(),
              {Dof(0, -60, 45), Dof(1, -40, 40), Dof(2, -70, 70)}};
  for (int s = 0; s < 2; ++s) {
    const double x = sign[s];
    const int upper = s == 0 ? kLeftUpperArm : kRightUpperArm;
    const std::string side = s == 0 ? "l_" : "r_";
    // Shoulder: x swings the arm forward/back, y raises/lowers it in the frontal plane, z swings it
    // horizontally; the elbow flexes about z (forearm forward) and twists about x.
    j[upper] = {side + "upper_arm",
                kChest,
                {x * shoulder_x, 0, shoulder_z},
                Eigen::Matrix3d::Identity(),
                {Dof(0, -90, 90), Dof(1, -100, 100), Dof(2, -100, 100)}};
    j[upper + 1] = {side + "forearm",
                    upper,
                    {x * (shoulder_x + upper_arm), 0, shoulder_z},
                    Eigen::Matrix3d::Identity(),
                    {x < 0 ? Dof(2, -150, 0) : Dof(2, 0, 150), Dof(0, -80, 80)}};
    j[upper + 2] = {side + "hand",
                    upper + 1,
                    {x * (shoulder_x + upper_arm + forearm), 0, shoulder_z},
                    Eigen::Matrix3d::Identity(),
                    {Dof(1, -70, 70), Dof(2, -30, 30)}};
    const int thigh = s == 0 ? kLeftThigh : kRightThigh;
    j[thigh] = {side + "thigh",
                kPelvis,
                {x * hip_x, 0, hip_z},
                Eigen::Matrix3d::Identity(),
                {Dof(0, -30, 120), Dof(1, -45, 45), Dof(2, -45, 45)}};
    j[thigh + 1] = {side + "shin",
                    thigh,
                    {x * hip_x, 0, knee_z},
                    Eigen::Matrix3d::Identity(),
                    {Dof(0, -150, 0)}};
    j[thigh + 2] = {side + "foot",
                    thigh + 1,
                    {x * hip_x, -0.01 * h, ankle_z},
                    Eigen::Matrix3d::Identity(),
                    {Dof(0, -45, 30), Dof(2, -30, 30)}};
  }
  return j;
}

Eigen::VectorXd HangingArmAngles(const Skeleton& skeleton, int upper_arm, double below,
                                 double swing) {
  const std::vector<int>& children = skeleton.Children(upper_arm);
  if (children.empty()) return {};
  // The rest direction of the upper arm in the frontal (x, z) plane, as the angle about +Y from +Z
  // towards +X (the sense of AxisRotation(1, ·)), and the direction `below` under the horizontal
  // on the same side.
  const Eigen::Vector3d bone =
      skeleton.joint(children.front()).rest_position - skeleton.joint(upper_arm).rest_position;
  const double side = bone.x() < 0 ? -1.0 : 1.0;
  const double rest = std::atan2(bone.x(), bone.z());
  const double target = std::atan2(side * std::cos(below), -std::sin(below));
  const double lower = std::remainder(target - rest, 2 * std::numbers::pi);
  return skeleton.AnglesFor(upper_arm, AxisRotation(0, swing) * AxisRotation(1, lower));
}

Eigen::VectorXd RelaxedPose(const Skeleton& skeleton) {
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(skeleton.NumPoseDofs());
  for (const char* name : {"l_upper_arm", "r_upper_arm"}) {
    const int j = skeleton.FindJoint(name);
    if (j < 0) continue;
    const Eigen::VectorXd angles = HangingArmAngles(skeleton, j, 70.0 * std::numbers::pi / 180, 0);
    const auto& dofs = skeleton.joint(j).dofs;
    for (int k = 0; k < angles.size(); ++k)
      pose[skeleton.DofOffset(j) + k] = std::clamp(angles[k], dofs[k].min_angle, dofs[k].max_angle);
  }
  return pose;
}

SkeletonAnatomy HumanAnatomy(const Skeleton& skeleton) {
  SkeletonAnatomy out;
  const int nj = skeleton.NumJoints();
  out.sides.resize(nj);
  out.mirrors.assign(nj, -1);
  for (int j = 0; j < nj; ++j) {
    const std::string& name = skeleton.joint(j).name;
    out.sides[j] = SideOfName(name);
    if (out.sides[j] == BodySide::kMidline) continue;
    const std::string other = out.sides[j] == BodySide::kLeft ? "r_" : "l_";
    out.mirrors[j] = skeleton.FindJoint(other + name.substr(2));
    if (name == "l_thigh" || name == "r_thigh")
      for (size_t k = 0; k < skeleton.joint(j).dofs.size(); ++k)
        if (skeleton.joint(j).dofs[k].axis == 0)
          out.stride_dofs.push_back(skeleton.DofOffset(j) + static_cast<int>(k));
  }
  out.relaxed_pose = RelaxedPose(skeleton);
  return out;
}

}  // namespace scape
