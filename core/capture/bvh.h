#pragma once

// Export of a motion (a fitted sequence's per-frame parameters) as a Biovision Hierarchy (BVH)
// file, for animation tools.
//
// HIERARCHY: one ROOT/JOINT per skeleton joint, named as in the skeleton (whitespace and braces
// replaced by '_'), depth-first from the root with children in ascending index order (the MOTION
// values follow the same order). OFFSETs are the rest bones of the *subject* (`rest_joints`, e.g.
// the joints regressed from the fitted shape in the rest pose): a joint's rest position minus its
// parent's. The ROOT's OFFSET is 0 and its position channels carry its absolute position. Leaves
// end in an "End Site" whose OFFSET is half the leaf's own bone, a display stub that carries no
// data. Channels: the ROOT has "Xposition Yposition Zposition Zrotation Xrotation Yrotation", every
// other joint "Zrotation Xrotation Yrotation" (whatever its DOFs; the joints' frames and DOF axes
// do not matter, the local rotation matrices are written): R_local = Rz(a)·Rx(b)·Ry(c), degrees.
//
// MOTION: per frame the root's position (rest root + transl) and each joint's parent_from_part
// rotation (the root's: global_orient) of Skeleton::Pose, so that the usual BVH forward kinematics
//   world_rotation_j = world_rotation_parent · local_j,
//   position_j = position_parent + world_rotation_parent · OFFSET_j
// reproduces SkeletonPose::joint_positions (the skeleton's rotations act in the body frame about
// the rest joints, which is exactly BVH's world-aligned rest frames). Euler angles are continuous
// along the motion: of the two decompositions of each rotation, and the multiples of 360° added to
// its angles, the one nearest the previous frame's is written; at gimbal lock (b = ±90°) c keeps
// its previous value and a takes the rest.
//
// Axes and units: by default the file is Y-up, the customary BVH frame with the character facing
// +Z and its left at +X: file = M · project with M = [[−1, 0, 0], [0, 0, 1], [0, 1, 0]] (a proper
// rotation: project +Z up → file +Y, +Y forward → +Z, +X right → −X), and rotations M·R·Mᵀ.
// BvhAxes::kZUp keeps the project's axes (+Z up, facing +Y). Lengths are in centimetres by default
// (BvhOptions::units_per_metre).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"

namespace scape {

enum class BvhAxes {
  kYUp,  // the customary BVH frame: file = M · project (see above)
  kZUp,  // the project's body/world frame unchanged
};

struct BvhOptions {
  BvhAxes axes = BvhAxes::kYUp;
  double units_per_metre = 100.0;  // file length units per metre (100: centimetres), > 0
  absl::Status Validate() const;
};

// The BVH text of a motion: `rest_joints` (#J by 3, metres, body frame) are the subject's joint
// positions in the rest pose, `frames` the per-frame parameters in the skeleton's DOFs (betas are
// ignored), `frame_time_s` the time between frames (> 0, seconds). InvalidArgument names the frame
// and field at fault (a body_pose of the wrong size, a non-finite value).
absl::StatusOr<std::string> BvhString(
    const Skeleton& skeleton,
    const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
    const std::vector<BodyParams>& frames, double frame_time_s, const BvhOptions& options = {});

// Writes BvhString(...) to `path`; errors also name the file.
absl::Status WriteBvh(const std::string& path, const Skeleton& skeleton,
                      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& rest_joints,
                      const std::vector<BodyParams>& frames, double frame_time_s,
                      const BvhOptions& options = {});

// Euler angles (a, b, c), radians, with R = Rz(a)·Rx(b)·Ry(c): of the equivalent triples (the
// decomposition with b in [−π/2, π/2], the one with π − b, and either plus multiples of 2π) the one
// nearest `previous` (zeros for a first frame: every angle then lies in [−π, π]).
Eigen::Vector3d RotationToEulerZxy(const Eigen::Matrix3d& rotation,
                                   const Eigen::Vector3d& previous);

}  // namespace scape
