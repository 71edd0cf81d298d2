#include "core/databases/makehuman_poses.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/body/bvh.h"
#include "core/body/human_skeleton.h"
#include "core/body/rotation.h"
#include "core/databases/makehuman_random.h"
#include "core/util/log.h"
#include "core/util/status_macros.h"

namespace scape::makehuman_internal {
namespace {

namespace fs = std::filesystem;

constexpr double kDeg = std::numbers::pi / 180.0;

// A sampled pose in our DOFs, before clamping into the limits.
class PoseSampler {
 public:
  PoseSampler(const Skeleton& skeleton, std::mt19937_64& rng)
      : skeleton_(skeleton), rng_(rng), pose_(Eigen::VectorXd::Zero(skeleton.NumPoseDofs())) {}

  // Sets DOF `k` of joint `j` (in the joint's DOF order) to `deg` degrees.
  void Set(int j, int k, double deg) { pose_[skeleton_.DofOffset(j) + k] = deg * kDeg; }
  double U(double lo, double hi) { return Uniform(rng_, lo, hi); }
  double N(double sd) { return sd * Normal(rng_); }

  // Side sign: +1 for the left, −1 for the right (left arm raise = +y, forward swing = −z, elbow
  // flexion = −z; left hip abduction = +y).
  static double Side(int s) { return s == 0 ? 1.0 : -1.0; }
  static int Upper(int s) { return s == 0 ? kLeftUpperArm : kRightUpperArm; }
  static int Thigh(int s) { return s == 0 ? kLeftThigh : kRightThigh; }

  // Shoulder: raise in the frontal plane, forward swing, twist; elbow flexion and twist (degrees).
  void Arm(int s, double raise, double forward, double twist, double flex, double forearm_twist) {
    const double side = Side(s);
    Set(Upper(s), 0, side * twist);
    Set(Upper(s), 1, side * raise);
    Set(Upper(s), 2, -side * forward);
    Set(Upper(s) + 1, 0, -side * flex);
    Set(Upper(s) + 1, 1, side * forearm_twist);
    Set(Upper(s) + 2, 0, N(15));
    Set(Upper(s) + 2, 1, N(8));
  }
  // Hip flexion (forward +), abduction, rotation; knee flexion (+); ankle dorsiflexion (+).
  void Leg(int s, double flex, double abduct, double rotate, double knee, double ankle) {
    const double side = Side(s);
    Set(Thigh(s), 0, flex);
    Set(Thigh(s), 1, side * abduct);
    Set(Thigh(s), 2, side * rotate);
    Set(Thigh(s) + 1, 0, -knee);
    Set(Thigh(s) + 2, 0, ankle);
    Set(Thigh(s) + 2, 1, N(5));
  }
  // Chest forward bend (+), side bend, twist; head nod (+ forward), tilt, turn.
  void Spine(double bend, double side, double twist, double nod, double tilt, double turn) {
    Set(kChest, 0, -bend);
    Set(kChest, 1, side);
    Set(kChest, 2, twist);
    Set(kHead, 0, -nod);
    Set(kHead, 1, tilt);
    Set(kHead, 2, turn);
  }

  Eigen::VectorXd Finish() {
    skeleton_.ClampToLimits(&pose_);
    return pose_;
  }

