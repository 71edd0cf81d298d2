#include "core/synth/motion.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "core/body/human_skeleton.h"

namespace scape {
namespace {

constexpr double kPi = 3.14159265358979323846;

}  // namespace

absl::StatusOr<MotionKind> ParseMotionKind(const std::string& name) {
  if (name == "walk") return MotionKind::kWalk;
  if (name == "random") return MotionKind::kRandom;
  return absl::InvalidArgumentError(
      absl::StrCat("motion \"", name, "\" is not one of walk, random"));
}

absl::StatusOr<std::vector<BodyParams>> SampleMotion(const Skeleton& skel, MotionKind kind,
                                                     int frames, std::mt19937_64& rng) {
  if (frames < 1) return absl::InvalidArgumentError("motion: frames must be >= 1");
  const int dofs = skel.NumPoseDofs();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<BodyParams> out(frames);
  for (BodyParams& p : out) p.body_pose = Eigen::VectorXd::Zero(dofs);
  if (kind == MotionKind::kWalk) {
    // Index of (joint, axis) in body_pose, from the names of HumanJoints.
    std::map<std::string, int> index;
    for (const char* side : {"l_", "r_"}) {
      for (const auto& [joint, axis] : std::vector<std::pair<std::string, int>>{
               {"thigh", 0}, {"shin", 0}, {"foot", 0}, {"forearm", 2}}) {
        const std::string name = side + joint;
        const int j = skel.FindJoint(name);
        int found = -1;
        if (j > 0)
          for (size_t d = 0; d < skel.joint(j).dofs.size(); ++d)
            if (skel.joint(j).dofs[d].axis == axis) found = skel.DofOffset(j) + static_cast<int>(d);
        if (found < 0)
          return absl::InvalidArgumentError(
              absl::StrCat("motion walk needs the human skeleton: no joint '", name,
                           "' with an axis-", axis, " DOF"));
        index[absl::StrCat(name, ".", axis)] = found;
      }
      const int shoulder = skel.FindJoint(absl::StrCat(side, "upper_arm"));
      if (shoulder <= 0 || skel.Children(shoulder).empty() || skel.joint(shoulder).dofs.empty())
        return absl::InvalidArgumentError(
            absl::StrCat("motion walk needs the human skeleton: no joint '", side,
                         "upper_arm' with DOFs and a "
                         "child"));
    }
    const int chest = skel.FindJoint("chest");
    int chest_z = -1;
    if (chest > 0)
      for (size_t d = 0; d < skel.joint(chest).dofs.size(); ++d)
        if (skel.joint(chest).dofs[d].axis == 2)
          chest_z = skel.DofOffset(chest) + static_cast<int>(d);
    const double heading = kPi * u(rng), phase0 = 0.5 * (u(rng) + 1) * kWalkCycleFrames;
    const double deg = kPi / 180;
    for (int f = 0; f < frames; ++f) {
      BodyParams& p = out[f];
      const double phase = 2 * kPi * (f + phase0) / kWalkCycleFrames;
      for (int s = 0; s < 2; ++s) {
        const std::string side = s == 0 ? "l_" : "r_";
        const double sign = s == 0 ? -1.0 : 1.0, ph = phase + s * kPi;
        p.body_pose[index[side + "thigh.0"]] = 25 * deg * std::sin(ph);
        p.body_pose[index[side + "shin.0"]] = -30 * deg * (1 + std::cos(ph));
        p.body_pose[index[side + "foot.0"]] = 10 * deg * std::sin(ph);
        // The arm hangs 70° down and swings in the sagittal plane, in body axes whatever the
        // rig's rest pose and shoulder frames (HangingArmAngles).
        const int shoulder = skel.FindJoint(side + "upper_arm");
        const Eigen::VectorXd arm =
            HangingArmAngles(skel, shoulder, 70 * deg, -25 * deg * std::sin(ph));
        p.body_pose.segment(skel.DofOffset(shoulder), arm.size()) = arm;
        p.body_pose[index[side + "forearm.2"]] = sign * 20 * deg * (1 + std::sin(ph));
      }
      if (chest_z >= 0) p.body_pose[chest_z] = 8 * deg * std::sin(phase);
      p.global_orient = Eigen::Vector3d(0, 0, heading);
    }
  } else {
    // Key poses within 60% of each range about its middle, eased in between.
    Eigen::VectorXd mid = Eigen::VectorXd::Zero(dofs), half = Eigen::VectorXd::Zero(dofs);
    for (int j = 1; j < skel.NumJoints(); ++j) {
      for (size_t d = 0; d < skel.joint(j).dofs.size(); ++d) {
        const JointDof& dof = skel.joint(j).dofs[d];
        mid[skel.DofOffset(j) + d] = 0.5 * (dof.min_angle + dof.max_angle);
        half[skel.DofOffset(j) + d] = 0.5 * (dof.max_angle - dof.min_angle);
      }
    }
    const int keys = (frames - 1) / kRandomKeyFrames + 2;
    std::vector<Eigen::VectorXd> key_pose(keys);
    std::vector<double> key_heading(keys);
    double heading = kPi * u(rng);
    for (int k = 0; k < keys; ++k) {
      key_pose[k].resize(dofs);
      for (int d = 0; d < dofs; ++d) key_pose[k][d] = mid[d] + 0.6 * half[d] * u(rng);
      key_heading[k] = heading;
      heading += 0.5 * u(rng);
    }
    for (int f = 0; f < frames; ++f) {
      const int k = f / kRandomKeyFrames;
      const double t = static_cast<double>(f % kRandomKeyFrames) / kRandomKeyFrames;
      const double s = t * t * (3 - 2 * t);
      out[f].body_pose = (1 - s) * key_pose[k] + s * key_pose[k + 1];
      out[f].global_orient =
          Eigen::Vector3d(0, 0, (1 - s) * key_heading[k] + s * key_heading[k + 1]);
    }
  }
  for (BodyParams& p : out) skel.ClampToLimits(&p.body_pose);
  return out;
}

Eigen::Vector3d CaptureVolumeCentre(const CameraRig& rig) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d d = c.cam_from_world.rotation.row(2).transpose().normalized();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * c.Center();
  }
  Eigen::Vector3d x;
  if (std::abs(a.determinant()) > 1e-9) {
    x = a.inverse() * b;
  } else {  // parallel axes (one camera): 3 m ahead along the mean axis
    Eigen::Vector3d centre = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::Zero();
    for (const Camera& c : rig.cameras) {
      centre += c.Center();
      axis += c.cam_from_world.rotation.row(2).transpose();
    }
    x = centre / std::max<size_t>(1, rig.cameras.size()) + 3.0 * axis.normalized();
  }
  x.z() = 0;
  return x;
}

Eigen::Vector3d StandingOffset(const Vertices& vertices, const Eigen::Vector3d& centre) {
  if (vertices.rows() == 0) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = vertices.colwise().mean().transpose();
  return Eigen::Vector3d(centre.x() - mean.x(), centre.y() - mean.y(),
                         centre.z() - vertices.col(2).minCoeff());
}

}  // namespace scape