 private:
  const Skeleton& skeleton_;
  std::mt19937_64& rng_;
  Eigen::VectorXd pose_;
};

}  // namespace

// Random values are drawn one declaration at a time: the order of evaluation of function arguments
// is unspecified, and the poses must not depend on the compiler.
Eigen::VectorXd SampleBodyPose(const Skeleton& skeleton, std::mt19937_64& rng) {
  PoseSampler p(skeleton, rng);
  const double kind = p.U(0, 1);
  if (kind < 0.25) {  // arm raises and swings
    for (int s = 0; s < 2; ++s) {
      const double raise = p.U(-30, 100), forward = p.U(-40, 90), twist = p.U(-45, 45),
                   flex = p.U(0, 130), forearm = p.U(-60, 60);
      p.Arm(s, raise, forward, twist, flex, forearm);
      const double hip = p.N(8), abduct = p.U(-5, 15), rotate = p.N(10), knee = p.U(0, 15),
                   ankle = p.N(8);
      p.Leg(s, hip, abduct, rotate, knee, ankle);
    }
    const double bend = p.N(8), side = p.N(6), twist = p.N(12), nod = p.N(12), tilt = p.N(8),
                 turn = p.N(20);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.45) {  // walking and running
    const double phase = p.U(0, 2 * std::numbers::pi), amp = p.U(15, 40), run = p.U(0, 1);
    for (int s = 0; s < 2; ++s) {
      const double ph = phase + s * std::numbers::pi;
      const double knee = 5 + (40 + 50 * run) * (0.5 + 0.5 * std::sin(ph + 1.2));
      const double abduct = p.U(0, 6), rotate = p.N(5), ankle = 10 * std::cos(ph) + p.N(5);
      p.Leg(s, amp * std::sin(ph), abduct, rotate, knee, ankle);
      // The arm swings with the opposite leg.
      const double raise = p.U(0, 15), twist = p.N(10), flex = p.U(10, 30 + 60 * run),
                   forearm = p.N(20);
      p.Arm(s, raise, -1.2 * amp * std::sin(ph), twist, flex, forearm);
    }
    const double bend = p.U(0, 10) * run, side = p.N(3), nod = p.N(8), tilt = p.N(5),
                 turn = p.N(15);
    p.Spine(bend, side, 0.3 * amp * std::sin(phase), nod, tilt, turn);
  } else if (kind < 0.60) {  // crouching and squatting
    const double hip = p.U(30, 115);
    for (int s = 0; s < 2; ++s) {
      const double flex = hip + p.N(6), abduct = p.U(0, 20), rotate = p.U(-10, 25),
                   knee = std::min(150.0, flex * p.U(0.8, 1.3)), ankle = p.U(0, 30);
      p.Leg(s, flex, abduct, rotate, knee, ankle);
      const double raise = p.U(-10, 40), forward = p.U(0, 90), twist = p.N(20), elbow = p.U(0, 100),
                   forearm = p.N(30);
      p.Arm(s, raise, forward, twist, elbow, forearm);
    }
    const double bend = p.U(0, 30), side = p.N(5), twist = p.N(10), nod = p.U(-10, 30),
                 tilt = p.N(5), turn = p.N(20);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.75) {  // bending and twisting
    for (int s = 0; s < 2; ++s) {
      const double raise = p.U(-20, 60), forward = p.U(-30, 60), twist = p.N(20), flex = p.U(0, 90),
                   forearm = p.N(30);
      p.Arm(s, raise, forward, twist, flex, forearm);
      const double hip = p.N(8), abduct = p.U(0, 10), rotate = p.N(10), knee = p.U(0, 20),
                   ankle = p.N(8);
      p.Leg(s, hip, abduct, rotate, knee, ankle);
    }
    const double bend = p.U(-25, 30), side = p.U(-30, 30), twist = p.U(-45, 45), nod = p.U(-40, 40),
                 tilt = p.U(-30, 30), turn = p.U(-60, 60);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else if (kind < 0.90) {  // one leg raised or kicking, arms free
    const int lifted = p.U(0, 1) < 0.5 ? 0 : 1;
    for (int s = 0; s < 2; ++s) {
      if (s == lifted) {
        const double hip = p.U(20, 110), abduct = p.U(-5, 35), rotate = p.N(15), knee = p.U(0, 130),
                     ankle = p.U(-40, 25);
        p.Leg(s, hip, abduct, rotate, knee, ankle);
      } else {
        const double hip = p.U(-20, 10), abduct = p.U(0, 10), rotate = p.N(8), knee = p.U(0, 25),
                     ankle = p.N(8);
        p.Leg(s, hip, abduct, rotate, knee, ankle);
      }
      const double raise = p.U(-20, 90), forward = p.U(-30, 80), twist = p.N(25),
                   flex = p.U(0, 110), forearm = p.N(30);
      p.Arm(s, raise, forward, twist, flex, forearm);
    }
    const double bend = p.U(-10, 25), side = p.N(8), twist = p.N(15), nod = p.N(15), tilt = p.N(10),
                 turn = p.N(25);
    p.Spine(bend, side, twist, nod, tilt, turn);
  } else {  // every DOF within the central part of its range
    for (int j = 1; j < skeleton.NumJoints(); ++j) {
      const Joint& joint = skeleton.joint(j);
      for (size_t k = 0; k < joint.dofs.size(); ++k) {
        const double lo = joint.dofs[k].min_angle, hi = joint.dofs[k].max_angle;
        const double mid = std::clamp(0.0, lo, hi);
        const double angle = Uniform(rng, mid + 0.6 * (lo - mid), mid + 0.6 * (hi - mid));
        p.Set(j, static_cast<int>(k), angle / kDeg);
      }
    }
  }
  return p.Finish();
}

Eigen::Matrix3d BodyFromBvh() { return Eigen::Vector3d(-1, -1, 1).asDiagonal(); }

absl::StatusOr<std::vector<MakeHumanPose>> ReadBvhPoses(const std::string& path,
                                                        const std::string& stem, const Rig& rig) {
  SCAPE_ASSIGN_OR_RETURN(const BvhMotion motion, ReadBvh(path));
  if (motion.num_frames < 1) return absl::InvalidArgumentError(absl::StrCat(path, ": no frames"));
  const std::vector<BvhJoint>& joints = motion.joints;
  const int nb = rig.NumBones();
  std::vector<int> bvh_of_bone(nb, -1);
  int matched = 0;
  for (size_t j = 0; j < joints.size(); ++j) {
    const auto it = rig.bones.bone_index.find(joints[j].name);
    if (it != rig.bones.bone_index.end()) {
      bvh_of_bone[it->second] = static_cast<int>(j);
      ++matched;
    }
  }
  if (bvh_of_bone[rig.root_bone] < 0 || matched < nb / 2) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": only ", matched, " of its joints are bones of the default skeleton (root '",
        rig.bones.bone_names[rig.root_bone], "' ",
        bvh_of_bone[rig.root_bone] < 0 ? "missing" : "present", ")"));
  }
  const Eigen::Matrix3d s = BodyFromBvh();
  std::vector<MakeHumanPose> poses;
  for (int f = 0; f < motion.num_frames; ++f) {
    // World rotations of the BVH joints (BVH rest frames are world-aligned), then those of our
    // bones (a bone without a BVH joint follows its parent), then locals.
    std::vector<Eigen::Matrix3d> bvh_world(joints.size());
    for (size_t j = 0; j < joints.size(); ++j) {
      const Eigen::Matrix3d local = motion.LocalRotation(f, static_cast<int>(j));
      bvh_world[j] = joints[j].parent < 0 ? local : bvh_world[joints[j].parent] * local;
    }
    std::vector<Eigen::Matrix3d> world(nb);
    MakeHumanPose pose;
    pose.name = motion.num_frames == 1 ? absl::StrCat("bvh/", stem)
                                       : absl::StrFormat("bvh/%s/%03d", stem, f);
    pose.bone_rotations.resize(nb);
    for (int b = 0; b < nb; ++b) {
      const int p = rig.bones.bone_parent[b];
      const Eigen::Matrix3d parent_world = p < 0 ? Eigen::Matrix3d::Identity() : world[p];
      world[b] =
          bvh_of_bone[b] >= 0 ? Eigen::Matrix3d(s * bvh_world[bvh_of_bone[b]] * s) : parent_world;
      pose.bone_rotations[b] = parent_world.transpose() * world[b];
    }
    poses.push_back(std::move(pose));
  }
  return poses;
}

absl::StatusOr<std::vector<MakeHumanPose>> ReadPoseFolder(const std::string& data_dir,
                                                          const Rig& rig) {
  std::vector<MakeHumanPose> poses;
  std::error_code ec;
  const std::string poses_dir = absl::StrCat(data_dir, "/poses");
  if (fs::is_directory(poses_dir, ec)) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(poses_dir, ec)) {
      if (entry.path().extension() == ".bvh") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& file : files) {
      SCAPE_ASSIGN_OR_RETURN(std::vector<MakeHumanPose> file_poses,
                             ReadBvhPoses(file.string(), file.stem().string(), rig));
      for (auto& p : file_poses) poses.push_back(std::move(p));
    }
  } else {
    CoreLog().warn("makehuman: {} not found; no BVH poses", poses_dir);
  }
  return poses;
}

absl::StatusOr<MakeHumanPose> PoseFromParams(const Rig& rig, const Skeleton& skeleton,
                                             const BodyParams& params) {
  SCAPE_RETURN_IF_ERROR(skeleton.CheckParams(params, static_cast<int>(params.betas.size())));
  MakeHumanPose pose;
  pose.name = "params";
  pose.bone_rotations.assign(rig.NumBones(), Eigen::Matrix3d::Identity());
  pose.bone_rotations[rig.root_bone] = AxisAngleToMatrix(params.global_orient);
  for (int j = 1; j < kNumHumanParts; ++j) {
    pose.bone_rotations[rig.driver[j]] = skeleton.LocalRotation(j, params.body_pose);
  }
  // Shoulder rhythm: the clavicle takes kShoulderRhythm of the shoulder's rotation (same axis,
  // about its own head) and the upper arm the rest, so the arm keeps its orientation while the
  // shoulder rises and swings with it.
  for (int s = 0; s < 2; ++s) {
    Eigen::Matrix3d& arm = pose.bone_rotations[rig.driver[s == 0 ? kLeftUpperArm : kRightUpperArm]];
    const Eigen::Matrix3d clavicle = AxisAngleToMatrix(kShoulderRhythm * MatrixToAxisAngle(arm));
    pose.bone_rotations[rig.clavicle[s]] = clavicle;
    arm = clavicle.transpose() * arm;
  }
  pose.transl = params.transl;
  pose.params = params;
  return pose;
}

}  // namespace scape::makehuman_internal
